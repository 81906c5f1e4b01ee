"""One line per frame: candump-like text with decoded signals, or a JSON object (JSON lines).

Text: ``(1700000000.123456) vcan0 110 [8] 19 80 00 00 00 00 00 00  WHEEL_SPEEDS ok ctr=0
WHEEL_SPEED_FL=10.00 rad/s ...`` (one line). Values are the DBC's physical values in the DBC's
units (what ``cantools decode`` prints), enumerations by name, at the signal's resolution.
The JSON object carries the same: ``signals`` (numbers), ``units`` and ``labels`` (names of
enumerated values), plus the verdict, counter and lost frames.
"""

from __future__ import annotations

import json

from fwid.dbc.contract import COUNTER_SIGNAL, CRC_SIGNAL, Verdict
from fwid.dbc.error_frames import controller_details, error_classes
from fwid.dbc.secoc import SECOC_SIGNALS
from fwid.diagnostics.decode import Decoded, FastDecoder, MessageCodec, SignalCodec
from fwid.diagnostics.filters import Selection
from fwid.diagnostics.frames import Frame

E2E = (CRC_SIGNAL, COUNTER_SIGNAL, *SECOC_SIGNALS)   # shown with --e2e only


def format_value(signal: SignalCodec, value: float | int) -> str:
    if signal.choices is not None:
        label = signal.choices.get(int(value)) if float(value).is_integer() else None
        if label is not None:
            return label
    text = str(int(value)) if signal.integer else f"{value:.{signal.decimals}f}"
    return f"{text} {signal.unit}" if signal.unit else text


def verdict_text(decoded: Decoded) -> str:
    verdict = decoded.verdict
    if verdict is Verdict.COUNTER_SKIPPED:
        return f"counter_skipped(lost={decoded.lost_frames})"
    if verdict is Verdict.OUT_OF_RANGE:
        return f"out_of_range({','.join(decoded.out_of_range)})"
    return verdict.value


def frame_kind(frame: Frame) -> str:
    """Why a frame on a contract ID is not a contract frame: '' for a classic 11-bit one."""
    if frame.is_fd:
        return "fd"
    return "extended" if frame.is_extended else ""


def frame_head(frame: Frame) -> str:
    body = "remote request" if frame.is_remote else frame.data.hex(" ").upper()
    kind = frame_kind(frame)
    mark = {"fd": " FD", "extended": " EXT"}.get(kind, "")
    return (f"({frame.timestamp:.6f}) {frame.channel} {frame.candump_id()} [{frame.dlc}]{mark} "
            f"{body}")


class LineFormatter:
    """Formats decoded frames as text or JSON; per-message templates are built once."""

    def __init__(self, decoder: FastDecoder, selection: Selection | None = None,
                 show_e2e: bool = False) -> None:
        self.decoder = decoder
        self.selection = selection
        self.show_e2e = show_e2e
        self._shown: dict[str, tuple[SignalCodec, ...]] = {}

    def shown(self, codec: MessageCodec) -> tuple[SignalCodec, ...]:
        shown = self._shown.get(codec.name)
        if shown is None:
            names = self.selection.shown_signals(codec.name) if self.selection else None
            shown = tuple(s for s in codec.signals
                          if (names is None and (self.show_e2e or s.name not in E2E))
                          or (names is not None and s.name in names))
            self._shown[codec.name] = shown
        return shown

    def text(self, frame: Frame, decoded: Decoded | None) -> str:
        head = frame_head(frame)
        if frame.is_error:
            classes = error_classes(frame.arbitration_id)
            details = controller_details(frame.data) if "controller" in classes else ()
            return f"{head}  ERRORFRAME {','.join(classes) or '-'}" + (
                f" ({','.join(details)})" if details else "")
        if frame.is_remote:
            codec = None if frame.is_extended else self.decoder.codecs.get(frame.arbitration_id)
            return f"{head}  {codec.name if codec else '?'} remote"
        if decoded is None or decoded.name is None:
            kind = frame_kind(frame)
            note = f" ({kind} frame, not a contract frame)" if kind else ""
            return f"{head}  ? unknown_id{note}"
        codec = self.decoder.by_name[decoded.name]
        parts = [head, " ", decoded.name, " ", verdict_text(decoded)]
        if decoded.counter is not None:
            parts.append(f" ctr={decoded.counter}")
        values = decoded.values
        if values:
            parts.append(" ")
            for signal in self.shown(codec):
                parts.append(f" {signal.name}={format_value(signal, values[signal.name])}")
        return "".join(parts)

    def record(self, frame: Frame, decoded: Decoded | None) -> dict[str, object]:
        out: dict[str, object] = {
            "timestamp": round(frame.timestamp, 6), "channel": frame.channel,
            "id": frame.arbitration_id, "extended": frame.is_extended, "fd": frame.is_fd,
            "dlc": frame.dlc, "data": frame.data.hex().upper()}
        if frame.is_remote:
            codec = None if frame.is_extended else self.decoder.codecs.get(frame.arbitration_id)
            out["remote"] = True
            out["message"] = codec.name if codec else None
            return out
        if frame.is_error:
            classes = error_classes(frame.arbitration_id)
            out["error"] = True
            out["error_classes"] = list(classes)
            if "controller" in classes:
                out["controller"] = list(controller_details(frame.data))
            return out
        if decoded is None or decoded.name is None:
            out["message"] = None
            out["verdict"] = Verdict.UNKNOWN_ID.value
            return out
        out["message"] = decoded.name
        out["verdict"] = decoded.verdict.value
        out["counter"] = decoded.counter
        out["lost_frames"] = decoded.lost_frames
        out["out_of_range"] = list(decoded.out_of_range)
        codec = self.decoder.by_name[decoded.name]
        signals: dict[str, float | int] = {}
        units: dict[str, str] = {}
        labels: dict[str, str] = {}
        values = decoded.values
        if values:
            for signal in self.shown(codec):
                value = values[signal.name]
                # at the signal's resolution: 199 * 0.05 is 9.95, not 9.950000000000001
                signals[signal.name] = value if signal.integer else round(value,
                                                                          signal.decimals)
                if signal.unit:
                    units[signal.name] = signal.unit
                if signal.choices is not None and int(value) in signal.choices:
                    labels[signal.name] = signal.choices[int(value)]
        out["signals"] = signals
        out["units"] = units
        out["labels"] = labels
        return out

    def json(self, frame: Frame, decoded: Decoded | None) -> str:
        return json.dumps(self.record(frame, decoded), separators=(",", ":"))

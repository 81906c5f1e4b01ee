"""``fwid-diag summary``: per-message rates, cycle jitter, contract errors, ages and timeouts,
bus load, error frames by class, and the controller's status frame in words.

Rates and jitter are measured over a window (the refresh interval live, the whole log offline).
A message times out when nothing arrived for 10 of its DBC cycles (opendbc's rule); each outage
counts once, whether it is still going on or the sender came back. Bus load counts each frame
with worst-case bit stuffing, as can-utils' ``canbusload -e`` does.

Everything is per channel: a log of two buses (``candump -L any``) has a row per message and
channel, named ``channel/MESSAGE`` when there is more than one channel. Memory does not grow
with the log: periods are summed as they come (mean, jitter and largest deviation need no
list of them), and at most :data:`MAX_UNKNOWN_IDS` unknown identifiers are counted one by one
(the rest as "other"). Extended and CAN FD frames on a contract ID are not contract frames:
they are counted as unknown identifiers with an ``x`` (extended) or ``fd`` mark.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

from fwid.dbc.busload import Bitrates, fd_frame_bits, worst_case_frame_bits
from fwid.dbc.contract import Verdict
from fwid.dbc.error_frames import controller_details, error_classes
from fwid.diagnostics.decode import FastDecoder, MessageCodec
from fwid.diagnostics.formatting import E2E, format_value
from fwid.diagnostics.frames import Frame
from fwid.diagnostics.logfile import LogError

TIMEOUT_CYCLES = 10
MAX_UNKNOWN_IDS = 256
MAX_CHANNELS = 16
STATUS_MESSAGE = "CTRL_STATUS"
DIAG_MESSAGE = "CTRL_DIAG"


DATA_PHASE_SHARE = Bitrates().nominal / Bitrates().data   # a data-phase bit in nominal bits


def frame_bits(frame: Frame) -> float:
    """Worst-case stuffed bits of a frame (canbusload's count; 29-bit IDs too), in bits at the
    nominal rate: a CAN FD frame's data phase counts at the contract's 2 Mbit/s (BRS)."""
    length = 0 if frame.is_remote else len(frame.data)
    if frame.is_fd:
        nominal, data = fd_frame_bits(length)
        return nominal + data * DATA_PHASE_SHARE
    if frame.is_extended:
        return 67 + 8 * length + (54 + 8 * length - 1) // 4
    return worst_case_frame_bits(length)


@dataclass
class MessageStats:
    codec: MessageCodec
    count: int = 0
    first: float | None = None
    last: float | None = None
    verdicts: Counter[str] = field(default_factory=Counter)
    lost_frames: int = 0
    timeouts: int = 0
    timed_out: bool = False
    values: dict[str, float | int] = field(default_factory=dict)
    channel: str = ""
    window_count: int = 0
    # the window's periods, summed as they come (Welford): count, mean, sum of squares,
    # largest deviation from the DBC cycle
    window_periods: int = 0
    window_mean: float = 0.0
    window_m2: float = 0.0
    window_max_dev: float = 0.0

    @property
    def timeout(self) -> float:
        return TIMEOUT_CYCLES * self.codec.cycle_time if self.codec.cycle_time > 0 else math.inf

    def add(self, timestamp: float, verdict: Verdict, lost: int,
            values: dict[str, float | int]) -> None:
        if self.last is not None:
            period = timestamp - self.last
            self.window_periods += 1
            delta = period - self.window_mean
            self.window_mean += delta / self.window_periods
            self.window_m2 += delta * (period - self.window_mean)
            if self.codec.cycle_time > 0:
                self.window_max_dev = max(self.window_max_dev, abs(period - self.codec.cycle_time))
            if period > self.timeout and not self.timed_out:
                self.timeouts += 1
        else:
            self.first = timestamp
        self.timed_out = False
        self.last = timestamp
        self.count += 1
        self.window_count += 1
        self.verdicts[verdict.value] += 1
        self.lost_frames += lost
        if values and verdict is not Verdict.BAD_CRC:
            self.values = values

    def figures(self, now: float, window: float) -> dict[str, object]:
        cycle = self.codec.cycle_time
        periods = self.window_periods
        age = None if self.last is None else max(0.0, now - self.last)
        if age is not None and age > self.timeout and not self.timed_out:
            self.timed_out = True
            self.timeouts += 1
        v = self.verdicts
        crc = v[Verdict.BAD_CRC.value]
        counter = v[Verdict.COUNTER_REPEATED.value] + v[Verdict.COUNTER_SKIPPED.value]
        if self.count == 0:
            status = "missing"
        elif self.timed_out:
            status = "timeout"
        else:
            status = "ok"
        mean = self.window_mean if periods else None
        return {
            "id": self.codec.frame_id,
            "channel": self.channel,
            "count": self.count,
            "window_count": self.window_count,
            "rate_hz": self.window_count / window if window > 0 else None,
            "dbc_rate_hz": 1.0 / cycle if cycle > 0 else None,
            "dbc_cycle_ms": cycle * 1e3,
            "period_ms": None if mean is None else mean * 1e3,
            "jitter_ms": math.sqrt(self.window_m2 / periods) * 1e3 if periods > 1 else None,
            "max_dev_ms": self.window_max_dev * 1e3 if periods and cycle > 0 else None,
            "crc_errors": crc,
            "counter_errors": counter,
            "counter_repeated": v[Verdict.COUNTER_REPEATED.value],
            "counter_skipped": v[Verdict.COUNTER_SKIPPED.value],
            "lost_frames": self.lost_frames,
            "dlc_errors": v[Verdict.BAD_DLC.value],
            "range_errors": v[Verdict.OUT_OF_RANGE.value],
            "age_ms": None if age is None else age * 1e3,
            "timeouts": self.timeouts,
            "status": status,
            "verdicts": dict(v),
            "values": dict(self.values),
        }

    def reset_window(self) -> None:
        self.window_count = 0
        self.window_periods = 0
        self.window_mean = self.window_m2 = self.window_max_dev = 0.0


class BusSummary:
    """Accumulates frames; :meth:`snapshot` returns the figures and starts a new window."""

    def __init__(self, decoder: FastDecoder, bitrate: int = 500_000) -> None:
        self.decoder = decoder
        self.bitrate = bitrate
        # (channel, frame ID) -> figures; every contract message of every channel seen
        self.stats: dict[tuple[str, int], MessageStats] = {}
        self.channels: list[str] = []
        self.unknown: Counter[str] = Counter()
        self.error_classes: Counter[str] = Counter()
        self.frames = 0
        self.error_frames = 0
        self.window_start: float | None = None
        self.window_bits = 0
        self.window_frames = 0
        self.peak_load = 0.0
        self.kernel_drops: int | None = None

    def add(self, frame: Frame) -> None:
        if self.window_start is None:
            self.window_start = frame.timestamp
        if frame.is_error:
            self.error_frames += 1
            classes = error_classes(frame.arbitration_id)
            for name in classes:
                self.error_classes[name] += 1
            if "controller" in classes:
                for name in controller_details(frame.data):
                    self.error_classes[f"controller:{name}"] += 1
            return
        self.frames += 1
        self.window_frames += 1
        self.window_bits += frame_bits(frame)
        channel = frame.channel
        if channel not in self.channels:
            self._add_channel(channel)
        stats = None if frame.is_extended or frame.is_remote else self.stats.get(
            (channel, frame.arbitration_id))
        if stats is not None and stats.codec.is_fd != frame.is_fd:
            stats = None
        if stats is None:
            width = 8 if frame.is_extended else 3
            key = f"{frame.arbitration_id:0{width}X}" + (
                "x" if frame.is_extended else "") + (" fd" if frame.is_fd else "")
            if key in self.unknown or len(self.unknown) < MAX_UNKNOWN_IDS:
                self.unknown[key] += 1
            else:
                self.unknown["other"] += 1
            return
        decoded = self.decoder.decode(frame.arbitration_id, frame.data, False, channel,
                                      frame.is_fd, frame.timestamp)
        stats.add(frame.timestamp, decoded.verdict, decoded.lost_frames, decoded.values)

    def _add_channel(self, channel: str) -> None:
        if len(self.channels) >= MAX_CHANNELS:
            raise LogError(f"more than {MAX_CHANNELS} channels: not a bus log")
        self.channels.append(channel)
        for codec in self.decoder.codecs.values():
            self.stats[(channel, codec.frame_id)] = MessageStats(codec, channel=channel)

    def row_name(self, stats: MessageStats) -> str:
        return stats.codec.name if len(self.channels) <= 1 else \
            f"{stats.channel}/{stats.codec.name}"

    def snapshot(self, now: float) -> dict[str, object]:
        start = self.window_start if self.window_start is not None else now
        window = max(0.0, now - start)
        load = self.window_bits / (window * self.bitrate) if window > 0 else None
        if load is not None:
            self.peak_load = max(self.peak_load, load)
        if not self.channels:
            self._add_channel("")          # nothing seen yet: every message is missing
        messages = {self.row_name(s): s.figures(now, window) for s in self.stats.values()}
        snap: dict[str, object] = {
            "time": now,
            "window_s": window,
            "bitrate": self.bitrate,
            "frames": self.frames,
            "window_frames": self.window_frames,
            "bus_load": load,
            "bus_load_peak": self.peak_load if load is not None else None,
            "messages": messages,
            "unknown_ids": dict(self.unknown),
            "error_frames": self.error_frames,
            "error_classes": dict(self.error_classes),
            "kernel_drops": self.kernel_drops,
            "controller": self.controller_view(now),
        }
        for stats in self.stats.values():
            stats.reset_window()
        self.window_start = now
        self.window_bits = 0
        self.window_frames = 0
        return snap

    def controller_view(self, now: float) -> dict[str, object] | None:
        seen = [s for s in self.stats.values() if s.codec.name == STATUS_MESSAGE and s.values]
        if not seen:
            return None
        stats = max(seen, key=lambda s: s.last or 0.0)       # the channel it came on last
        values = stats.values
        codec = stats.codec

        def label(name: str) -> object:
            signal = codec.by_name.get(name)
            if signal is None or name not in values:
                return None
            value = values[name]
            return signal.choices.get(int(value), value) if signal.choices else value

        view: dict[str, object] = {
            "mode": label("CTRL_MODE"),
            "system_state": label("SYSTEM_STATE"),
            "ltr_predicted": values.get("LTR_PREDICTED"),
            "yaw_rate_ref_deg_s": values.get("YAW_RATE_REF"),
            "speed_ref_km_h": values.get("SPEED_REF"),
            "faults": [name.removeprefix("FAULT_") for name, value in values.items()
                       if name.startswith("FAULT_") and value],
            "overrun_count": values.get("OVERRUN_COUNT"),
            "age_ms": None if stats.last is None else (now - stats.last) * 1e3,
        }
        diag = self.stats.get((stats.channel, self.decoder.by_name[DIAG_MESSAGE].frame_id)) \
            if DIAG_MESSAGE in self.decoder.by_name else None
        if diag is not None and diag.values:
            d = diag.values
            status = diag.codec.by_name.get("SOLVER_STATUS")
            solver = d.get("SOLVER_STATUS")
            if status is not None and status.choices and solver is not None:
                solver = status.choices.get(int(solver), solver)
            view.update({"tick_time_max_ms": d.get("TICK_TIME_MAX"),
                         "tick_lateness_max_ms": d.get("TICK_LATENESS_MAX"),
                         "solver_iterations": d.get("SOLVER_ITERATIONS"),
                         "solver_status": solver,
                         "overrun_total": d.get("OVERRUN_TOTAL")})
        return view


def _num(value: object, spec: str, width: int) -> str:
    if value is None:
        return f"{'-':>{width}}"
    return f"{value:>{width}{spec}}"


def render_text(snap: dict[str, object], decoder: FastDecoder, values: bool = True) -> str:
    """The snapshot as a readable block."""
    load = snap["bus_load"]
    peak = snap["bus_load_peak"]
    lines = [
        f"fwid-diag summary  t={snap['time']:.3f}  window {snap['window_s']:.2f} s  "
        f"frames {snap['frames']} (+{snap['window_frames']})  bus load "
        + ("-" if load is None else f"{100 * load:.1f} %") + " at "
        f"{snap['bitrate'] // 1000} kbit/s (peak "
        + ("-" if peak is None else f"{100 * peak:.1f} %")
        + ", worst-case stuffing)"
        + (f"  kernel drops {snap['kernel_drops']}" if snap.get("kernel_drops") else ""),
        f"{'message':<17} {'id':>3} {'frames':>8} {'Hz':>7} {'DBC Hz':>6} {'period':>7} "
        f"{'jitter':>7} {'maxdev':>7} {'crc':>5} {'ctr':>5} {'lost':>5} {'dlc':>4} "
        f"{'range':>5} {'age ms':>8} {'tmo':>4}  status",
    ]
    messages: dict[str, dict[str, object]] = snap["messages"]  # type: ignore[assignment]
    for name, m in sorted(messages.items(), key=lambda item: (item[1]["channel"],
                                                             item[1]["id"])):
        lines.append(
            f"{name:<17} {m['id']:>3X} {m['count']:>8} {_num(m['rate_hz'], '.1f', 7)} "
            f"{_num(m['dbc_rate_hz'], '.0f', 6)} {_num(m['period_ms'], '.2f', 7)} "
            f"{_num(m['jitter_ms'], '.2f', 7)} {_num(m['max_dev_ms'], '.2f', 7)} "
            f"{m['crc_errors']:>5} {m['counter_errors']:>5} {m['lost_frames']:>5} "
            f"{m['dlc_errors']:>4} {m['range_errors']:>5} {_num(m['age_ms'], '.0f', 8)} "
            f"{m['timeouts']:>4}  {m['status']}")
    lines.append("(period, jitter = std of the period, maxdev = max |period - DBC cycle|: ms)")
    unknown: dict[str, int] = snap["unknown_ids"]  # type: ignore[assignment]
    if unknown:
        top = sorted(unknown.items(), key=lambda item: -item[1])[:8]
        lines.append(f"unknown ids: {len(unknown)} ids, {sum(unknown.values())} frames: "
                     + " ".join(f"{k}x{v}" for k, v in top) + (" ..." if len(unknown) > 8 else ""))
    classes: dict[str, int] = snap["error_classes"]  # type: ignore[assignment]
    lines.append(f"error frames: {snap['error_frames']}" + (
        "  " + " ".join(f"{k}={v}" for k, v in sorted(classes.items())) if classes else ""))
    view = snap["controller"]
    if isinstance(view, dict):
        faults = view["faults"] or ["none"]
        line = (f"controller: mode {view['mode']}  state {view['system_state']}  "
                f"LTR {_fmt(view['ltr_predicted'], '.3f')}  yaw ref "
                f"{_fmt(view['yaw_rate_ref_deg_s'], '.1f')} deg/s  speed ref "
                f"{_fmt(view['speed_ref_km_h'], '.2f')} km/h  faults {','.join(faults)}  "
                f"overruns {view['overrun_count']}  age {_fmt(view['age_ms'], '.0f')} ms")
        lines.append(line)
        if "solver_status" in view:
            lines.append(f"            tick max {_fmt(view['tick_time_max_ms'], '.2f')} ms  "
                         f"lateness max {_fmt(view['tick_lateness_max_ms'], '.2f')} ms  "
                         f"solver {view['solver_status']} ({view['solver_iterations']} it)  "
                         f"overruns total {view['overrun_total']}")
    else:
        lines.append("controller: no CTRL_STATUS received")
    if values:
        lines.append("last values:")
        for name, m in sorted(messages.items(), key=lambda item: (item[1]["channel"],
                                                                 item[1]["id"])):
            vals: dict[str, float] = m["values"]  # type: ignore[assignment]
            if not vals:
                continue
            codec = decoder.codecs[m["id"]]
            text = " ".join(f"{s.name}={format_value(s, vals[s.name])}"
                            for s in codec.signals if s.name not in E2E)
            lines.append(f"  {name:<17} {text}")
    return "\n".join(lines)


def _fmt(value: object, spec: str) -> str:
    return "-" if value is None else format(value, spec)

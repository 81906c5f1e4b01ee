"""``fwid-diag dump``: one line per frame, the same for a live bus and for a log file."""

from __future__ import annotations

from collections.abc import Iterable
from typing import IO

from fwid.diagnostics.decode import FastDecoder
from fwid.diagnostics.filters import Selection
from fwid.diagnostics.formatting import LineFormatter
from fwid.diagnostics.frames import Frame

FLUSH_EVERY = 0.1   # s of frame time between flushes while frames keep coming


def dump(frames: Iterable[Frame | None], decoder: FastDecoder, selection: Selection,
         out: IO[str], as_json: bool = False, count: int = 0, show_e2e: bool = False,
         errors: bool = True) -> int:
    """Write a line per selected frame to ``out``; ``None`` items (idle bus) flush it.
    Stops after ``count`` frames when ``count`` > 0. Returns the number of lines written."""
    formatter = LineFormatter(decoder, selection, show_e2e)
    render = formatter.json if as_json else formatter.text
    passes = selection.passes_id
    decode = decoder.decode
    write = out.write
    written = 0
    last_flush = 0.0
    for frame in frames:
        if frame is None:
            out.flush()
            continue
        if frame.is_error:
            if not errors:
                continue
            decoded = None
        elif not passes(frame.arbitration_id, frame.is_extended):
            continue
        elif frame.is_remote:
            decoded = None
        else:
            decoded = decode(frame.arbitration_id, frame.data, frame.is_extended, frame.channel,
                             frame.is_fd, frame.timestamp)
            if decoded.name is None and selection.restricts_signals:
                continue
        write(render(frame, decoded))
        write("\n")
        written += 1
        if count and written >= count:
            break
        if frame.timestamp - last_flush >= FLUSH_EVERY:
            out.flush()
            last_flush = frame.timestamp
    out.flush()
    return written

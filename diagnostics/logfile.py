"""Log files: candump ``-L`` reading and writing (own, fast), python-can's other formats by
suffix (.asc, .blf, .trc, .csv, ...), and rotation by size or by time.

candump -L lines: ``(1579857014.345944) can0 486#82967A6B``; ``123#R`` is a remote request,
``##<flags><data>`` a CAN FD frame, an 8-digit identifier an extended one, and an identifier
with CAN_ERR_FLAG (0x20000000) an error frame (the class bits are kept; python-can's own reader
drops them). Identifiers are exactly 3 or 8 hex digits (``0x100``, ``-1``, ``1234`` are not
candump's and are refused), payloads at most 8 bytes (64 for FD), lines at most
:data:`MAX_LINE` characters (a longer one is refused, never read whole). Standard input is read
as bytes: a non-ASCII byte is a bad line, never a decoding traceback.

Reading never raises for what the file holds: a bad line is :class:`LogError` with its number;
a log that ends early (a last line cut short, a BLF file whose writer never finished or that
was cut) is read as far as it goes, with one warning on stderr saying how many frames were read.

Recording loses at most the last :data:`fwid.diagnostics.record.FLUSH_EVERY` (0.5 s) on a crash
in every format it writes: the candump, ASC, TRC and CSV writers are flushed, the BLF writer's
container is closed and written at each flush (BLF otherwise keeps up to 128 KiB, ~2,700
frames, in memory). Formats that cannot promise that (python-can's SQLite, MF4) are refused.
ASC files carry a wall-clock date without a zone: fwid-diag reads and writes it as UTC, so
timestamps do not depend on the reader's or the writer's time zone.
"""

from __future__ import annotations

import io
import math
import re
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import can

from fwid.diagnostics.frames import CAN_EFF_MASK, CAN_ERR_FLAG, Frame

MAX_LINE = 512      # characters: a candump -L FD line with 64 bytes is about 200
RECORD_SUFFIXES = (".log", ".candump", ".asc", ".blf", ".trc", ".csv")
_IDENT = re.compile(r"^(?:[0-9A-Fa-f]{3}|[0-9A-Fa-f]{8})$")
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


class LogError(Exception):
    """A log that cannot be read or written."""


def warn(message: str) -> None:
    print(f"fwid-diag: warning: {message}", file=sys.stderr)


def _parse_candump_line(line: str) -> Frame | None:
    line = line.strip()
    if not line or line.startswith(("#", "//")):
        return None
    fields = line.split()
    if len(fields) < 3 or not fields[0].startswith("(") or not fields[0].endswith(")"):
        raise ValueError("not a candump -L line")
    timestamp = float(fields[0][1:-1])
    if not math.isfinite(timestamp):
        raise ValueError("the timestamp is not a finite number")
    channel = fields[1]
    ident, sep, payload = fields[2].partition("#")
    if not sep or not ident:
        raise ValueError("no <id>#<data>")
    if not _IDENT.match(ident):
        raise ValueError(f"identifier {ident[:12]!r} is not 3 or 8 hex digits")
    can_id = int(ident, 16)
    is_error = bool(can_id & CAN_ERR_FLAG) and len(ident) == 8
    is_extended = len(ident) == 8 and not is_error
    arbitration_id = can_id & (CAN_EFF_MASK if is_extended else 0x1FFFFFFF)
    if is_error:
        arbitration_id = can_id & 0x1FFFFFFF
    if payload.startswith("#"):        # CAN FD: ##<flags><data>
        data = _hex(payload[2:], 64)
        if len(data) not in FD_LENGTHS:
            raise ValueError(f"{len(data)} bytes is not a CAN FD length")
        return Frame(timestamp, channel, arbitration_id, data, is_extended=is_extended,
                     is_fd=True)
    if payload[:1] in ("R", "r"):
        if len(payload) > 2 or (len(payload) == 2 and payload[1] not in "012345678"):
            raise ValueError(f"bad remote request {payload[:12]!r}")
        dlc = int(payload[1:], 16) if len(payload) > 1 else 0
        return Frame(timestamp, channel, arbitration_id, b"", is_extended=is_extended,
                     is_remote=True, dlc=dlc)
    return Frame(timestamp, channel, arbitration_id, _hex(payload, 8),
                 is_extended=is_extended, is_error=is_error)


def _hex(text: str, limit: int) -> bytes:
    if len(text) > 2 * limit:
        raise ValueError(f"payload is not 0 to {limit} bytes of hex")
    try:
        return bytes.fromhex(text)      # (no white space can be left after split())
    except ValueError:
        raise ValueError(f"payload is not 0 to {limit} bytes of hex") from None


def read_candump(handle: IO[str], name: str = "<stdin>") -> Iterator[Frame]:
    """Frames of a candump -L text, read in blocks: no line longer than MAX_LINE is ever held
    whole, and a last line cut short ends the log with a warning."""
    frames = 0
    number = 0
    rest = ""
    while True:
        block = handle.read(1 << 16)
        lines = (rest + block).split("\n")
        rest = lines.pop()                  # no newline yet: the start of the next line
        if len(rest) > MAX_LINE:
            lines.append(rest)              # reported as too long below, never read on
        for line in lines:
            number += 1
            if len(line) > MAX_LINE:
                raise LogError(f"{name}:{number}: line longer than {MAX_LINE} characters: "
                               f"{line[:40]!a}...")
            try:
                frame = _parse_candump_line(line)
            except ValueError as error:
                raise LogError(f"{name}:{number}: {error}: {line.strip()[:60]!a}") from None
            if frame is not None:
                frames += 1
                yield frame
        if not block:
            break
    if rest.strip():                        # only the last line can lack its newline
        try:
            frame = _parse_candump_line(rest)
        except ValueError:
            warn(f"{name}: the last line ({number + 1}) is cut short: the log is truncated; "
                 f"{frames} frames read")
            return
        if frame is not None:
            yield frame


def read_log(path: str, default_channel: str = "can0") -> Iterator[Frame]:
    """Frames of a log: ``-`` is candump -L on stdin; .log candump -L; others python-can's."""
    if path == "-":
        # bytes, whatever the locale: a non-ASCII byte becomes U+FFFD and a bad line
        stdin = io.TextIOWrapper(sys.stdin.buffer, encoding="ascii", errors="replace",
                                 newline="\n")
        yield from read_candump(stdin, "<stdin>")
        return
    file = Path(path)
    if not file.is_file():
        raise LogError(f"cannot read log {path}: no such file")
    if file.suffix.lower() in (".log", ".candump"):
        try:
            handle = file.open(encoding="ascii", errors="replace")
        except OSError as error:
            raise LogError(f"cannot read log {path}: {error.strerror}") from None
        with handle:
            yield from read_candump(handle, path)
        return
    # python-can's readers raise whatever their parser meets (BLFParseError, struct.error,
    # ValueError, ...): any of them means the file is not readable as that format.
    try:
        # ASC stores times relative to a header date: ask for absolute ones, as candump has.
        extra = {"relative_timestamp": False} if file.suffix.lower() == ".asc" else {}
        reader = can.LogReader(path, **extra)
    except Exception as error:
        raise LogError(f"cannot read log {path}: {error}") from None
    frames = 0
    try:
        for message in reader:
            frames += 1
            yield Frame.from_message(message, default_channel)
    except Exception as error:
        raise LogError(f"cannot read log {path}: {error or type(error).__name__} "
                       f"(after {frames} frames)") from None
    finally:
        reader.stop()
    if file.suffix.lower() == ".blf":
        _check_blf_end(reader, file, frames)


def _check_blf_end(reader: can.BLFReader, file: Path, frames: int) -> None:
    """Warn when a BLF file is shorter, or holds fewer frames, than its header says (the
    header is rewritten at every flush while recording, and at stop)."""
    declared = getattr(reader, "file_size", 0)
    objects = getattr(reader, "object_count", 0)
    size = file.stat().st_size
    if size < declared or frames < objects:
        warn(f"{file}: truncated: {size} of {declared} bytes, {frames} of {objects} frames "
             "read")


def candump_line(frame: Frame) -> str:
    """A frame as candump -L writes it (canplayer reads it back)."""
    ident = frame.candump_id()
    if frame.is_remote:
        body = "R" if frame.dlc == 0 else f"R{frame.dlc:X}"
    elif frame.is_fd:
        body = "#0" + frame.data.hex().upper()
    else:
        body = frame.data.hex().upper()
    return f"({frame.timestamp:.6f}) {frame.channel} {ident}#{body}\n"


class CandumpWriter:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: IO[str] = path.open("w", encoding="ascii", buffering=1 << 16)
        self.size = 0

    def write(self, frame: Frame) -> None:
        line = candump_line(frame)
        self._file.write(line)
        self.size += len(line)

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class CanWriter:
    """python-can's writer for the suffix (ASC, BLF, TRC, CSV, ...)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            self._writer = can.Logger(str(path))
        except ValueError as error:
            raise LogError(f"cannot write {path}: {error}") from None
        self._count = 0

    @property
    def size(self) -> int:
        file_size = getattr(self._writer, "file_size", None)
        if callable(file_size):
            return int(file_size())
        return self.path.stat().st_size if self.path.exists() else 0

    def write(self, frame: Frame) -> None:
        self._writer.on_message_received(frame.to_message())

    def flush(self) -> None:
        file = getattr(self._writer, "file", None)
        if not isinstance(file, io.IOBase) or file.closed:
            return
        if isinstance(self._writer, can.BLFWriter):
            # BLF keeps frames in a container buffer until 128 KiB, and writes its header
            # (start time, object count, size) only at stop: write both as they stand, so a
            # crash leaves a readable file with absolute times (python-can's own private
            # methods; BLFWriter has no public flush).
            self._writer._flush()
            end = file.tell()
            file.seek(0)
            self._writer._write_header(end)
            file.seek(end)
        file.flush()

    def close(self) -> None:
        self._writer.stop()


def open_writer(path: Path) -> CandumpWriter | CanWriter:
    if path.suffix.lower() not in RECORD_SUFFIXES:
        raise LogError(f"cannot record {path.suffix or 'a file without suffix'}: only "
                       f"{', '.join(RECORD_SUFFIXES)} lose at most the last 0.5 s on a crash")
    try:
        if path.suffix.lower() in (".log", ".candump"):
            return CandumpWriter(path)
        return CanWriter(path)
    except OSError as error:
        raise LogError(f"cannot write {path}: {error.strerror}") from None


class RotatingRecorder:
    """Writes frames to ``path``, or with rotation to ``stem.000.suffix``, ``stem.001...``,
    starting a new file when the current one reached ``max_bytes`` or spans ``max_seconds``
    of frame time."""

    def __init__(self, path: Path, max_bytes: int = 0, max_seconds: float = 0.0) -> None:
        self.base = path
        self.max_bytes = max_bytes
        self.max_seconds = max_seconds
        self.rotating = max_bytes > 0 or max_seconds > 0
        self.paths: list[Path] = []
        self.frames = 0
        self._first_time: float | None = None
        self._writer = self._open_next()

    def _open_next(self) -> CandumpWriter | CanWriter:
        if self.rotating:
            suffix = "".join(self.base.suffixes[-1:])
            stem = self.base.name[: len(self.base.name) - len(suffix)]
            path = self.base.with_name(f"{stem}.{len(self.paths):03d}{suffix}")
        else:
            path = self.base
        writer = open_writer(path)
        self.paths.append(path)
        return writer

    def write(self, frame: Frame) -> None:
        if self.rotating:
            if self._first_time is None:
                self._first_time = frame.timestamp
            elif ((self.max_seconds > 0 and frame.timestamp - self._first_time
                   >= self.max_seconds)
                  or (self.max_bytes > 0 and self._writer.size >= self.max_bytes)):
                self._writer.close()
                self._writer = self._open_next()
                self._first_time = frame.timestamp
        self._writer.write(frame)
        self.frames += 1

    def flush(self) -> None:
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()

"""Log files: candump ``-L`` reading and writing (own, fast), python-can's other formats by
suffix (.asc, .blf, .trc, .csv, ...), and rotation by size or by time.

candump -L lines: ``(1579857014.345944) can0 486#82967A6B``; ``123#R`` is a remote request,
``##<flags><data>`` a CAN FD frame, an 8-digit identifier an extended one, and an identifier
with CAN_ERR_FLAG (0x20000000) an error frame (the class bits are kept; python-can's own reader
drops them).
"""

from __future__ import annotations

import io
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import IO

import can

from fwid.diagnostics.frames import CAN_EFF_MASK, CAN_ERR_FLAG, Frame


class LogError(Exception):
    """A log that cannot be read or written."""


def _parse_candump_line(line: str) -> Frame | None:
    line = line.strip()
    if not line or line.startswith(("#", "//")):
        return None
    fields = line.split()
    if len(fields) < 3 or not fields[0].startswith("(") or not fields[0].endswith(")"):
        raise ValueError("not a candump -L line")
    timestamp = float(fields[0][1:-1])
    channel = fields[1]
    ident, sep, payload = fields[2].partition("#")
    if not sep or not ident:
        raise ValueError("no <id>#<data>")
    can_id = int(ident, 16)
    is_error = bool(can_id & CAN_ERR_FLAG) and len(ident) == 8
    is_extended = len(ident) == 8 and not is_error
    arbitration_id = can_id & (CAN_EFF_MASK if is_extended else 0x1FFFFFFF)
    if is_error:
        arbitration_id = can_id & 0x1FFFFFFF
    if payload.startswith("#"):        # CAN FD: ##<flags><data>
        data = bytes.fromhex(payload[2:])
        return Frame(timestamp, channel, arbitration_id, data, is_extended=is_extended,
                     is_fd=True)
    if payload[:1] in ("R", "r"):
        dlc = int(payload[1:], 16) if len(payload) > 1 else 0
        return Frame(timestamp, channel, arbitration_id, b"", is_extended=is_extended,
                     is_remote=True, dlc=dlc)
    return Frame(timestamp, channel, arbitration_id, bytes.fromhex(payload),
                 is_extended=is_extended, is_error=is_error)


def read_candump(handle: IO[str], name: str = "<stdin>") -> Iterator[Frame]:
    for number, line in enumerate(handle, 1):
        try:
            frame = _parse_candump_line(line)
        except ValueError as error:
            raise LogError(f"{name}:{number}: {error}: {line.strip()[:60]!r}") from None
        if frame is not None:
            yield frame


def read_log(path: str, default_channel: str = "can0") -> Iterator[Frame]:
    """Frames of a log: ``-`` is candump -L on stdin; .log candump -L; others python-can's."""
    if path == "-":
        yield from read_candump(sys.stdin, "<stdin>")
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
    try:
        for message in reader:
            yield Frame.from_message(message, default_channel)
    except Exception as error:
        raise LogError(f"cannot read log {path}: {error}") from None
    finally:
        reader.stop()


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
        if isinstance(file, io.IOBase) and not file.closed:
            file.flush()

    def close(self) -> None:
        self._writer.stop()


def open_writer(path: Path) -> CandumpWriter | CanWriter:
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

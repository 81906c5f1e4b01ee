"""Log files: our candump -L writer/reader against python-can's, ASC/BLF writers, rotation."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from fwid.diagnostics.frames import Frame
from fwid.diagnostics.logfile import RotatingRecorder, candump_line, read_log
from fwid.diagnostics.synth import hil_frames

ODD = [Frame(1.5, "vcan0", 0x123, b"", is_remote=True, dlc=0),
       Frame(1.6, "vcan0", 0x1ABCDEF0, b"\x01\x02\x03", is_extended=True),
       Frame(1.7, "can1", 0x7FF, b""),
       Frame(1.8, "vcan0", 0x000, bytes(8))]


def test_candump_lines_are_what_candump_writes() -> None:
    assert candump_line(Frame(1579857014.345944, "can0", 0x486, bytes.fromhex("82967A6B"))) \
        == "(1579857014.345944) can0 486#82967A6B\n"
    assert [candump_line(f) for f in ODD] == [
        "(1.500000) vcan0 123#R\n", "(1.600000) vcan0 1ABCDEF0#010203\n",
        "(1.700000) can1 7FF#\n", "(1.800000) vcan0 000#0000000000000000\n"]
    error = Frame(2.0, "vcan0", 0x004, bytes([0, 4, 0, 0, 0, 0, 0, 0]), is_error=True)
    assert candump_line(error) == "(2.000000) vcan0 20000004#0004000000000000\n"


def test_our_log_reads_back_with_python_can_and_with_us(tmp_path: Path, contract) -> None:
    frames = [*hil_frames(contract, 0.2), *ODD]
    recorder = RotatingRecorder(tmp_path / "out.log")
    for frame in frames:
        recorder.write(frame)
    recorder.close()
    with can.CanutilsLogReader(str(tmp_path / "out.log")) as reader:
        theirs = [Frame.from_message(m) for m in reader]
    ours = list(read_log(str(tmp_path / "out.log")))
    for got in (theirs, ours):
        assert [f.key() for f in got] == [f.key() for f in frames]
        assert [f.timestamp for f in got] == pytest.approx([f.timestamp for f in frames],
                                                           abs=1e-6)
        assert [f.channel for f in got] == [f.channel for f in frames]


def test_error_frames_keep_their_classes(tmp_path: Path) -> None:
    log = tmp_path / "err.log"
    log.write_text("(2.000000) vcan0 20000044#0010000000000000\n")
    (frame,) = read_log(str(log))
    assert frame.is_error and frame.arbitration_id == 0x44


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_python_can_formats_by_suffix(tmp_path: Path, contract, suffix: str) -> None:
    frames = list(hil_frames(contract, 0.1))
    recorder = RotatingRecorder(tmp_path / f"out{suffix}")
    for frame in frames:
        recorder.write(frame)
    recorder.close()
    got = list(read_log(str(tmp_path / f"out{suffix}")))
    assert [f.key() for f in got] == [f.key() for f in frames]


def test_rotation_by_size(tmp_path: Path, contract) -> None:
    frames = list(hil_frames(contract, 1.0))
    recorder = RotatingRecorder(tmp_path / "out.log", max_bytes=20_000)
    for frame in frames:
        recorder.write(frame)
    recorder.close()
    assert [p.name for p in recorder.paths][:2] == ["out.000.log", "out.001.log"]
    sizes = [p.stat().st_size for p in recorder.paths]
    assert len(sizes) == -(-sum(sizes) // 20_000)          # full files but the last
    assert all(s <= 20_000 + 60 for s in sizes)            # at most one line beyond
    again = [f for p in recorder.paths for f in read_log(str(p))]
    assert [f.key() for f in again] == [f.key() for f in frames]


def test_rotation_by_time(tmp_path: Path, contract) -> None:
    frames = list(hil_frames(contract, 1.0))
    recorder = RotatingRecorder(tmp_path / "out.blf", max_seconds=0.25)
    for frame in frames:
        recorder.write(frame)
    recorder.close()
    assert [p.name for p in recorder.paths] == [f"out.00{i}.blf" for i in range(4)]
    parts = [list(read_log(str(p))) for p in recorder.paths]
    for part in parts:
        assert part[-1].timestamp - part[0].timestamp < 0.25
    assert sum(len(p) for p in parts) == len(frames)

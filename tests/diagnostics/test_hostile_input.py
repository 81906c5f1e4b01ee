"""fwid-diag under hostile but fair input (issue 17): no traceback for anything it reads, a
warning with the frame count for a truncated log, at most 0.5 s lost when the recorder
crashes (every format), counters per channel, FD and extended frames marked and never
judged as contract frames, strict identifiers, bounded lines and memory, .asc times
independent of the time zone."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import can
import pytest

from fwid.diagnostics.decode import FastDecoder
from fwid.diagnostics.filters import FilterError, parse_filter
from fwid.diagnostics.frames import Frame
from fwid.diagnostics.logfile import MAX_LINE, RECORD_SUFFIXES, LogError, candump_line, read_log
from fwid.diagnostics.record import FLUSH_EVERY
from fwid.diagnostics.summary import MAX_UNKNOWN_IDS, BusSummary
from fwid.diagnostics.synth import hil_frames

from .conftest import ROOT


def no_traceback(result) -> None:
    assert "Traceback" not in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) <= 2, result.stderr


def write_candump(path: Path, frames) -> list[Frame]:
    frames = list(frames)
    path.write_text("".join(candump_line(f) for f in frames))
    return frames


def test_non_utf8_bytes_on_stdin_are_a_bad_line_not_a_traceback(tmp_path):
    data = b"(1.000000) can0 110#\xff\xfe\n"
    done = subprocess.run([sys.executable, "-m", "fwid.diagnostics.cli", "dump", "--log", "-"],
                          input=data, capture_output=True, timeout=60, cwd=ROOT,
                          env={**os.environ, "LANG": "C.UTF-8", "LC_ALL": "C.UTF-8"})
    stderr = done.stderr.decode("ascii")              # the message itself is ASCII
    assert done.returncode == 1 and "Traceback" not in stderr, stderr
    assert "<stdin>:1: payload is not 0 to 8 bytes of hex" in stderr, stderr


@pytest.mark.parametrize("line", [
    "(1.0) can0 0x100#00", "(1.0) can0 -1#00", "(1.0) can0 1234#00", "(1.0) can0 1234567#00",
    "(1.0) can0 110#001122334455667788", "(1.0) can0 110#0", "(nan) can0 110#00",
    "(1.0) can0 110#R9", "(1.0) can0 110##0" + "00" * 9,
], ids=["0x-prefix", "negative", "4-digits", "7-digits", "9-bytes", "odd-hex", "nan-time",
        "remote-dlc-9", "fd-9-bytes"])
def test_strict_candump_lines(tmp_path, cli, line):
    log = tmp_path / "bad.log"
    log.write_text(line + "\n")
    with pytest.raises(LogError, match=r"bad.log:1: "):
        list(read_log(str(log)))
    result = cli("dump", "--log", str(log))
    assert result.returncode == 1
    no_traceback(result)


@pytest.mark.parametrize("text", ["0x100:7FF", "-1:7FF", "1234:7FF", "1234567:7FF",
                                  "110:1234", "800:7FF"])
def test_strict_filter_identifiers(text):
    with pytest.raises(FilterError):
        parse_filter(text)


def test_filter_identifiers_candump_takes():
    assert parse_filter("110:7F0").mask == 0x7F0
    extended = parse_filter("18FEF100:1FFFFFFF")
    assert extended.can_id == 0x18FEF100 and extended.extended is True


def test_a_huge_line_is_refused_not_read_whole(tmp_path, cli):
    log = tmp_path / "huge.log"
    with log.open("w") as handle:
        handle.write("(1.000000) can0 110#" + "00" * 8 + "\n")
        handle.write("(1.000001) can0 110#" + "0" * 50_000_000 + "\n")
    done = subprocess.run(["/usr/bin/time", "-f", "%M", sys.executable, "-m",
                           "fwid.diagnostics.cli", "dump", "--log", str(log)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    peak_kb = int(done.stderr.strip().splitlines()[-1])
    assert done.returncode == 1, done.stderr
    assert f"huge.log:2: line longer than {MAX_LINE} characters" in done.stderr
    assert "Traceback" not in done.stderr
    assert peak_kb < 150_000, peak_kb          # the 50 MB line was never held (was 252 MB)


def test_truncated_candump_log_warns_with_the_frames_read(tmp_path, contract, cli):
    log = tmp_path / "cut.log"
    frames = write_candump(log, hil_frames(contract, 0.1))
    text = log.read_text()
    log.write_text(text[: text.rindex("\n") - 5])      # the last line cut in the middle
    result = cli("dump", "--log", str(log))
    assert result.returncode == 0
    assert len(result.stdout.splitlines()) == len(frames) - 1
    assert f"is cut short: the log is truncated; {len(frames) - 1} frames read" in result.stderr


@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.8, 0.99])
def test_truncated_blf_warns_with_the_frames_read(tmp_path, contract, cli, fraction):
    whole = tmp_path / "whole.blf"
    frames = list(hil_frames(contract, 1.0))
    with can.Logger(str(whole)) as writer:
        for frame in frames:
            writer.on_message_received(frame.to_message())
    data = whole.read_bytes()
    cut = tmp_path / "cut.blf"
    cut.write_bytes(data[: int(len(data) * fraction)])
    result = cli("dump", "--log", str(cut))
    read = len(result.stdout.splitlines())
    assert result.returncode == 0, result.stderr
    no_traceback(result)
    assert read < len(frames)
    assert f"truncated: {len(data[: int(len(data) * fraction)])} of {len(data)} bytes, " \
           f"{read} of {len(frames)} frames read" in result.stderr, result.stderr
    complete = cli("dump", "--log", str(whole))
    assert complete.stderr == "" and len(complete.stdout.splitlines()) == len(frames)


CRASH = textwrap.dedent("""
    import os, signal, sys
    from pathlib import Path
    from fwid.diagnostics.frames import Frame
    from fwid.diagnostics.logfile import RotatingRecorder
    from fwid.diagnostics.record import record
    recorder = RotatingRecorder(Path(sys.argv[1]))
    frames = (Frame(1.7e9 + i / 1000, "vcan0", 0x110, bytes([i & 0xFF] * 8))
              for i in range(int(sys.argv[2])))
    record(frames, recorder)
    os.kill(os.getpid(), signal.SIGKILL)        # no close, no stop: a crash
""")


@pytest.mark.parametrize("suffix", RECORD_SUFFIXES)
def test_a_crashed_recorder_loses_at_most_half_a_second(tmp_path, suffix):
    """1,000 frames/s for 3 s, then SIGKILL: the file reads back with absolute times up to at
    most FLUSH_EVERY (0.5 s) before the last frame (BLF lost up to 128 KiB before)."""
    path = tmp_path / f"crash{suffix}"
    done = subprocess.run([sys.executable, "-c", CRASH, str(path), "3000"], cwd=ROOT,
                          capture_output=True, timeout=60)
    assert done.returncode == -9, done.stderr
    got = list(read_log(str(path)))
    last = 1.7e9 + 2.999
    assert got, suffix
    assert last - got[-1].timestamp <= FLUSH_EVERY + 1e-3, (suffix, len(got))
    assert got[0].timestamp == pytest.approx(1.7e9, abs=1e-3)     # absolute, also in BLF


def test_formats_that_cannot_promise_it_are_refused(tmp_path, cli):
    result = cli("record", "--channel", "vcan0", "--interface", "virtual",
                 str(tmp_path / "out.db"), "--duration", "0.1")
    assert result.returncode == 1 and "cannot record .db" in result.stderr, result.stderr


def two_channel_log(contract) -> list[Frame]:
    """Both buses carry the same messages with their own counters, interleaved."""
    can0 = list(hil_frames(contract, 0.5))
    can1 = [Frame(f.timestamp + 0.0003, "can1", f.arbitration_id, f.data) for f in can0]
    return sorted(can0 + can1, key=lambda f: f.timestamp)


def test_counters_are_per_channel(contract, decoder):
    verdicts = [decoder.decode(f.arbitration_id, f.data, False, f.channel).verdict.value
                for f in two_channel_log(contract)]
    assert set(verdicts) == {"first", "ok", "unverified"}, set(verdicts)


def test_summary_rows_per_channel(tmp_path, contract, cli):
    log = tmp_path / "any.log"
    write_candump(log, two_channel_log(contract))
    result = cli("summary", "--log", str(log), "--json")
    assert result.returncode == 0, result.stderr
    messages = json.loads(result.stdout)["messages"]
    for channel in ("vcan0", "can1"):
        row = messages[f"{channel}/WHEEL_SPEEDS"]
        assert row["counter_errors"] == 0 and row["channel"] == channel
        assert row["period_ms"] == pytest.approx(10.0, abs=0.01)


def test_fd_and_extended_frames_are_marked_and_not_judged(tmp_path, contract, cli):
    """An FD and an extended frame on CTRL_STATUS' identifier (a classic message), with a
    payload that would be a valid contract frame: neither is decoded or gets a verdict, both
    are marked."""
    (good,) = [f for f in hil_frames(contract, 0.01) if f.arbitration_id == 0x200]
    fd = Frame(1.0, "vcan0", 0x200, good.data, is_fd=True)
    ext = Frame(1.001, "vcan0", 0x200, good.data, is_extended=True)
    log = tmp_path / "fd.log"
    write_candump(log, [fd, ext])
    text = cli("dump", "--log", str(log)).stdout.splitlines()
    assert text[0].startswith("(1.000000) vcan0 200 [8] FD ") and \
        text[0].endswith("? unknown_id (fd frame, not a contract frame)"), text
    assert " 00000200 [8] EXT " in text[1] and text[1].endswith(
        "? unknown_id (extended frame, not a contract frame)"), text
    records = [json.loads(line) for line in cli("dump", "--json", "--log", str(log))
               .stdout.splitlines()]
    assert [(r["fd"], r["extended"], r["message"], r["verdict"]) for r in records] == [
        (True, False, None, "unknown_id"), (False, True, None, "unknown_id")]
    snap = json.loads(cli("summary", "--json", "--log", str(log)).stdout)
    assert snap["unknown_ids"] == {"200 fd": 1, "00000200x": 1}
    assert snap["messages"]["CTRL_STATUS"]["count"] == 0


def test_summary_memory_does_not_grow_with_the_log(contract):
    decoder = FastDecoder(contract)
    summary = BusSummary(decoder)
    frames = list(hil_frames(contract, 10.0))

    def feed(rounds: int, offset: float) -> None:
        for r in range(rounds):
            for f in frames:
                summary.add(Frame(f.timestamp + offset + 10.0 * r, f.channel, f.arbitration_id,
                                  f.data))

    feed(2, 0.0)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    feed(10, 20.0)                               # 100,000 frames more
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 100_000, grown                # was ~39 MB per million frames


def test_unknown_identifiers_are_bounded(contract):
    summary = BusSummary(FastDecoder(contract))
    for i in range(5000):
        summary.add(Frame(float(i), "vcan0", 0x10000 + i, b"", is_extended=True))
    unknown = summary.snapshot(5000.0)["unknown_ids"]
    assert len(unknown) == MAX_UNKNOWN_IDS + 1 and unknown["other"] == 5000 - MAX_UNKNOWN_IDS


ASC_WRITE = textwrap.dedent("""
    import sys, can
    with can.Logger(sys.argv[1]) as writer:
        writer.on_message_received(can.Message(timestamp=1_700_000_000.25, arbitration_id=0x7F0,
                                               data=b"\\x01", is_extended_id=False))
""")


@pytest.mark.parametrize("zone", ["UTC", "Asia/Kolkata", "America/New_York"])
def test_asc_times_do_not_depend_on_the_time_zone(tmp_path, zone):
    """The same .asc file reads the same in every zone: fwid-diag takes its date as UTC."""
    path = tmp_path / "one.asc"
    subprocess.run([sys.executable, "-c", ASC_WRITE, str(path)], check=True, cwd=ROOT,
                   env={**os.environ, "TZ": "UTC"}, timeout=60)
    done = subprocess.run([sys.executable, "-m", "fwid.diagnostics.cli", "dump", "--json",
                           "--log", str(path)], capture_output=True, text=True, timeout=60,
                          cwd=ROOT, env={**os.environ, "TZ": zone})
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["timestamp"] == pytest.approx(1_700_000_000.25, abs=1e-3)


@pytest.mark.parametrize(("dbc", "expected"), [
    ("absent.dbc", "no such file"),
    ("garbage.dbc", "not a DBC with the bus contract"),
    ("plain.dbc", "not a DBC with the bus contract"),
])
def test_dbc_that_is_missing_or_not_a_contract(tmp_path, cli, dbc, expected):
    (tmp_path / "garbage.dbc").write_text("garbage\n")
    (tmp_path / "plain.dbc").write_text('VERSION ""\nBO_ 1 A: 8 X\n SG_ S : 0|8@1+ (1,0) '
                                        '[0|255] "" X\n')
    log = tmp_path / "x.log"
    log.write_text("(1.000000) can0 110#00\n")
    result = cli("--dbc", str(tmp_path / dbc), "dump", "--log", str(log))
    assert result.returncode == 2 and expected in result.stderr, result.stderr
    no_traceback(result)


def test_closed_stdout(tmp_path, contract):
    log = tmp_path / "x.log"
    write_candump(log, hil_frames(contract, 0.05))
    done = subprocess.run(["sh", "-c", f'exec "$0" -m fwid.diagnostics.cli dump --log {log} '
                           ">&-", sys.executable], capture_output=False, stderr=subprocess.PIPE,
                          text=True, timeout=60, cwd=ROOT)
    assert done.returncode == 1 and done.stderr.strip() == "fwid-diag: standard output is closed"

"""``fwid-diag`` on files: log decode (path and stdin, candump -L, ASC, BLF) gives the same
lines; it agrees with ``cantools decode``; user errors are one line and a non-zero exit."""

from __future__ import annotations

import json
import re
from pathlib import Path

import can
import pytest

from fwid.diagnostics.logfile import candump_line
from fwid.diagnostics.synth import hil_frames


def write_candump(path: Path, frames) -> list:
    frames = list(frames)
    path.write_text("".join(candump_line(f) for f in frames))
    return frames


def test_log_decode_matches_cantools_decode(tmp_path: Path, contract, cli, cantools_decode,
                                            same_as_cantools) -> None:
    log = tmp_path / "hil.log"
    write_candump(log, hil_frames(contract, 0.5))
    result = cli("dump", "--json", "--e2e", "--log", str(log))
    assert result.returncode == 0, result.stderr
    records = [json.loads(line) for line in result.stdout.splitlines()]
    # no keys given: the secured messages are unverified, the classic ones E2E-judged
    assert {r["verdict"] for r in records} == {"first", "ok", "unverified"}
    same_as_cantools(records, cantools_decode(log))


def test_stdin_and_path_give_the_same_lines(tmp_path: Path, contract, cli) -> None:
    log = tmp_path / "hil.log"
    write_candump(log, hil_frames(contract, 0.2))
    by_path = cli("dump", "--log", str(log))
    by_stdin = cli("dump", "--log", "-", stdin=log.read_text())
    assert by_path.returncode == by_stdin.returncode == 0
    assert by_path.stdout == by_stdin.stdout
    assert len(by_path.stdout.splitlines()) == len(log.read_text().splitlines())


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_asc_and_blf_decode_like_candump_logs(tmp_path: Path, contract, cli, suffix) -> None:
    frames = write_candump(tmp_path / "hil.log", hil_frames(contract, 0.2))
    other = tmp_path / f"hil{suffix}"
    with can.Logger(str(other)) as writer:
        for frame in frames:
            writer.on_message_received(frame.to_message())
    reference = cli("dump", "--json", "--log", str(tmp_path / "hil.log"))
    result = cli("dump", "--json", "--log", str(other))
    assert result.returncode == 0, result.stderr
    want = [json.loads(line) for line in reference.stdout.splitlines()]
    got = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(got) == len(want)
    for a, b in zip(got, want, strict=True):
        assert a["timestamp"] == pytest.approx(b["timestamp"], abs=1e-5)
        for key in ("id", "data", "message", "verdict", "signals", "labels"):
            assert a[key] == b[key]


def test_filters_on_a_log(tmp_path: Path, contract, cli) -> None:
    log = tmp_path / "hil.log"
    write_candump(log, hil_frames(contract, 0.1))
    ids = lambda out: {json.loads(line)["id"] for line in out.splitlines()}  # noqa: E731
    assert ids(cli("dump", "--json", "--log", str(log), "-f", "100:700").stdout) == {
        0x100, 0x110, 0x120, 0x130, 0x140, 0x150, 0x160, 0x170}
    assert ids(cli("dump", "--json", "--log", str(log), "-f", "100~700").stdout) == {
        0x200, 0x210, 0x220, 0x300, 0x301}
    assert ids(cli("dump", "--json", "--log", str(log), "-m", "IMU", "-m", "DRIVER").stdout) \
        == {0x140, 0x160}
    out = cli("dump", "--log", str(log), "-s", "^TRUE_L").stdout.splitlines()
    assert out and all("RIG_TRUTH_EVENTS" in line and line.endswith(tuple("0123456789"))
                       and "TRUE_LTR=" in line and "WHEEL_LIFT" not in line for line in out)


def test_count_stops_early(tmp_path: Path, contract, cli) -> None:
    log = tmp_path / "hil.log"
    write_candump(log, hil_frames(contract, 0.1))
    assert len(cli("dump", "-n", "7", "--log", str(log)).stdout.splitlines()) == 7


def _one_line_error(result, pattern: str) -> None:
    assert result.returncode != 0
    assert result.stdout == ""
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert re.search(pattern, result.stderr), result.stderr


def test_user_errors_are_one_line(tmp_path: Path, cli) -> None:
    _one_line_error(cli("dump", "--log", str(tmp_path / "missing.log")), "no such file")
    garbage = tmp_path / "garbage.log"
    garbage.write_text("(1.0) vcan0 110#0011\nthis is not candump\n")
    result = cli("dump", "--log", str(garbage))
    assert result.returncode != 0 and "garbage.log:2" in result.stderr
    assert "Traceback" not in result.stderr
    bad_blf = tmp_path / "bad.blf"
    bad_blf.write_bytes(b"not a blf file at all" * 10)
    _one_line_error(cli("dump", "--log", str(bad_blf)), "cannot read log")
    _one_line_error(cli("dump", "--log", str(garbage), "-f", "12x:7FF"), "bad filter")
    _one_line_error(cli("dump", "--log", str(garbage), "-m", "NOPE"), "unknown message")
    _one_line_error(cli("dump", "--log", str(garbage), "-s", "("), "regular expression")
    _one_line_error(cli("dump", "--channel", "nosuchcan7"), "cannot open socketcan channel")
    _one_line_error(cli("replay", str(tmp_path / "missing.log")), "no such file")
    _one_line_error(cli("record", "--channel", "nosuchcan7", str(tmp_path / "x.log")),
                    "cannot open")

"""fwid-diag on a real vcan0 against can-utils: cansend/candump/canplayer and cantools decode.

These need vcan0 (scripts/with-vcan); without it they fail, never skip.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import can
import pytest

from fwid.config.keys import published_signers
from fwid.dbc.contract import FrameEncoder
from fwid.diagnostics.frames import Frame
from fwid.diagnostics.logfile import candump_line, read_log
from fwid.diagnostics.synth import hil_frames, values_at

pytestmark = pytest.mark.hil

ROOT = Path(__file__).resolve().parents[2]
PROBE = 0x7F0          # not in the DBC: sent until a tool under test shows it is listening


def start_tool(*args: str, stdout: Path) -> subprocess.Popen[bytes]:
    with stdout.open("wb") as out:
        return subprocess.Popen([sys.executable, "-m", "fwid.diagnostics.cli", *args], stdout=out,
                                stderr=subprocess.PIPE, cwd=ROOT)


def start_candump(channel: str, path: Path) -> subprocess.Popen[bytes]:
    with path.open("wb") as out:
        process = subprocess.Popen(["candump", "-L", "-r", "4194304", channel], stdout=out)
    time.sleep(0.3)
    return process


def cansend(channel: str, frame_id: int, payload: bytes) -> None:
    """One frame with can-utils' cansend: CAN FD with bit-rate switch (``##1``) when longer
    than 8 bytes, as the secured messages are."""
    separator = "##1" if len(payload) > 8 else "#"
    subprocess.run(["cansend", channel, f"{frame_id:03X}{separator}{payload.hex().upper()}"],
                   check=True)


def wait_listening(channel: str, output: Path, process: subprocess.Popen[bytes],
                   timeout: float = 30.0) -> None:
    """Send probe frames until the tool's output shows one (python starts slowly in UML)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert process.poll() is None, process.stderr.read().decode()
        cansend(channel, PROBE, b"\x00")
        time.sleep(0.3)
        text = output.read_text(errors="replace") if output.exists() else ""
        if "7F0" in text or f'"id":{PROBE},' in text:
            return
    pytest.fail(f"fwid-diag did not start listening on {channel} within {timeout} s")


def stop(process: subprocess.Popen[bytes]) -> tuple[int, str]:
    process.send_signal(signal.SIGTERM)
    code = process.wait(15)
    return code, process.stderr.read().decode() if process.stderr else ""


def without_probes(frames: list[Frame]) -> list[Frame]:
    return [f for f in frames if f.arbitration_id != PROBE]


def test_cansend_candump_decode_like_cantools(vcan: str, tmp_path: Path, contract, cli,
                                              cantools_decode, same_as_cantools) -> None:
    live_out = tmp_path / "live.jsonl"
    live = start_tool("dump", "--json", "--e2e", "--channel", vcan, stdout=live_out)
    wait_listening(vcan, live_out, live)
    recorded = tmp_path / "candump.log"
    candump = start_candump(vcan, recorded)
    encoder = FrameEncoder(contract, published_signers())
    for t in (0.0, 0.5, 1.0):
        for name in contract.messages:
            cansend(vcan, *encoder.encode(name, values_at(contract, name, t)))
    time.sleep(0.5)
    candump.send_signal(signal.SIGTERM)
    candump.wait(5)
    code, stderr = stop(live)
    assert code == 0, stderr
    assert "Traceback" not in stderr
    clean = tmp_path / "clean.log"
    clean.write_text("".join(candump_line(f) for f in without_probes(list(read_log(
        str(recorded))))))
    assert len(clean.read_text().splitlines()) == 3 * len(contract.messages)
    offline = cli("dump", "--json", "--e2e", "--log", str(clean))
    records = [json.loads(line) for line in offline.stdout.splitlines()]
    same_as_cantools(records, cantools_decode(clean))
    # no keys given: the secured messages are unverified, the classic ones E2E-judged
    assert {r["verdict"] for r in records} == {"first", "ok", "unverified"}
    # the live decode is the same as the offline one, with the same kernel timestamps
    live_records = [r for r in map(json.loads, live_out.read_text().splitlines())
                    if r["id"] != PROBE]
    assert len(live_records) == len(records)
    for a, b in zip(live_records, records, strict=True):
        assert a["timestamp"] == pytest.approx(b["timestamp"], abs=2e-6)
        assert {k: v for k, v in a.items() if k != "timestamp"} == \
            {k: v for k, v in b.items() if k != "timestamp"}


def test_recorded_log_plays_in_canplayer_and_reads_in_python_can(vcan: str, tmp_path: Path,
                                                                   contract) -> None:
    source = tmp_path / "source.log"
    sent = list(hil_frames(contract, 0.3, channel=vcan))
    source.write_text("".join(candump_line(f) for f in sent))
    ours = tmp_path / "ours.log"
    recorder = start_tool("record", "--channel", vcan, str(ours), stdout=tmp_path / "rec.out")
    wait_listening(vcan, ours, recorder)
    subprocess.run(["canplayer", "-I", str(source)], check=True, timeout=30)
    time.sleep(0.5)
    code, stderr = stop(recorder)
    assert code == 0, stderr
    assert "recorded" in stderr
    # python-can's reader accepts it and sees what canplayer sent
    with can.CanutilsLogReader(str(ours)) as reader:
        by_python_can = without_probes([Frame.from_message(m) for m in reader])
    assert [f.key() for f in by_python_can] == [f.key() for f in sent]
    # canplayer accepts it and replays the same frames (recorded by candump)
    replayed = tmp_path / "replayed.log"
    candump = start_candump(vcan, replayed)
    subprocess.run(["canplayer", "-I", str(ours)], check=True, timeout=30)
    time.sleep(0.3)
    candump.send_signal(signal.SIGTERM)
    candump.wait(5)
    again = list(read_log(str(replayed)))
    assert [f.key() for f in without_probes(again)] == [f.key() for f in sent]
    # with the recorded timing (canplayer keeps the gaps between frames)
    span_recorded = by_python_can[-1].timestamp - by_python_can[0].timestamp
    clean = without_probes(again)
    assert clean[-1].timestamp - clean[0].timestamp == pytest.approx(span_recorded, abs=0.1)


@pytest.mark.parametrize("fast", [False, True])
def test_replay_puts_the_log_on_the_bus(vcan: str, tmp_path: Path, contract, cli,
                                        fast: bool) -> None:
    log = tmp_path / "hil.log"
    frames = list(hil_frames(contract, 0.5, channel="can3"))   # recorded on another channel
    log.write_text("".join(candump_line(f) for f in frames))
    recorded = tmp_path / "candump.log"
    candump = start_candump(vcan, recorded)
    started = time.monotonic()
    result = cli("replay", str(log), "--channel", vcan, *(["--fast"] if fast else []))
    elapsed = time.monotonic() - started
    time.sleep(0.3)
    candump.send_signal(signal.SIGTERM)
    candump.wait(5)
    assert result.returncode == 0, result.stderr
    assert f"replayed {len(frames)} frames" in result.stderr
    got = list(read_log(str(recorded)))
    assert [f.key() for f in got] == [f.key() for f in frames]
    assert {f.channel for f in got} == {vcan}
    span = got[-1].timestamp - got[0].timestamp
    if fast:
        assert span < 0.45
    else:
        assert span == pytest.approx(frames[-1].timestamp - frames[0].timestamp, abs=0.05)
        assert elapsed > 0.49


@pytest.mark.parametrize("command", ["dump", "summary", "record"])
def test_ctrl_c_ends_cleanly(vcan: str, tmp_path: Path, command: str) -> None:
    output = tmp_path / "out.txt"
    args = {"dump": ["dump", "--channel", vcan],
            "summary": ["summary", "--channel", vcan, "--interval", "0.2"],
            "record": ["record", "--channel", vcan, str(tmp_path / "rec.log")]}[command]
    process = start_tool(*args, stdout=output)
    watched = tmp_path / "rec.log" if command == "record" else output
    if command == "summary":
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and "fwid-diag summary" not in output.read_text():
            time.sleep(0.2)
    else:
        wait_listening(vcan, watched, process)
    process.send_signal(signal.SIGINT)
    code = process.wait(10)
    stderr = process.stderr.read().decode()
    assert code == 0, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr

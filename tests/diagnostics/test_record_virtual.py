"""``fwid-diag record`` and ``replay`` on python-can's virtual bus (runs anywhere)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import can

from fwid.diagnostics.cli import main
from fwid.diagnostics.logfile import candump_line, read_log
from fwid.diagnostics.synth import hil_frames


def test_record_with_rotation_on_the_virtual_bus(tmp_path: Path, contract) -> None:
    channel = f"diag-record-{time.monotonic_ns()}"
    frames = list(hil_frames(contract, 0.5, channel=channel))

    def sender() -> None:
        time.sleep(0.5)
        with can.Bus(interface="virtual", channel=channel) as bus:
            for frame in frames:
                message = frame.to_message()
                message.channel = None
                bus.send(message)

    thread = threading.Thread(target=sender)
    thread.start()
    code = main(["record", "--interface", "virtual", "--channel", channel,
                 str(tmp_path / "out.log"), "--rotate-size", "8000", "--duration", "2.0"])
    thread.join()
    assert code == 0
    parts = sorted(tmp_path.glob("out.*.log"))
    assert len(parts) > 2
    got = [f for p in parts for f in read_log(str(p))]
    assert [f.key() for f in got] == [f.key() for f in frames]


def test_replay_onto_the_virtual_bus(tmp_path: Path, contract) -> None:
    channel = f"diag-replay-{time.monotonic_ns()}"
    frames = list(hil_frames(contract, 0.3))
    log = tmp_path / "in.log"
    log.write_text("".join(candump_line(f) for f in frames))
    with can.Bus(interface="virtual", channel=channel) as listener:
        started = time.monotonic()
        assert main(["replay", str(log), "--interface", "virtual", "--channel", channel]) == 0
        elapsed = time.monotonic() - started
        received = []
        while (message := listener.recv(timeout=0.2)) is not None:
            received.append(message)
    assert [(m.arbitration_id, bytes(m.data)) for m in received] == [
        (f.arbitration_id, f.data) for f in frames]
    assert elapsed >= 0.29
    spans = received[-1].timestamp - received[0].timestamp
    assert abs(spans - (frames[-1].timestamp - frames[0].timestamp)) < 0.05

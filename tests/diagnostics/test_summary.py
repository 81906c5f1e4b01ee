"""The summary's figures against a scripted bus with known rates, injected bad CRCs, a
skipped counter and a stopped sender: offline from a log and live on python-can's virtual bus."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import can
import pytest
from can.interfaces import virtual

from fwid.config.keys import published_signers
from fwid.dbc.busload import fd_frame_bits, worst_case_frame_bits
from fwid.dbc.contract import FrameEncoder
from fwid.diagnostics.cli import main
from fwid.diagnostics.frames import Frame
from fwid.diagnostics.logfile import candump_line
from fwid.diagnostics.summary import BusSummary
from fwid.diagnostics.synth import values_at

T0 = 1_700_000_000.0


def scripted_bus(contract, duration: float = 10.0) -> list[Frame]:
    """WHEEL_SPEEDS 100 Hz with every 50th CRC corrupted; CTRL_DIAG at its 10 Hz; DRIVER at
    50 Hz, stopping after 4 s; IMU 100 Hz with one frame dropped (counter skip) at 5 s;
    CTRL_STATUS 100 Hz; an error frame; an unknown ID at 1 Hz."""
    encoder = FrameEncoder(contract, published_signers())
    events: list[tuple[float, str, int]] = []
    for k in range(int(duration * 100)):
        events.append((k * 0.01, "WHEEL_SPEEDS", k))
        events.append((k * 0.01 + 0.0003, "CTRL_STATUS", k))
        events.append((k * 0.01 + 0.0001, "IMU", k))
    events.extend((k * 0.1 + 0.0002, "CTRL_DIAG", k) for k in range(int(duration * 10)))
    events.extend((k * 0.02 + 0.0004, "DRIVER", k) for k in range(int(4.0 * 50)))
    events.sort()
    frames = []
    for t, name, k in events:
        frame_id, payload = encoder.encode(name, values_at(contract, name, t))
        if name == "IMU" and k == 500:
            continue                               # lost on the way: the next one skips
        if name == "WHEEL_SPEEDS" and k % 50 == 49:
            payload = bytes([payload[0] ^ 0xA5]) + payload[1:]
        frames.append(Frame(T0 + t, "vcan0", frame_id, payload))
    frames.extend(Frame(T0 + s + 0.005, "vcan0", 0x7F0, b"\x01\x02") for s in range(10))
    frames.append(Frame(T0 + 2.5, "vcan0", 0x040 | 0x004, bytes([0, 0x04, 0, 0, 0, 0, 0, 0]),
                        is_error=True))
    frames.sort(key=lambda f: f.timestamp)
    return frames


def test_offline_summary_matches_the_script(tmp_path: Path, contract, cli) -> None:
    frames = scripted_bus(contract)
    log = tmp_path / "scripted.log"
    log.write_text("".join(candump_line(f) for f in frames))
    result = cli("summary", "--json", "--log", str(log))
    assert result.returncode == 0, result.stderr
    snap = json.loads(result.stdout)
    m = snap["messages"]
    window = snap["window_s"]
    assert window == pytest.approx(9.9903, abs=1e-3)
    wheels = m["WHEEL_SPEEDS"]
    assert wheels["count"] == 1000
    assert wheels["rate_hz"] == pytest.approx(1000 / window)
    # candump logs have microseconds: periods are exact to about 1 us
    assert wheels["period_ms"] == pytest.approx(10.0, abs=1e-3)
    assert wheels["jitter_ms"] == pytest.approx(0.0, abs=1e-3)
    assert wheels["crc_errors"] == 20
    # a frame with a bad CRC does not advance the counter: the next good one skips one
    assert wheels["counter_skipped"] == 19 and wheels["lost_frames"] == 19
    assert wheels["counter_repeated"] == 0 and wheels["status"] == "ok"
    imu = m["IMU"]
    assert imu["count"] == 999 and imu["counter_skipped"] == 1 and imu["lost_frames"] == 1
    assert imu["max_dev_ms"] == pytest.approx(10.0, abs=1e-3)
    assert m["CTRL_DIAG"]["rate_hz"] == pytest.approx(100 / window)
    assert m["CTRL_DIAG"]["period_ms"] == pytest.approx(100.0, abs=1e-3)
    driver = m["DRIVER"]
    assert driver["count"] == 200 and driver["status"] == "timeout" and driver["timeouts"] == 1
    assert driver["age_ms"] == pytest.approx((9.9903 - 3.9804) * 1e3, abs=0.5)
    assert driver["period_ms"] == pytest.approx(20.0, abs=1e-3)
    assert m["STEERING"]["status"] == "missing" and m["STEERING"]["count"] == 0
    assert snap["unknown_ids"] == {"7F0": 10}
    assert snap["error_frames"] == 1
    assert snap["error_classes"] == {"controller": 1, "bus_off": 1, "controller:rx_warning": 1}
    # classic frames as canbusload counts them; a secured FD frame's data phase at 2 Mbit/s is
    # a quarter of a nominal bit (fd_frame_bits: tests/dbc/test_dbc.py, the kernel's count)
    bits = sum(worst_case_frame_bits(len(f.data)) if not f.is_fd
               else fd_frame_bits(len(f.data))[0] + fd_frame_bits(len(f.data))[1] / 4
               for f in frames if not f.is_error)
    assert snap["bus_load"] == pytest.approx(bits / (window * 500_000))
    assert snap["controller"]["mode"] in ("PASSIVE", "NORMAL", "LATERAL_STABILITY",
                                          "ROLLOVER_PREVENTION")
    assert "tick_time_max_ms" in snap["controller"]
    text = cli("summary", "--log", str(log))
    assert text.returncode == 0
    assert "bus load" in text.stdout and "controller: mode" in text.stdout
    line = next(x for x in text.stdout.splitlines() if x.startswith("DRIVER"))
    assert line.endswith("timeout")


def test_a_sender_that_comes_back_counts_one_timeout(contract, decoder) -> None:
    encoder = FrameEncoder(contract, published_signers())
    summary = BusSummary(decoder)
    times = [k * 0.01 for k in range(100)] + [2.0 + k * 0.01 for k in range(100)]
    for t in times:
        frame_id, payload = encoder.encode("STEERING", values_at(contract, "STEERING", t))
        summary.add(Frame(t, "c", frame_id, payload))
    figures = summary.snapshot(2.99)["messages"]["STEERING"]
    assert figures["timeouts"] == 1 and figures["status"] == "ok"
    assert figures["max_dev_ms"] == pytest.approx(1010 - 10, abs=1e-3)


def test_live_summary_on_the_virtual_bus(contract, capsys) -> None:
    """A sender thread at 100 Hz (every 10th CRC bad) and a 50 Hz one that stops after 1 s."""
    channel = f"diag-summary-{time.monotonic_ns()}"
    stop = threading.Event()

    def sender() -> None:
        bus = can.Bus(interface="virtual", channel=channel)
        encoder = FrameEncoder(contract, published_signers())
        # Start once the summary listens: a virtual bus drops what is sent before a receiver
        # exists, and the 50 Hz sender stops after 1 s, so a summary that took 0.17 s to start
        # (a busy host) saw 42 of its 50 frames.
        while len(virtual.channels.get(channel, ())) < 2 and not stop.is_set():
            time.sleep(0.001)
        start = time.monotonic()
        k = 0
        while not stop.is_set():
            t = k * 0.01
            delay = start + t - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            frame_id, payload = encoder.encode("WHEEL_SPEEDS",
                                               values_at(contract, "WHEEL_SPEEDS", t))
            if k % 10 == 9:
                payload = bytes([payload[0] ^ 1]) + payload[1:]
            bus.send(can.Message(arbitration_id=frame_id, data=payload, is_extended_id=False,
                                 is_fd=True))
            if k % 2 == 0 and t < 1.0:
                frame_id, payload = encoder.encode("DRIVER", values_at(contract, "DRIVER", t))
                bus.send(can.Message(arbitration_id=frame_id, data=payload,
                                     is_extended_id=False, is_fd=True))
            k += 1
        bus.shutdown()

    thread = threading.Thread(target=sender, daemon=True)
    thread.start()
    try:
        code = main(["summary", "--interface", "virtual", "--channel", channel, "--json",
                     "--interval", "1.0", "--duration", "2.6"])
    finally:
        stop.set()
        thread.join()
    assert code == 0
    snaps = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert len(snaps) >= 2
    first, second = snaps[0]["messages"], snaps[1]["messages"]
    for snap in (first, second):
        wheels = snap["WHEEL_SPEEDS"]
        assert wheels["rate_hz"] == pytest.approx(100, rel=0.1)
        assert wheels["period_ms"] == pytest.approx(10, rel=0.1)
        assert wheels["crc_errors"] >= 9
    assert second["WHEEL_SPEEDS"]["crc_errors"] == pytest.approx(
        second["WHEEL_SPEEDS"]["count"] / 10, abs=1)
    assert first["DRIVER"]["rate_hz"] == pytest.approx(50, rel=0.15)
    # Separate asserts: a failure must show which of the two (and the figures) went wrong.
    driver = second["DRIVER"]
    assert driver["status"] == "timeout", driver
    assert driver["timeouts"] == 1, driver
    assert snaps[-1]["messages"]["DRIVER"]["count"] == pytest.approx(50, abs=2)

"""The daemon's documented reaction to every kind of bad input, on a real vcan0.

Reactions (README, "Inputs: freshness and validity"): a frame failing its contract check is
dropped and raises the message's up/down error counter (+1 per bad frame, -1 per good one);
at 5 the message is invalid until the counter is back at 0. A message is also invalid 10
cycles after its last usable frame. Invalid wheel speeds, IMU, steering or driver: FAILSAFE;
invalid suspension or torque feedback: DEGRADED. Recovery needs 0.5 s of valid inputs.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np
import pytest

from fwid.config.vehicle import load_vehicle
from fwid.daemon.health import SystemState
from fwid.daemon.outputs import FAULT_SIGNALS
from fwid.dbc.contract import Contract
from fwid.dbc.crc8 import e2e_crc
from fwid.offline.trace import BusTrace
from fwid.rig.processes import read_candump_log, wait_for_line
from fwid.rig.tool_shell import ToolShell

from ..support.scripted_vehicle import Fault, ScriptedVehicle
from .conftest import CHANNEL

CONTRACT = Contract()
HOLD = 1.5      # s a fault is held
RECOVER = 2.0   # s allowed for recovery after the fault clears


@pytest.fixture
def bench(rig, tmp_path):
    log_path = tmp_path / "bus.log"
    tools = ToolShell()
    recorder = rig.candump(log_path)
    daemon = rig.daemon()
    assert wait_for_line(daemon, f"bus {CHANNEL} open", 60), daemon.output()
    car = ScriptedVehicle(CHANNEL, load_vehicle().tyre.effective_radius)
    car.start()
    assert wait_for_line(daemon, "inputs valid", 30), daemon.output()
    yield SimpleNamespace(rig=rig, daemon=daemon, car=car, log=log_path, tools=tools,
                          recorder=recorder)
    car.stop()
    tools.close()


def status_after(bench) -> tuple[np.ndarray, BusTrace]:
    """Stop the daemon; return CTRL_STATUS wall-clock times and the recorded trace."""
    code, took = bench.daemon.stop()
    assert code == 0 and took < 1.0, bench.daemon.output()
    bench.car.stop()
    time.sleep(0.2)
    bench.recorder.stop()
    trace = BusTrace(read_candump_log(bench.log), CONTRACT)
    return trace.time("CTRL_STATUS") + trace.start, trace


def states(trace: BusTrace, times: np.ndarray, start: float, end: float) -> set[int]:
    window = (times >= start) & (times <= end)
    return {int(s) for s in trace.signal("CTRL_STATUS", "SYSTEM_STATE")[window]}


def faults_seen(trace: BusTrace, times: np.ndarray, start: float, end: float) -> set[str]:
    return {name for name in FAULT_SIGNALS if flag_seen(trace, times, name, start, end)}


def flag_seen(trace: BusTrace, times: np.ndarray, name: str, start: float, end: float) -> bool:
    window = (times >= start) & (times <= end)
    return bool(trace.signal("CTRL_STATUS", name)[window].any())


def run_fault(bench, message: str, fault: Fault) -> tuple[float, float]:
    time.sleep(0.5)
    bench.car.inject(message, fault)
    time.sleep(HOLD)
    bench.car.inject(message, Fault.NONE)
    time.sleep(RECOVER)
    start, end = bench.car.injection_times()[-2:]
    return start, end


@pytest.mark.parametrize(("message", "fault", "state", "flags"), [
    ("IMU", Fault.FROZEN_COUNTER, SystemState.FAILSAFE, ("FAULT_IMU", "FAULT_E2E")),
    ("WHEEL_SPEEDS", Fault.WRONG_DLC, SystemState.FAILSAFE, ("FAULT_WHEEL_SPEED", "FAULT_E2E")),
    ("STEERING", Fault.BAD_CRC, SystemState.FAILSAFE, ("FAULT_STEERING", "FAULT_E2E")),
    ("SUSPENSION_DISP", Fault.OUT_OF_RANGE, SystemState.DEGRADED,
     ("FAULT_SUSPENSION", "FAULT_RANGE")),
    ("DRIVER", Fault.SILENT, SystemState.FAILSAFE, ("FAULT_DRIVER",)),
    ("MOTOR_TORQUE_FB", Fault.SILENT, SystemState.DEGRADED, ("FAULT_TORQUE_FB",)),
])
def test_fault_gives_documented_state_and_recovers(bench, message, fault, state, flags):
    start, end = run_fault(bench, message, fault)
    times, trace = status_after(bench)
    assert states(trace, times, start - 0.4, start) == {SystemState.ACTIVE}
    during = states(trace, times, start + 0.3, end)
    assert during == {state}, (during, faults_seen(trace, times, start, end))
    for flag in flags:
        assert flag_seen(trace, times, flag, start, end), flag
    assert states(trace, times, end + RECOVER - 0.5, end + RECOVER) == {SystemState.ACTIVE}


def test_few_bad_crc_frames_from_cansend_are_counted_not_acted_on(bench):
    """Two frames with a bad CRC (sent by can-utils' cansend) stay below the threshold."""
    time.sleep(0.5)
    spec = CONTRACT.messages["IMU"]
    payload = bytearray(8)
    payload[0] = e2e_crc(spec.data_id, payload) ^ 0xFF      # certainly wrong
    start = time.time()
    frame = f"{spec.frame_id:03X}#{payload.hex().upper()}"
    bench.tools.run(f"cansend {CHANNEL} {frame}; cansend {CHANNEL} {frame}")
    end = time.time()
    time.sleep(1.0)
    times, trace = status_after(bench)
    assert states(trace, times, start - 0.4, end + 1.0) == {SystemState.ACTIVE}
    assert flag_seen(trace, times, "FAULT_E2E", start, end + 0.5)


def test_bad_crc_flood_from_cangen_fails_safe_then_recovers(bench):
    """cangen floods IMU frames with a bad CRC at 1 kHz: above the threshold."""
    time.sleep(0.5)
    spec = CONTRACT.messages["IMU"]
    payload = bytearray(8)
    payload[0] = e2e_crc(spec.data_id, payload) ^ 0xFF
    start = time.time()
    bench.tools.run(f"timeout {HOLD} cangen {CHANNEL} -I {spec.frame_id:03X} -L 8 "
                    f"-D {payload.hex().upper()} -g 1")
    end = time.time()
    time.sleep(RECOVER)
    times, trace = status_after(bench)
    assert SystemState.FAILSAFE in states(trace, times, start, end)
    assert flag_seen(trace, times, "FAULT_IMU", start, end)
    assert states(trace, times, end + RECOVER - 0.5, end + RECOVER) == {SystemState.ACTIVE}


def test_unknown_ids_are_ignored(bench):
    time.sleep(0.5)
    start = time.time()
    bench.tools.run(f"timeout 1.0 cangen {CHANNEL} -I 7F0 -L 8 -g 1")
    end = time.time()
    times, trace = status_after(bench)
    assert states(trace, times, start, end) == {SystemState.ACTIVE}, \
        faults_seen(trace, times, start, end)

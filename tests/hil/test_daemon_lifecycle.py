"""The daemon's lifecycle on a real vcan0: the plant dying, SIGTERM, the interface vanishing
and coming back, and a bus flooded by cangen."""

from __future__ import annotations

import itertools
import os
import signal
import time

import numpy as np
import pytest

from fwid.config.vehicle import load_vehicle
from fwid.daemon.health import SystemState
from fwid.daemon.settings import load_daemon_settings
from fwid.dbc.contract import COUNTER_MODULO, Contract, FrameChecker
from fwid.dbc.enums import CommandState
from fwid.offline.trace import BusTrace, in_sender_sequence
from fwid.rig.processes import Recorder, read_candump_log, wait_for_line
from fwid.rig.tool_shell import ToolShell

from .conftest import CHANNEL

CONTRACT = Contract()
SETTINGS = load_daemon_settings()
PERIOD = 1.0 / SETTINGS.loop.rate_hz
WHEELS = ("FL", "FR", "RL", "RR")


@pytest.fixture
def running(rig, tmp_path):
    """Plant (full throttle from rest: large torques) and daemon ACTIVE, candump recording."""
    tools = ToolShell()
    log_path = tmp_path / "bus.log"
    recorder = rig.candump(log_path)
    daemon = rig.daemon()
    assert wait_for_line(daemon, f"bus {CHANNEL} open", 60), daemon.output()
    plant = rig.plant("--manoeuvre", "straight_acceleration")
    assert wait_for_line(daemon, "inputs valid", 30), daemon.output()
    yield rig, daemon, plant, recorder, tools
    tools.close()


def trace_of(recorder: Recorder) -> BusTrace:
    """The recording's frames of the daemon and the plant: the flood's random frames that pass
    E2E on their identifiers (one in 256) would otherwise be read as theirs."""
    time.sleep(0.2)
    recorder.stop()
    return BusTrace(in_sender_sequence(read_candump_log(recorder.log_path), CONTRACT), CONTRACT)


def commands_sent(log_path, start: float, end: float) -> int:
    """MOTOR_TORQUE_CMD frames the daemon sent between ``start`` and ``end``, counted by the
    progression of the recorded frames' alive counters (frames candump missed included)."""
    checker = FrameChecker(CONTRACT)
    command_id = CONTRACT.messages["MOTOR_TORQUE_CMD"].frame_id
    frames = in_sender_sequence(read_candump_log(log_path), CONTRACT)
    decoded = [checker.check(m.arbitration_id, bytes(m.data)) for m in frames
               if m.arbitration_id == command_id and start <= m.timestamp <= end]
    # cangen's random frames hit the command ID too; they fail the CRC and carry no counter.
    counters = [d.counter for d in decoded if d.counter is not None]
    steps = [(b - a) % COUNTER_MODULO or COUNTER_MODULO for a, b in itertools.pairwise(counters)]
    return 1 + sum(steps) if counters else 0


def absolute(trace: BusTrace, message: str) -> np.ndarray:
    return trace.time(message) + trace.start


def test_plant_killed_gives_failsafe_within_timeout_and_ramps_to_zero(running):
    _, daemon, plant, recorder, _ = running
    time.sleep(1.5)
    os.kill(plant.popen.pid, signal.SIGKILL)
    plant.popen.wait(5)
    time.sleep(1.0)
    assert daemon.alive()
    assert daemon.stop()[0] == 0
    trace = trace_of(recorder)
    last_input = absolute(trace, "WHEEL_SPEEDS")[-1]
    status_t = absolute(trace, "CTRL_STATUS")
    state = trace.signal("CTRL_STATUS", "SYSTEM_STATE")
    failsafe_at = status_t[(status_t > last_input) & (state == SystemState.FAILSAFE)][0]
    timeout = SETTINGS.inputs.timeout_cycles * 0.010          # 10 cycles of 10 ms frames
    print(f"FAILSAFE {1e3 * (failsafe_at - last_input):.1f} ms after the last plant frame "
          f"(documented: timeout {1e3 * timeout:.0f} ms + up to 2 ticks)")
    assert failsafe_at - last_input <= timeout + 2 * PERIOD
    # Commands ramp to zero torque (the driver's request is gone with the plant) at no more
    # than max_torque_rate per tick, starting from the full-throttle torque.
    cmd_t = absolute(trace, "MOTOR_TORQUE_CMD")
    after = cmd_t >= failsafe_at - PERIOD / 2
    torques = np.stack([trace.signal("MOTOR_TORQUE_CMD", f"TORQUE_CMD_{w}") for w in WHEELS])
    ramp = torques[:, after]
    assert ramp[:, 0].min() > 300.0, ramp[:, :3]
    step_limit = SETTINGS.safety.max_torque_rate * PERIOD
    assert np.abs(np.diff(ramp, axis=1)).max() <= step_limit + 1.0
    ticks_to_zero = int(np.argmax(np.all(ramp == 0.0, axis=0)))
    assert 0 < ticks_to_zero <= np.ceil(ramp[:, 0].max() / step_limit) + 1
    assert trace.signal("MOTOR_TORQUE_CMD", "CMD_STATE")[after][-1] == CommandState.ZERO_TORQUE


def test_sigterm_exits_within_a_second_with_the_safe_command_last(running):
    _, daemon, plant, recorder, _ = running
    time.sleep(1.0)
    code, took = daemon.stop()
    assert code == 0 and took < 1.0, (code, took)
    time.sleep(0.3)
    plant.stop()
    trace = trace_of(recorder)
    assert trace.signal("MOTOR_TORQUE_CMD", "CMD_STATE")[-1] == CommandState.SAFE_RAMP
    driver_t = absolute(trace, "DRIVER")
    last_cmd_t = absolute(trace, "MOTOR_TORQUE_CMD")[-1]
    vehicle = load_vehicle()
    pedal = np.interp(last_cmd_t, driver_t, trace.signal("DRIVER", "ACCEL_PEDAL"))
    driver_split = pedal * vehicle.driveline.max_drive_force / 4 * vehicle.tyre.effective_radius
    for wheel in WHEELS:
        assert trace.signal("MOTOR_TORQUE_CMD", f"TORQUE_CMD_{wheel}")[-1] == \
            pytest.approx(driver_split, abs=2.0)


def test_interface_deleted_and_recreated(running):
    rig, daemon, plant, recorder, tools = running
    time.sleep(1.0)
    tools.run(f"ip link del dev {CHANNEL}")
    time.sleep(1.5)
    assert daemon.alive(), daemon.output()
    tools.run(f"ip link add dev {CHANNEL} type vcan && ip link set dev {CHANNEL} up")
    plant.stop()
    second = rig.candump(recorder.log_path.with_name("after.log"))
    rig.plant("--manoeuvre", "straight_line")
    assert wait_for_line(daemon, "FAILSAFE -> ACTIVE", 30), daemon.output()
    time.sleep(1.0)
    output = daemon.output()
    assert daemon.stop()[0] == 0
    assert "lost" in output and output.count(f"bus {CHANNEL} open") >= 2, output
    trace = trace_of(second)
    assert trace.signal("CTRL_STATUS", "SYSTEM_STATE")[-10:].tolist() == \
        [SystemState.ACTIVE] * 10


def test_flood_from_cangen_keeps_the_loop_alive_without_catch_up_bursts(running):
    """cangen floods the bus with random frames as fast as it can (in user-mode Linux about
    the 2,600 frames/s a 500 kbit/s bus leaves beside our own traffic). Frames on our IDs fail
    their CRC and are counted; the loop keeps ticking on its absolute schedule. On user-mode
    Linux's single CPU the guest kernel's frame handling delays ticks; the overrun policy
    then skips ticks (never sends catch-up bursts) and reports FAULT_OVERRUN."""
    _, daemon, _, recorder, tools = running
    time.sleep(1.0)
    start = time.time()
    tools.run(f"timeout 3 cangen {CHANNEL} -g 0 -I r -L 8 -D r")
    end = time.time()
    time.sleep(0.5)
    assert daemon.alive(), daemon.output()
    assert daemon.stop()[0] == 0
    trace = trace_of(recorder)
    cmd_t = absolute(trace, "MOTOR_TORQUE_CMD")
    during = cmd_t[(cmd_t >= start) & (cmd_t <= end)]
    diag_t = absolute(trace, "CTRL_DIAG")
    in_flood = (diag_t >= start) & (diag_t <= end)
    lateness = trace.signal("CTRL_DIAG", "TICK_LATENESS_MAX")[in_flood]
    overruns = np.ptp(trace.signal("CTRL_DIAG", "OVERRUN_TOTAL")[in_flood])
    flood_frames = sum(1 for m in read_candump_log(recorder.log_path)
                       if start <= m.timestamp <= end and m.arbitration_id not in CONTRACT.by_id)
    expected = (end - start) / PERIOD
    # candump (an ordinary process) may itself lose frames under the flood; the alive
    # counter of the recorded commands says how many the daemon really sent.
    sent = commands_sent(recorder.log_path, start, end)
    print(f"flood: {flood_frames / (end - start):.0f} foreign frames/s; {sent} commands sent "
          f"({len(during)} recorded) of {expected:.0f} ticks ({sent / expected:.0%}), "
          f"{overruns:.0f} overruns; worst lateness per 100 ms: median "
          f"{1e3 * np.median(lateness):.1f} ms, max {1e3 * lateness.max():.1f} ms")
    # The recording must cover the flood: a starved recorder loses its socket's backlog when
    # it is stopped, and the commands of that last stretch would be counted as never sent.
    assert cmd_t.max() >= end - 2 * PERIOD, f"recording ends {end - cmd_t.max():.2f} s early"
    assert sent >= 0.5 * expected
    # No catch-up bursts: the schedule keeps the due times of any three consecutive ticks at
    # least one period apart; a command leaves its tick's due time late by at most the
    # tick's lateness plus its compute time, both reported by the daemon itself (CTRL_DIAG).
    jitter = lateness.max() + trace.signal("CTRL_DIAG", "TICK_TIME_MAX")[in_flood].max()
    assert np.min(during[2:] - during[:-2]) >= PERIOD - jitter
    status_t = absolute(trace, "CTRL_STATUS")
    if overruns:
        assert trace.signal("CTRL_STATUS", "FAULT_OVERRUN")[status_t >= start].any()

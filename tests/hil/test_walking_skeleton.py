"""Plant and daemon as two processes on a real vcan0, recorded by can-utils' candump."""

from __future__ import annotations

import statistics
import subprocess
import time

from fwid.config.vehicle import load_vehicle
from fwid.dbc import DBC_PATH
from fwid.dbc.contract import Contract, FrameChecker, Verdict
from fwid.rig.bus_summary import summarise
from fwid.rig.processes import read_candump_log, wait_for_line

RUN_SECONDS = 5.0


def test_both_processes_exchange_every_message_at_its_cycle_time(rig, tmp_path):
    log_path = tmp_path / "bus.log"
    rig.candump(log_path)
    plant = rig.plant("--manoeuvre", "straight_line")
    daemon = rig.daemon()
    assert wait_for_line(daemon, "inputs valid", timeout=30), daemon.output()
    time.sleep(RUN_SECONDS)
    daemon_code, daemon_stop_time = daemon.stop()
    plant_code, _ = plant.stop()
    time.sleep(0.2)
    rig.stop_all()
    assert daemon_code == 0, daemon.output()
    assert plant_code == 0, plant.output()
    assert daemon_stop_time < 1.0

    frames = read_candump_log(log_path)
    contract = Contract()
    figures = summarise(frames, contract)
    print()
    for fig in figures.values():
        print(f"{fig.name}: {fig.count} frames, median {fig.median_period * 1e3:.2f} ms "
              f"(DBC {fig.dbc_cycle * 1e3:.0f} ms), p99 {fig.p99_period * 1e3:.2f} ms")
    assert set(figures) == set(contract.messages), set(contract.messages) ^ set(figures)
    for fig in figures.values():
        assert abs(fig.median_period - fig.dbc_cycle) <= 0.1 * fig.dbc_cycle, fig

    # Every recorded frame passes the contract: CRC and counter progression per message.
    checker = FrameChecker(contract)
    verdicts = [checker.check(f.arbitration_id, f.data).verdict for f in frames]
    bad = [v for v in verdicts if v not in (Verdict.OK, Verdict.FIRST)]
    assert not bad, bad[:10]
    assert verdicts.count(Verdict.FIRST) == len(contract.messages)

    # ... and cantools' own command-line decoder reads every frame of the recording.
    decoded = subprocess.run(["cantools", "decode", "--single-line", str(DBC_PATH)],
                             input=log_path.read_text(), capture_output=True, text=True,
                             timeout=120, check=True).stdout.splitlines()
    assert len(decoded) == len(frames)
    assert not [line for line in decoded if "Unknown frame id" in line or "::" not in line]


def test_torque_commands_track_the_driver_request(rig, tmp_path):
    """Straight line, passive tuning: each wheel's command is the driver request split equally."""
    log_path = tmp_path / "bus.log"
    rig.candump(log_path)
    plant = rig.plant("--manoeuvre", "straight_acceleration")
    daemon = rig.daemon("--mode", "passive")
    assert wait_for_line(daemon, "inputs valid", timeout=30), daemon.output()
    time.sleep(RUN_SECONDS)
    assert daemon.stop()[0] == 0
    assert plant.stop()[0] == 0
    rig.stop_all()

    vehicle = load_vehicle()
    contract = Contract()
    checker = FrameChecker(contract)
    request = None
    errors = []
    requests = set()
    for frame in read_candump_log(log_path):
        decoded = checker.check(frame.arbitration_id, frame.data)
        if decoded.name == "DRIVER":
            force = (decoded.signals["ACCEL_PEDAL"] * vehicle.driveline.max_drive_force
                     - decoded.signals["BRAKE_PEDAL"] * vehicle.driveline.max_brake_force)
            request = force / 4 * vehicle.tyre.effective_radius
            requests.add(round(request))
        elif decoded.name == "MOTOR_TORQUE_CMD" and request is not None and \
                decoded.signals["CMD_STATE"] == 1:   # PASSIVE
            errors.extend(abs(decoded.signals[f"TORQUE_CMD_{w}"] - request)
                          for w in ("FL", "FR", "RL", "RR"))
    assert len(requests) >= 3, "the pedal manoeuvre must vary the request"
    # Commands follow within the safety limiter's rate limit: after a pedal step the error
    # decays within a few ticks, so the median error is one torque quantum (1 N m).
    assert statistics.median(errors) <= 1.0

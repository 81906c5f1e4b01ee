"""One control tick without sockets: the core raising or returning NaN leads to FAILSAFE and
the safe command, never to an exception out of the tick; the fault is logged once per 5 s,
with its traceback."""

from __future__ import annotations

import logging
import math

from fwid.config.keys import published_signers
from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.controller import Commands, StabilityController
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.health import SystemState
from fwid.daemon.settings import load_daemon_settings
from fwid.daemon.tick import ControlTick
from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder
from fwid.dbc.enums import CommandState, SolverStatus

from ..support.scripted_vehicle import steady_values

CONTRACT = Contract()
VEHICLE = load_vehicle()


class BrokenCore(StabilityController):
    """The real core, made to fail on demand (raise, or return NaN torques)."""

    failure: str | None = None

    def step(self, measurements):
        commands, status = super().step(measurements)
        if self.failure == "raise":
            raise RuntimeError("injected")
        if self.failure == "nan":
            return Commands((math.nan,) * 4, CommandState.ACTIVE), status
        if self.failure == "huge":
            return Commands((5000.0,) * 4, CommandState.ACTIVE), status
        return commands, status


VEHICLE_ENCODERS: dict[int, FrameEncoder] = {}   # one vehicle (freshness values) per control


def run(control: ControlTick, start: float, end: float) -> list[dict[str, float]]:
    encoder = VEHICLE_ENCODERS.setdefault(id(control), FrameEncoder(CONTRACT, published_signers()))
    checker = FrameChecker(CONTRACT)
    values = steady_values(VEHICLE.tyre.effective_radius)
    commands = []
    for i in range(round((end - start) / 0.01)):
        now = start + 0.01 * i
        for name in values:
            control.receive(*encoder.encode(name, values[name]), now)
        frames, _ = control.tick(now + 0.001)
        commands.append(checker.check(*frames[0]).signals)
    return commands


def make() -> tuple[ControlTick, BrokenCore]:
    core = BrokenCore(VEHICLE, load_tuning())
    return ControlTick(load_daemon_settings(), VEHICLE, core), core


def test_valid_inputs_reach_active():
    control, _ = make()
    run(control, 0.0, 0.7)
    assert control.health.state is SystemState.ACTIVE


def test_core_exception_gives_failsafe_and_the_safe_command():
    control, core = make()
    run(control, 0.0, 0.7)
    core.failure = "raise"
    commands = run(control, 0.7, 1.0)
    assert control.health.state is SystemState.FAILSAFE
    assert commands[-1]["CMD_STATE"] == CommandState.SAFE_RAMP
    pedal = steady_values(VEHICLE.tyre.effective_radius)["DRIVER"]["ACCEL_PEDAL"]
    split = pedal * VEHICLE.driveline.max_drive_force / 4 * VEHICLE.tyre.effective_radius
    assert abs(commands[-1]["TORQUE_CMD_FL"] - split) <= 1.0    # the driver's split, 1 N m LSB


def test_non_finite_torques_are_never_sent():
    control, core = make()
    run(control, 0.0, 0.7)
    core.failure = "nan"
    commands = run(control, 0.7, 0.8)
    assert control.health.state is SystemState.FAILSAFE
    wheels = ("FL", "FR", "RL", "RR")
    assert all(math.isfinite(c[f"TORQUE_CMD_{w}"]) for c in commands for w in wheels)


def core_fault_records(caplog) -> list[logging.LogRecord]:
    return [r for r in caplog.records if r.levelno == logging.ERROR
            and r.getMessage().startswith("core fault")]


def test_an_estimator_crash_is_logged_once_with_its_traceback(caplog):
    """The issue-18 case: estimator.update raising left only 'ACTIVE -> FAILSAFE (core)'."""
    control, core = make()
    run(control, 0.0, 0.7)

    def crash(*_):
        raise ZeroDivisionError("injected in the estimator")

    core.estimator.update = crash
    with caplog.at_level(logging.INFO, logger="fwid.daemon"):
        run(control, 0.7, 1.7)                   # 100 faulty ticks within the 5 s interval
    assert control.health.state is SystemState.FAILSAFE
    records = core_fault_records(caplog)
    assert len(records) == 1
    text = records[0].getMessage()
    assert "core fault: ZeroDivisionError: injected in the estimator; FAILSAFE" in text
    assert "Traceback (most recent call last):" in text and ", in crash" in text
    assert "controller.py" in text and ", in _step" in text
    assert any("ACTIVE -> FAILSAFE (core)" in r.getMessage() for r in caplog.records)
    assert control.last_status is not None and control.last_status.fault is not None
    assert control.last_status.fault.text == "ZeroDivisionError: injected in the estimator"
    assert control.last_fault == control.last_status.fault


def test_a_repeated_core_fault_is_logged_again_after_the_interval_with_a_count(caplog):
    control, core = make()
    run(control, 0.0, 0.7)
    core.failure = "raise"
    with caplog.at_level(logging.ERROR, logger="fwid.daemon"):
        run(control, 0.7, 6.0)
    records = core_fault_records(caplog)
    assert len(records) == 2
    assert "RuntimeError: injected" in records[0].getMessage()
    assert "(499 more since)" in records[1].getMessage()   # 100 Hz over the 5 s interval


def test_a_raising_or_non_finite_core_is_logged_once_each(caplog):
    control, core = make()
    run(control, 0.0, 0.7)
    with caplog.at_level(logging.ERROR, logger="fwid.daemon"):
        core.failure = "raise"
        run(control, 0.7, 1.0)
        core.failure = "nan"
        run(control, 1.0, 1.3)
    texts = [r.getMessage() for r in core_fault_records(caplog)]
    assert len(texts) == 2
    assert texts[0].startswith("core fault: RuntimeError: injected") and ", in step" in texts[0]
    assert texts[1].startswith("core fault: NonFiniteTorques: (nan, nan, nan, nan)")


def test_a_core_that_runs_clean_again_clears_the_fault():
    control, core = make()
    run(control, 0.0, 0.7)
    core.failure = "raise"
    run(control, 0.7, 0.8)
    assert control.last_fault is not None
    core.failure = None
    run(control, 0.8, 0.9)
    assert control.last_fault is None


def diag_after(control: ControlTick, now: float) -> dict[str, float]:
    """Feed one tick's inputs at ``now`` and return the CTRL_DIAG it sends (one is due)."""
    control._next_diag = now   # make a diagnostics frame due this tick
    encoder, checker = FrameEncoder(CONTRACT, published_signers()), FrameChecker(CONTRACT)
    for name, values in steady_values(VEHICLE.tyre.effective_radius).items():
        control.receive(*encoder.encode(name, values), now)
    frames, _ = control.tick(now + 0.001)
    diag_id = CONTRACT.messages["CTRL_DIAG"].frame_id
    return next(checker.check(*f).signals for f in frames if f[0] == diag_id)


def test_ctrl_diag_flags_a_period_in_which_the_limiter_clipped():
    control, core = make()
    run(control, 0.0, 0.7)
    assert diag_after(control, 0.7)["TORQUE_LIMITED"] == 0.0
    core.failure = "huge"                        # beyond the 1000 N m and 100 N m/tick limits
    assert diag_after(control, 0.71)["TORQUE_LIMITED"] == 1.0
    core.failure = None
    run(control, 0.72, 1.5)                      # back at the driver's split, ramped down
    assert diag_after(control, 1.5)["TORQUE_LIMITED"] == 0.0


def test_overrun_counters_wrap_at_their_dbc_field_width():
    control, _ = make()
    run(control, 0.0, 0.7)
    control.stats.overruns = 1030
    diag = diag_after(control, 0.7)
    assert diag["OVERRUN_TOTAL"] == 1030 % 1024
    frames, _ = control.tick(0.72)
    status = FrameChecker(CONTRACT).check(*frames[1]).signals
    assert status["OVERRUN_COUNT"] == 1030 % 16


def test_ctrl_diag_without_any_core_status_says_not_run():
    control, core = make()
    core.failure = "raise"                       # the tick never gets a status from the core
    assert diag_after(control, 0.0)["SOLVER_STATUS"] == SolverStatus.NOT_RUN


def test_can_error_frames_are_counted_by_class_logged_once_and_set_fault_bus(caplog):
    control, _ = make()
    run(control, 0.0, 0.7)
    with caplog.at_level(logging.WARNING, logger="fwid.daemon"):
        for i in range(10):                      # bus-off + restarted, ten times in 0.1 s
            control.receive_error_frame(0x040 | 0x100, 0.7 + 0.01 * i)
    assert control.stats.error_frames == {"bus_off": 10, "restarted": 10}
    logged = [r.getMessage() for r in caplog.records if "CAN error frame" in r.getMessage()]
    assert logged == ["CAN error frame: bus_off", "CAN error frame: restarted"]
    checker = FrameChecker(CONTRACT)
    frames, _ = control.tick(0.81)
    assert checker.check(*frames[1]).signals["FAULT_BUS"] == 1.0
    frames, _ = control.tick(0.82)               # no new error frame since: cleared
    assert checker.check(*frames[1]).signals["FAULT_BUS"] == 0.0


def test_init_sends_the_drivers_split_as_passive():
    control, _ = make()
    commands = run(control, 0.0, 0.3)            # inputs valid, but not yet for 0.5 s
    assert control.health.state is SystemState.INIT
    pedal = steady_values(VEHICLE.tyre.effective_radius)["DRIVER"]["ACCEL_PEDAL"]
    split = pedal * VEHICLE.driveline.max_drive_force / 4 * VEHICLE.tyre.effective_radius
    assert all(c["CMD_STATE"] == CommandState.PASSIVE for c in commands)
    assert abs(commands[-1]["TORQUE_CMD_FL"] - split) <= 1.0

"""One control tick without sockets: the core raising or returning NaN leads to FAILSAFE and
the safe command, never to an exception out of the tick."""

from __future__ import annotations

import math

from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.controller import Commands, StabilityController
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.health import SystemState
from fwid.daemon.settings import load_daemon_settings
from fwid.daemon.tick import ControlTick
from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder
from fwid.rig.scripted_vehicle import steady_values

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
            return Commands((math.nan,) * 4, "ACTIVE"), status
        return commands, status


def run(control: ControlTick, start: float, end: float) -> list[dict[str, float]]:
    encoder, checker = FrameEncoder(CONTRACT), FrameChecker(CONTRACT)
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
    assert commands[-1]["CMD_STATE"] == 3                      # SAFE_RAMP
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

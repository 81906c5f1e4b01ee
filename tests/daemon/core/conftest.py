"""Shared fixtures: the vehicle, the tuning, and a plant-emulator loop in offline lockstep.

The plant (plant_emulator) is an independent, higher-fidelity model; here it is only a data
source with ground truth for the core's tests (the core itself never imports it).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol

import pytest

from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.controller import Commands, StabilityController, Status
from fwid.daemon.core.measurements import WHEELS, InputValidity, Measurements
from fwid.daemon.core.tuning import ControllerTuning, load_tuning

ALL_VALID = InputValidity()


@pytest.fixture(scope="session")
def tuning() -> ControllerTuning:
    return load_tuning()


def measurements_from_signals(time: float, s: dict[str, dict[str, float]],
                              validity: InputValidity = ALL_VALID) -> Measurements:
    def quad(msg: str, prefix: str) -> tuple[float, float, float, float]:
        v = [s[msg][f"{prefix}{w}"] for w in WHEELS]
        return (v[0], v[1], v[2], v[3])

    return Measurements(
        time=time,
        wheel_speeds=quad("WHEEL_SPEEDS", "WHEEL_SPEED_"),
        motor_torques=quad("MOTOR_TORQUE_FB", "TORQUE_FB_"),
        suspension_displacements=quad("SUSPENSION_DISP", "SUSP_DISP_"),
        yaw_rate=s["IMU"]["YAW_RATE"],
        lateral_accel=s["IMU"]["LAT_ACCEL"],
        longitudinal_accel=s["IMU"]["LONG_ACCEL"],
        roll_rate=s["IMU"]["ROLL_RATE"],
        steering_wheel_angle=s["STEERING"]["STEER_WHEEL_ANGLE"],
        steering_wheel_rate=s["STEERING"]["STEER_WHEEL_RATE"],
        accel_pedal=s["DRIVER"]["ACCEL_PEDAL"],
        brake_pedal=s["DRIVER"]["BRAKE_PEDAL"],
        enable_request=s["DRIVER"]["CTRL_ENABLE_REQ"] > 0.5,
        validity=validity,
    )


class ToMeasurements(Protocol):
    def __call__(self, time: float, s: dict[str, dict[str, float]],
                 validity: InputValidity = ALL_VALID) -> Measurements: ...


@pytest.fixture(scope="session")
def to_measurements() -> ToMeasurements:
    return measurements_from_signals


@dataclass
class Sample:
    measurements: Measurements
    truth: dict[str, dict[str, float]]
    loads: tuple[float, ...]        # true wheel loads
    roll: float                     # true suspension roll


Step = tuple[Sample, Commands | None, Status | None]


class PlantRun(Protocol):
    """Run ``manoeuvre`` on the plant, sampled every ``dt``; with a controller in the loop."""

    def __call__(self, manoeuvre: str, controller: StabilityController | None = None,
                 dt: float = 0.01, duration: float | None = None,
                 speed_kph: float | None = None, direction: str | None = None,
                 validity: InputValidity = ALL_VALID, seed: int = 1) -> list[Step]: ...


@pytest.fixture(scope="session")
def plant_run(vehicle: VehicleConfig) -> PlantRun:
    """The plant in lockstep with an optional controller (see :class:`PlantRun`)."""
    from fwid.plant_emulator.plant import Plant
    from fwid.plant_emulator.reference import load_scaled_manoeuvre
    from fwid.plant_emulator.settings import load_plant_settings

    settings = load_plant_settings()

    def run(manoeuvre: str, controller: StabilityController | None = None, dt: float = 0.01,
            duration: float | None = None, speed_kph: float | None = None,
            direction: str | None = None, validity: InputValidity = ALL_VALID,
            seed: int = 1) -> list[Step]:
        man = load_scaled_manoeuvre(manoeuvre, vehicle, settings, entry_speed_kph=speed_kph,
                                    direction=direction)
        plant = Plant(vehicle, settings, man, seed=seed)
        out: list[Step] = []
        steps = 0
        while not plant.finished():
            plant.step(dt)
            steps += 1
            m = measurements_from_signals(plant.time, plant.sensor_signals(), validity)
            sample = Sample(m, plant.truth_signals(), tuple(plant.body.loads),
                            plant.body.body_roll)
            if controller is not None:
                commands, status = controller.step(m)
                plant.apply_motor_commands(commands.torques, commands.state)
                out.append((sample, commands, status))
            else:
                out.append((sample, None, None))
            if duration is not None and steps * dt >= duration:
                break
        return out

    return run


def with_validity(m: Measurements, **flags: bool) -> Measurements:
    return replace(m, validity=replace(m.validity, **flags))

"""Shared fixtures: the nominal vehicle and plant settings."""

from __future__ import annotations

import pytest

from fwid.dbc.enums import CommandState
from fwid.plant_emulator.settings import PlantSettings, load_plant_settings


@pytest.fixture(scope="session")
def settings() -> PlantSettings:
    return load_plant_settings()


@pytest.fixture(scope="session")
def steady_turn(vehicle, settings):
    """Run the passive plant at a held speed and fixed handwheel angle into steady state."""
    import math

    from fwid.plant_emulator.driver import DriverInputs, SpeedHolder
    from fwid.plant_emulator.plant import Plant

    def run(speed: float, steer_wheel_deg: float, seconds: float = 8.0) -> Plant:
        plant = Plant(vehicle, settings)
        plant.body.reset(speed)
        holder = SpeedHolder(vehicle)
        for _ in range(round(seconds / 0.01)):
            accel, brake = holder.pedals(speed, plant.body.vx, 0.01)
            plant.set_driver_inputs(DriverInputs(math.radians(steer_wheel_deg), 0.0, accel, brake))
            plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
            plant.step(0.01)
        return plant

    return run

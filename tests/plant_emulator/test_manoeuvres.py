"""Manoeuvres: the fishhook's amplitude is 6.5 x the measured 0.3 g angle; runs are repeatable."""

from __future__ import annotations

import itertools
import math

import pytest

from fwid.config.loader import ConfigError
from fwid.config.vehicle import GRAVITY
from fwid.dbc.enums import CommandState, ManoeuvrePhase
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre, measure_steer_angle_at


def _run(plant: Plant, limit: float = 30.0) -> list[tuple[float, float, float]]:
    trace = []
    while not plant.finished() and plant.time < limit:
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
        trace.append((plant.time, plant.driver.steer_wheel_angle, plant.body.lat_accel))
    return trace


def test_fishhook_amplitude_is_six_and_a_half_times_the_measured_angle(vehicle, settings):
    # The reference: run the slowly increasing steer both ways here, read 0.3 g off each trace.
    angles = []
    for direction in ("left", "right"):
        sis = load_manoeuvre("slowly_increasing_steer", direction=direction)
        plant = Plant(vehicle, settings, sis)
        trace = _run(plant)
        above = next(i for i, (_, _, ay) in enumerate(trace) if abs(ay) >= 0.3 * GRAVITY)
        (_, a0, y0), (_, a1, y1) = trace[above - 1], trace[above]
        a0, a1, y0, y1 = abs(a0), abs(a1), abs(y0), abs(y1)
        angles.append(a0 + (a1 - a0) * (0.3 * GRAVITY - y0) / (y1 - y0))
        assert angles[-1] == pytest.approx(measure_steer_angle_at(vehicle, settings, direction))
    reference = sum(angles) / 2
    assert math.radians(5) < reference < math.radians(90)
    fishhook = load_scaled_manoeuvre("fishhook", vehicle, settings, entry_speed_kph=60,
                                     direction="right")
    plant = Plant(vehicle, settings, fishhook)
    assert fishhook.amplitude == pytest.approx(6.5 * reference, rel=1e-9)
    trace = _run(plant)
    steer = [a for _, a, _ in trace]
    # Right first: the first peak is -A, the countersteer +A, then back to zero.
    assert min(steer) == pytest.approx(-fishhook.amplitude, rel=1e-6)
    assert max(steer) == pytest.approx(fishhook.amplitude, rel=1e-6)
    assert steer.index(min(steer)) < steer.index(max(steer))
    assert abs(steer[-1]) < 1e-9 and fishhook.phase is ManoeuvrePhase.DONE
    rates = [abs(b - a) / 0.01 for a, b in itertools.pairwise(steer)]
    assert max(rates) == pytest.approx(math.radians(720), rel=1e-6)


def test_runs_are_deterministic_for_a_seed(vehicle, settings):
    def signals(seed):
        plant = Plant(vehicle, settings, load_manoeuvre("step_steer"), seed=seed)
        out = []
        for _ in range(300):
            plant.step(0.01)
            out.append(plant.sensor_signals()["IMU"]["LAT_ACCEL"])
        return out, plant.truth_signals()

    assert signals(4) == signals(4)
    assert signals(4)[0] != signals(5)[0]
    assert signals(4)[1] == signals(5)[1]  # noise never touches the physics


def test_command_timeout_falls_back_to_the_driver_split(vehicle, settings):
    plant = Plant(vehicle, settings, load_manoeuvre("straight_line"))
    assert plant.truth_signals()["RIG_TRUTH_EVENTS"]["CMD_TIMEOUT_ACTIVE"] == 1.0
    plant.apply_motor_commands((400.0, 400.0, 400.0, 400.0))
    plant.step(0.09)
    assert plant.truth_signals()["RIG_TRUTH_EVENTS"]["CMD_TIMEOUT_ACTIVE"] == 0.0
    assert plant.motors.torque[0] > 350.0
    plant.step(0.5)
    assert plant.truth_signals()["RIG_TRUTH_EVENTS"]["CMD_TIMEOUT_ACTIVE"] == 1.0
    request = plant.driver_request_torques()[0]
    assert plant.motors.torque[0] == pytest.approx(request, abs=20.0)
    plant.note_rejected_command("crc")
    assert plant.summary()["rejected_commands"] == 1


def test_loader_overrides_and_errors():
    man = load_manoeuvre("iso3888_2", entry_speed_kph=55.0, direction="right")
    assert man.initial_speed == pytest.approx(55 / 3.6) and man.sign == -1.0
    with pytest.raises(ConfigError):
        load_manoeuvre("fishhook", direction="up")

"""Wheel loads: static lever rule, never negative, always summing to the weight."""

from __future__ import annotations

import random

import pytest

from fwid.config.vehicle import GRAVITY
from fwid.plant_emulator.body import build_load_model


def test_static_loads_sum_to_weight_and_follow_the_lever_rule(vehicle, settings):
    model = build_load_model(vehicle, settings)
    loads, excess = model.wheel_loads(0.0, 0.0, 0.0, 0.0, 0.0)
    b = vehicle.body
    assert sum(loads) == pytest.approx(b.mass * GRAVITY, rel=1e-12)
    assert loads[0] + loads[1] == pytest.approx(b.mass * GRAVITY * b.cg_to_rear_axle / b.wheelbase)
    assert loads == pytest.approx(vehicle.static_wheel_loads())
    assert excess == 0.0


def test_longitudinal_transfer_is_force_times_cg_height_over_wheelbase(vehicle, settings):
    model = build_load_model(vehicle, settings)
    force = 6000.0  # N of drive at the ground
    loads, _ = model.wheel_loads(0.0, 0.0, 0.0, force, 0.0)
    static = vehicle.static_wheel_loads()
    transfer = force * vehicle.body.cg_height / vehicle.body.wheelbase
    assert (loads[2] + loads[3]) - (static[2] + static[3]) == pytest.approx(transfer)


def test_loads_never_negative_and_sum_to_weight(vehicle, settings):
    model = build_load_model(vehicle, settings)
    weight = model.mass * GRAVITY
    rng = random.Random(3)
    saw_lift = saw_tilt = False
    for _ in range(5000):
        roll = rng.uniform(-0.2, 0.2)
        loads, excess = model.wheel_loads(
            roll, rng.uniform(-1.0, 1.0), rng.uniform(-12.0, 12.0),
            rng.uniform(-15000.0, 15000.0), rng.choice((0.0, 0.0, 0.02 * (roll > 0) - 0.01)),
        )  # fmt: skip
        assert min(loads) >= 0.0
        assert sum(loads) == pytest.approx(weight, rel=1e-9)
        saw_lift |= min(loads) == 0.0
        saw_tilt |= excess != 0.0
    assert saw_lift and saw_tilt  # the sample reached the clamps it tests


def test_an_unloaded_axle_passes_its_roll_moment_to_the_other(vehicle, settings):
    model = build_load_model(vehicle, settings)
    # Accelerating (front unloaded) with a roll moment that lifts the front inner wheel only.
    loads, excess = model.wheel_loads(0.115, 0.0, 0.0, 6000.0, 0.0)
    assert loads[0] == 0.0 and loads[2] > 0.0 and excess == 0.0
    total = (loads[1] - loads[0]) * vehicle.body.track_front / 2 + (
        loads[3] - loads[2]
    ) * vehicle.body.track_rear / 2
    assert total == pytest.approx(vehicle.suspension.roll_stiffness * 0.115)

"""Wheel loads from the suspension displacements (eq. 21-22) and the suspension roll, on
hand-made displacements: pure roll gives each axle its share of Table 1's roll stiffness K,
pure heave only the springs, the damper the displacement rate, the roll-centre bypass and the
anti-dive/squat share their own signs, and a load never goes below zero."""

from __future__ import annotations

import dataclasses

import pytest

from fwid.daemon.core.estimation.roll import roll_from_displacements
from fwid.daemon.core.estimation.vertical_loads import VerticalLoadEstimator
from fwid.daemon.core.vehicle_model import VehicleModel

DT = 0.01
FILTER = 0.02


@pytest.fixture
def anti_dive_vehicle(vehicle):
    """The vehicle with links that carry 30 % of the longitudinal transfer (config: 0), so
    that the dF_z/dF_x term of eq. (21) is not zero."""
    return dataclasses.replace(vehicle, suspension=dataclasses.replace(
        vehicle.suspension, anti_squat_dive=0.3))


def loads(vehicle, displacement, ay=0.0, ax=0.0):
    estimator = VerticalLoadEstimator(vehicle, VehicleModel(vehicle), FILTER)
    estimator.update(displacement, ay, ax, 0.0)   # the first sample sets the rates' start
    return estimator.update(displacement, ay, ax, DT)


def test_pure_roll_loads_each_axle_with_its_share_of_the_roll_stiffness(vehicle):
    """S_r = -S_l = t phi / 2 on both axles: (F_r - F_l) t / 2 = share x K phi per axle
    (springs and bar together), the total unchanged, and the suspension roll is phi."""
    body, susp = vehicle.body, vehicle.suspension
    phi = 0.03
    tf, tr = body.track_front, body.track_rear
    displacement = (-tf * phi / 2, tf * phi / 2, -tr * phi / 2, tr * phi / 2)
    assert roll_from_displacements(displacement, vehicle) == pytest.approx(phi, rel=1e-12)
    fz = loads(vehicle, displacement)
    static = VehicleModel(vehicle).params.static_loads
    share = susp.roll_stiffness_share_front
    for (left, right), track, axle_share in (((0, 1), tf, share), ((2, 3), tr, 1.0 - share)):
        moment = (fz[right] - fz[left]) * track / 2
        assert moment == pytest.approx(axle_share * susp.roll_stiffness * phi, rel=1e-9)
        assert fz[left] + fz[right] == pytest.approx(static[left] + static[right], rel=1e-12)


def test_pure_heave_is_the_springs_alone(vehicle):
    susp = vehicle.suspension
    z = 0.01
    fz = loads(vehicle, (z,) * 4)
    static = VehicleModel(vehicle).params.static_loads
    springs = (susp.spring_rate_front,) * 2 + (susp.spring_rate_rear,) * 2
    assert [f - s for f, s in zip(fz, static, strict=True)] == pytest.approx(
        [k * z for k in springs], rel=1e-9)


def test_the_suspension_roll_is_the_mean_of_the_axles(vehicle):
    body = vehicle.body
    front, rear = 0.02, 0.05   # rad of each axle's (S_r - S_l) / t
    displacement = (0.0, front * body.track_front, 0.001, 0.001 + rear * body.track_rear)
    assert roll_from_displacements(displacement, vehicle) == pytest.approx(
        (front + rear) / 2, rel=1e-12)


def test_the_damper_term_is_the_displacement_rate(vehicle):
    """Each corner compressing at v (one corner at a time, so the bar's damping is not in
    it): after the rate filter has settled, F_z rises by c v over the spring's k S."""
    susp = vehicle.suspension
    v = 0.05
    for corner, c in enumerate((susp.heave_damping_front,) * 2 + (susp.heave_damping_rear,) * 2):
        estimator = VerticalLoadEstimator(vehicle, VehicleModel(vehicle), FILTER)
        ramp = [0.0] * 4
        for k in range(100):
            ramp[corner] = v * k * DT
            fz = estimator.update(tuple(ramp), 0.0, 0.0, k * DT)
        rested = VerticalLoadEstimator(vehicle, VehicleModel(vehicle), FILTER)
        rested.update(tuple(ramp), 0.0, 0.0, 0.0)
        still = rested.update(tuple(ramp), 0.0, 0.0, DT)
        assert fz[corner] - still[corner] == pytest.approx(c * v, rel=1e-3)


def test_the_bypass_moves_load_to_the_outer_wheels_and_anti_dive_to_the_front(
        anti_dive_vehicle):
    """No displacement: a_y > 0 (a left turn) loads the right wheels by each axle's geometric
    part; braking (a_x < 0) loads the front by the links' share of m h a_x / L, per wheel."""
    vehicle = anti_dive_vehicle
    model = VehicleModel(vehicle)
    static = model.params.static_loads
    ay = 4.0
    fz = loads(vehicle, (0.0,) * 4, ay=ay)
    assert [f - s for f, s in zip(fz, static, strict=True)] == pytest.approx(
        [-model.params.geo_front * ay, model.params.geo_front * ay, -model.params.geo_rear * ay,
         model.params.geo_rear * ay],
        rel=1e-12)
    ax = -5.0
    share = vehicle.suspension.anti_squat_dive * 0.5 * model.params.pitch_transfer * ax
    fz = loads(vehicle, (0.0,) * 4, ax=ax)
    assert [f - s for f, s in zip(fz, static, strict=True)] == pytest.approx(
        [-share, -share, share, share], rel=1e-12)
    assert fz[0] > static[0]   # braking: the front is loaded


def test_a_wheel_off_the_ground_carries_nothing(vehicle):
    body = vehicle.body
    phi = 0.3   # far beyond lift
    displacement = (-body.track_front * phi / 2, body.track_front * phi / 2,
                    -body.track_rear * phi / 2, body.track_rear * phi / 2)
    fz = loads(vehicle, displacement)
    assert fz[0] == 0.0 and fz[2] == 0.0 and fz[1] > 0.0 and fz[3] > 0.0

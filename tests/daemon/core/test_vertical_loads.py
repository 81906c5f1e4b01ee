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


def settled_rate_loads(vehicle, velocity):
    """Loads with the corners moving at ``velocity`` (m/s each) once the rate filter has
    settled, less those of the same displacements at rest: the damping part alone."""
    moving = VerticalLoadEstimator(vehicle, VehicleModel(vehicle), FILTER)
    for k in range(100):   # 1 s, 50 filter time constants
        position = tuple(v * k * DT for v in velocity)
        fz = moving.update(position, 0.0, 0.0, k * DT)
    rested = VerticalLoadEstimator(vehicle, VehicleModel(vehicle), FILTER)
    rested.update(position, 0.0, 0.0, 0.0)
    still = rested.update(position, 0.0, 0.0, DT)
    return [f - s for f, s in zip(fz, still, strict=True)]


def test_heave_rate_is_the_dampers_alone(vehicle):
    """All four corners compressing at v: F_z rises by each corner's c v (the bar's damping
    acts on the difference of an axle's rates, zero here)."""
    susp = vehicle.suspension
    v = 0.05
    damping = (susp.heave_damping_front,) * 2 + (susp.heave_damping_rear,) * 2
    assert settled_rate_loads(vehicle, (v,) * 4) == pytest.approx(
        [c * v for c in damping], rel=1e-3)


def test_roll_rate_damps_each_axle_with_its_share_of_the_roll_damping(vehicle):
    """S_r' = -S_l' = t phi' / 2: (F_r - F_l) t / 2 = share x C phi' per axle (dampers and the
    bar's damping together; the dampers alone make 79 % of Table 1's C)."""
    body, susp = vehicle.body, vehicle.suspension
    rate = 0.02   # rad/s: 1.1 deg after the second of settling, all wheels still loaded
    tf, tr = body.track_front, body.track_rear
    df = settled_rate_loads(vehicle, (-tf * rate / 2, tf * rate / 2, -tr * rate / 2,
                                      tr * rate / 2))
    share = susp.roll_stiffness_share_front
    for (left, right), track, axle_share in (((0, 1), tf, share), ((2, 3), tr, 1.0 - share)):
        moment = (df[right] - df[left]) * track / 2
        assert moment == pytest.approx(axle_share * susp.roll_damping * rate, rel=1e-3)
        assert df[left] + df[right] == pytest.approx(0.0, abs=1e-6)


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


def test_the_links_jacking_is_carried_by_the_tyres_not_the_springs(vehicle):
    """Cornering with the outer tyres carrying more lateral force: their link forces jack the
    body up by J = sum (F_y,i - m_u a_y) h_rc / y_i, which the springs read as extension
    (sum k S = J < 0 at rest). The tyres carry the weight all the same: the four loads sum to the
    static total. Per axle the right-minus-left transfer is the links' F_axle h_rc / t plus the
    unsprung masses' 2 m_u a_y h_u / t, each half on either wheel."""
    body, susp = vehicle.body, vehicle.suspension
    model = VehicleModel(vehicle)
    fy = (2000.0, 4500.0, 1500.0, 3500.0)   # body axes, left turn, outer (right) wheels more
    ay = sum(fy) / body.mass
    m_u = (susp.unsprung_mass_front,) * 2 + (susp.unsprung_mass_rear,) * 2
    h_rc = (body.roll_centre_height_front,) * 2 + (body.roll_centre_height_rear,) * 2
    y = model.params.pos_y
    jacking = sum((fy[i] - m_u[i] * ay) * h_rc[i] / y[i] for i in range(4))
    assert jacking < 0.0   # left wheels' y > 0 carry less: the body is pushed up
    extension = jacking / (2 * susp.spring_rate_front + 2 * susp.spring_rate_rear)
    estimator = VerticalLoadEstimator(vehicle, model, FILTER)
    estimator.update((extension,) * 4, ay, 0.0, 0.0, fy)
    fz = estimator.update((extension,) * 4, ay, 0.0, DT, fy)
    static = model.params.static_loads
    assert sum(fz) == pytest.approx(sum(static), rel=1e-12)
    h_u = vehicle.tyre.effective_radius
    for (left, right), track, rc in (((0, 1), body.track_front, h_rc[0]),
                                     ((2, 3), body.track_rear, h_rc[2])):
        links = fy[left] + fy[right] - (m_u[left] + m_u[right]) * ay
        transfer = (fz[right] - static[right]) - (fz[left] - static[left])
        assert transfer == pytest.approx(2 * (links * rc + (m_u[left] + m_u[right]) * ay * h_u)
                                         / track, rel=1e-9)


def test_a_wheel_off_the_ground_carries_nothing(vehicle):
    body = vehicle.body
    phi = 0.3   # far beyond lift
    displacement = (-body.track_front * phi / 2, body.track_front * phi / 2,
                    -body.track_rear * phi / 2, body.track_rear * phi / 2)
    fz = loads(vehicle, displacement)
    assert fz[0] == 0.0 and fz[2] == 0.0 and fz[1] > 0.0 and fz[3] > 0.0

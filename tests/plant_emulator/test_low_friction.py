"""Low friction (road mu 0.5): no tyre force beyond what friction allows, so the car slides.

The friction bound per tyre comes from the Magic Formula's own peaks at that load (MF 5.2,
Pacejka 2006 4.E12-13, 4.E22-23, 4.E29, 4.E66-67), so it carries the load dependence:
``|Fx| <= (PDX1 + PDX2 dfz) mu Fz`` (G_xa <= 1, S_Vx = 0), and
``|Fy| <= (|PDY1 + PDY2 dfz| mu (1 + |RVY1 + RVY2 dfz|) + |PVY1 + PVY2 dfz| mu') Fz``
(G_yk <= 1, plus the vertical shift S_Vy and the kappa-induced S_Vyk). With this coefficient
set at the static load (5.9 kN, dfz = -0.02) the lateral bound is 1.13 x mu Fz: for mu 0.5,
0.56 g for the whole vehicle (``mu_y Fz`` is concave in Fz, so load transfer only lowers the
sum). A vehicle whose static stability factor is 1.15 cannot tip up on it.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from fwid.config.vehicle import GRAVITY
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.body import Body
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre
from fwid.plant_emulator.settings import Mismatch

MU = 0.5
SLACK = 1.001  # G_xa, G_yk exceed 1 by ~1e-4 where the slip crosses -S_Hxa / -S_Hyk


def _mu_prime(mu: float) -> float:
    return 10.0 * mu / (1.0 + 9.0 * mu)  # (4.E8), A_mu = 10


def tyre_bounds(c, fz: float, mu: float) -> tuple[float, float]:
    """Largest |Fx| and |Fy| the MF 5.2 tyre can produce at load ``fz`` and friction ``mu``."""
    dfz = (fz - c.fnomin) / c.fnomin
    mu_x = (c.pdx1 + c.pdx2 * dfz) * mu
    mu_y = abs(c.pdy1 + c.pdy2 * dfz) * mu
    shifts = abs(c.pvy1 + c.pvy2 * dfz) * _mu_prime(mu) + mu_y * abs(c.rvy1 + c.rvy2 * dfz)
    return SLACK * mu_x * fz, SLACK * (mu_y + shifts) * fz


def lateral_accel_bound(vehicle, mu: float) -> float:
    """Largest vehicle lateral acceleration (m/s^2) the four tyres allow: equal loads."""
    _, fy = tyre_bounds(vehicle.tyre, vehicle.body.mass * GRAVITY / 4.0, mu)
    return 4.0 * fy / vehicle.body.mass


@pytest.fixture(scope="module")
def low_mu(settings):
    return replace(settings, mismatch=Mismatch(friction_scale=MU, sensor_noise_scale=0.0))


def test_lateral_bound_is_half_a_g_plus_the_load_dependence(vehicle):
    assert vehicle.road_friction == 1.0  # the plant's mu is then friction_scale
    assert 0.50 * GRAVITY < lateral_accel_bound(vehicle, MU) < 0.57 * GRAVITY


def _friction_use(body: Body, c) -> float:
    """Largest |F|/bound over the four tyres and both directions (1 = at the MF's peak)."""
    use = 0.0
    for i in range(4):
        bx, by = tyre_bounds(c, body.loads[i], body.mu)
        fx, fy = abs(body.wheel_fx[i]), abs(body.wheel_fy[i])
        if body.loads[i] <= 0.0:
            use = max(use, math.inf if fx + fy > 0.0 else 0.0)
        else:
            use = max(use, fx / bx, fy / by)
    return use


@pytest.mark.parametrize("vx", [0.0, 0.3, 0.8])
def test_sideways_slide_at_low_forward_speed_is_friction_limited(vehicle, low_mu, vx):
    # A spun-out car: 8 m/s sideways with the forward speed nearly gone, tyres at large slip.
    # The low-speed damping of the relaxed slips must not add force beyond friction.
    body = Body(vehicle, low_mu)
    body.reset(vx)
    body.vy = 8.0
    body.tan_alpha = [5.0] * 4
    body.kappa = [0.5, -0.5, 0.5, -0.5]
    for _ in range(3):
        body.step(0.001, 0.0, [0.0] * 4)
        assert _friction_use(body, vehicle.tyre) <= 1.0
        assert abs(sum(body.wheel_fy)) <= body.mass * lateral_accel_bound(vehicle, MU)


def test_standstill_oscillation_still_damped(vehicle, low_mu):
    # The damping's purpose: a car pushed sideways at standstill settles on its tyre springs.
    body = Body(vehicle, low_mu)
    body.reset(0.0)
    body.vy = 0.05
    for _ in range(3000):
        body.step(0.001, 0.0, [0.0] * 4)
    assert abs(body.vy) < 1e-3 and max(abs(t) for t in body.tan_alpha) < 1e-2


@pytest.fixture(scope="module")
def fishhook_mu_half(vehicle, low_mu):
    """Passive fishhook at 65 km/h on mu 0.5, checked at every millisecond."""
    plant = Plant(vehicle, low_mu, load_scaled_manoeuvre("fishhook", vehicle, low_mu,
                                                         entry_speed_kph=65.0))
    c, body = vehicle.tyre, plant.body
    worst = {"cg_accel": 0.0, "imu_accel": 0.0, "force_ratio": 0.0, "tyre_use": 0.0}
    while not plant.finished() and plant.time < 30.0:
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        for _ in range(10):
            plant.step(0.001)
            worst["tyre_use"] = max(worst["tyre_use"], _friction_use(body, c))
            steer = plant.driver.steer_wheel_angle / vehicle.driveline.steering_ratio
            cos_d, sin_d = math.cos(steer), math.sin(steer)
            front = list(zip(body.wheel_fx[:2], body.wheel_fy[:2], strict=True))
            fx = sum(body.wheel_fx[2:]) + sum(x * cos_d - y * sin_d for x, y in front)
            fy = sum(body.wheel_fy[2:]) + sum(x * sin_d + y * cos_d for x, y in front)
            worst["cg_accel"] = max(worst["cg_accel"], abs(fy) / body.mass)
            ratio = math.hypot(fx, fy) / (body.mu * sum(body.loads))
            worst["force_ratio"] = max(worst["force_ratio"], ratio)
        imu = plant.sensor_signals()["IMU"]["LAT_ACCEL"]
        worst["imu_accel"] = max(worst["imu_accel"], abs(imu))
    return plant, worst


def test_fishhook_on_half_friction_stays_within_friction(vehicle, fishhook_mu_half):
    plant, worst = fishhook_mu_half
    assert worst["tyre_use"] <= 1.0  # every tyre, every millisecond, within its MF peak
    bound = lateral_accel_bound(vehicle, MU)
    assert worst["cg_accel"] <= bound  # the vehicle's CoG: total tyre force / mass
    # The resultant of all four tyre forces: within the larger peak factor at the static load
    # (longitudinal, PDX1 + PDX2 dfz = 1.21) times mu sum(Fz). Measured: 1.02.
    c = vehicle.tyre
    dfz = (vehicle.body.mass * GRAVITY / 4.0 - c.fnomin) / c.fnomin
    peak = max(c.pdx1 + c.pdx2 * dfz, abs(c.pdy1 + c.pdy2 * dfz))
    assert worst["force_ratio"] <= peak
    # Roll-axis and IMU (sprung CoG) accelerations differ from it by the roll acceleration.
    assert plant.summary()["max_abs_lat_accel"] <= 1.1 * bound
    assert worst["imu_accel"] <= 1.1 * bound


def test_fishhook_on_half_friction_slides_instead_of_tipping(fishhook_mu_half):
    summary = fishhook_mu_half[0].summary()
    assert not summary["two_wheel_lift"]
    assert not summary["tip_up"] and summary["max_lift_height"] == 0.0
    assert not summary["rolled_over"]
    assert summary["max_abs_roll_deg"] < 6.0  # ~5 deg/g roll gradient, at most ~0.56 g


def test_the_reference_angle_on_a_road_below_0_3_g_is_a_clear_error(capsys, tmp_path):
    """Below 0.3 g of grip the slowly increasing steer never reaches the 0.3 g angle A, so a
    manoeuvre given in multiples of A is undefined: the offline runner says so in one line and
    exits 2 (it once ended in a RuntimeError traceback)."""
    from fwid.offline.cli import main

    code = main(["run", "fishhook", "--speed-kph", "35", "--mu-scale", "0.25", "--mode",
                 "passive", "--out", str(tmp_path)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == ["fwid-offline: slowly increasing steer (left) never reached 0.3 g on this "
                   "road, so an amplitude in multiples of that angle is undefined: give it in "
                   "degrees instead"]

"""The longitudinal-speed Kalman filter (daemon/core/estimation/velocity.py) step by step
against the scalar KF written out by hand: the kinematic prediction of eq. (1), the process
and measurement variances, the gain, the innovation gate, the single wheel's gate, and the
coasting confidence."""

from __future__ import annotations

import math

import pytest

from fwid.daemon.core.estimation.velocity import LongitudinalVelocityEstimator
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.core.vehicle_model import VehicleModel

FZ = (5000.0,) * 4
DT = 0.01
NO_FORCE = (0.0,) * 4


@pytest.fixture
def estimator(vehicle):
    return LongitudinalVelocityEstimator(vehicle, VehicleModel(vehicle).tyre,
                                         load_tuning().estimation)


def straight(estimator, vx: float) -> tuple[float, ...]:
    """Wheel speeds (rad/s) whose slip-compensated references are all ``vx`` (no force)."""
    slip = estimator.tyre.slip_from_force(0.0, FZ[0], 1.0)
    return (vx * (1.0 + slip) / estimator.radius,) * 4


def step(estimator, speeds, ax=0.0, vy=0.0, yaw_rate=0.0, accels=(0.0,) * 4):
    return estimator.update(speeds, accels, NO_FORCE, FZ, 1.0, 0.0, vy, yaw_rate, ax, DT)


def test_the_first_update_is_the_mean_reference_with_the_wheel_noise_as_variance(estimator):
    t = estimator.tuning
    speeds = tuple(s * k for s, k in zip(straight(estimator, 20.0), (1.0, 1.01, 0.99, 1.02),
                                         strict=True))
    refs = estimator.wheel_reference_speeds(speeds, NO_FORCE, FZ, 1.0, 0.0, 0.0, 0.0)
    assert step(estimator, speeds) == pytest.approx(sum(refs) / 4.0, rel=1e-12)
    assert estimator.variance == pytest.approx(t.vx_wheel_noise ** 2, rel=1e-12)
    assert estimator.confidence == 1.0


def test_a_trusted_update_is_the_scalar_kalman_step_by_hand(estimator):
    """Prediction vx + dT (a_x + vy r), P + q^2 dT; four wheels: R = sigma^2 / 4; gain
    K = P / (P + R); vx + K (measured - vx), (1 - K) P."""
    t = estimator.tuning
    step(estimator, straight(estimator, 20.0))
    vx0, p0 = estimator.vx, estimator.variance
    ax, vy, r = 0.8, 0.5, 0.2
    speeds = straight(estimator, 20.3)
    measured = sum(estimator.wheel_reference_speeds(speeds, NO_FORCE, FZ, 1.0, 0.0, vy, r)) / 4
    predicted = vx0 + DT * (ax + vy * r)
    p = p0 + t.vx_accel_noise ** 2 * DT
    noise = t.vx_wheel_noise ** 2 / 4
    gain = p / (p + noise)
    assert step(estimator, speeds, ax, vy, r) == pytest.approx(
        predicted + gain * (measured - predicted), rel=1e-12)
    assert estimator.variance == pytest.approx((1.0 - gain) * p, rel=1e-12)
    assert estimator.wheels_used == 4 and estimator.coast_time == 0.0


def test_without_trusted_wheels_it_coasts_on_eq1_and_the_confidence_falls_linearly(estimator):
    """Every wheel's acceleration disagrees with a_x (all four spin): the estimate integrates
    a_x + vy r alone, its variance grows by q^2 dT a tick, the confidence is 1 - t / T."""
    t = estimator.tuning
    step(estimator, straight(estimator, 20.0))
    vx0, p0 = estimator.vx, estimator.variance
    spinning = (2.0 * t.vx_wheel_accel_gate / estimator.radius,) * 4
    ax, vy, r, n = -1.0, 0.4, 0.3, 50
    for _ in range(n):
        step(estimator, straight(estimator, 25.0), ax, vy, r, accels=spinning)
    assert estimator.wheels_used == 0
    assert estimator.vx == pytest.approx(vx0 + n * DT * (ax + vy * r), rel=1e-9)
    assert estimator.variance == pytest.approx(p0 + n * t.vx_accel_noise ** 2 * DT, rel=1e-9)
    assert estimator.coast_time == pytest.approx(n * DT, rel=1e-9)
    assert estimator.confidence == pytest.approx(1.0 - n * DT / t.vx_coast_confidence_time,
                                                 rel=1e-9)
    step(estimator, straight(estimator, estimator.vx))   # the wheels agree again
    assert estimator.wheels_used == 4 and estimator.confidence == 1.0


def test_a_wheel_speed_outside_the_innovation_gate_is_refused(estimator):
    """The gate is max(vx_innovation_gate, 3 sigma of the innovation): 1.4 m/s off is used,
    1.6 m/s off is not (sigma ~0.08 m/s here), and a refused tick counts as coasting."""
    t = estimator.tuning
    step(estimator, straight(estimator, 20.0))
    sigma = math.sqrt(estimator.variance + t.vx_accel_noise ** 2 * DT + t.vx_wheel_noise ** 2 / 4)
    assert 3.0 * sigma < t.vx_innovation_gate == 1.5
    far = estimator.vx + 1.6
    step(estimator, straight(estimator, far))
    assert estimator.wheels_used == 0 and estimator.coast_time == pytest.approx(DT)
    assert estimator.vx < far - 1.5
    before = estimator.vx
    step(estimator, straight(estimator, before + 1.4))
    assert estimator.wheels_used == 4 and estimator.vx > before + 0.5   # the gain is ~0.8


def test_a_wheel_off_the_others_and_the_prediction_is_left_out(estimator):
    """A lifted wheel whose load the estimate misses spins on at its own speed: one wheel 1 m/s
    fast (beyond its own 3 sigma, inside the mean's 1.5 m/s gate) while three agree with the
    prediction gives the KF step on those three; 2 sigma off it is used with the others."""
    t = estimator.tuning
    step(estimator, straight(estimator, 20.0))
    vx0, p0 = estimator.vx, estimator.variance
    p = p0 + t.vx_accel_noise ** 2 * DT
    wheel_sigma = math.sqrt(p + t.vx_wheel_noise ** 2)
    assert 3.0 * wheel_sigma < 1.0 < t.vx_innovation_gate
    speeds = list(straight(estimator, 20.0))
    speeds[2] = straight(estimator, 21.0)[0]   # the inner rear, say
    refs = estimator.wheel_reference_speeds(speeds, NO_FORCE, FZ, 1.0, 0.0, 0.0, 0.0)
    gain = p / (p + t.vx_wheel_noise ** 2 / 3)
    measured = (refs[0] + refs[1] + refs[3]) / 3
    assert step(estimator, tuple(speeds)) == pytest.approx(vx0 + gain * (measured - vx0),
                                                           rel=1e-12)
    assert estimator.wheels_used == 3
    before, p = estimator.vx, estimator.variance + t.vx_accel_noise ** 2 * DT
    speeds[2] = straight(estimator, before + 2.0 * math.sqrt(p + t.vx_wheel_noise ** 2))[0]
    step(estimator, tuple(speeds))
    assert estimator.wheels_used == 4


def test_a_wheel_near_its_adhesion_peak_is_not_trusted(estimator):
    """Trusted only below vx_trust_utilisation of the peak force: a driving force just above
    it on every wheel leaves the estimate coasting."""
    t = estimator.tuning
    step(estimator, straight(estimator, 20.0))
    peak = estimator.tyre.longitudinal_peak(FZ[0], 1.0)
    over = (1.01 * t.vx_trust_utilisation * peak,) * 4
    estimator.update(straight(estimator, 20.0), (0.0,) * 4, over, FZ, 1.0, 0.0, 0.0, 0.0, 0.0,
                     DT)
    assert estimator.wheels_used == 0
    under = (0.99 * t.vx_trust_utilisation * peak,) * 4
    estimator.update(straight(estimator, 20.0), (0.0,) * 4, under, FZ, 1.0, 0.0, 0.0, 0.0, 0.0,
                     DT)
    assert estimator.wheels_used == 4


def test_after_a_long_coast_the_gate_is_three_sigma_of_the_innovation(estimator):
    """4 s of coasting grow the variance to ~1 (m/s)^2: the gate is then 3 sigma, wider than
    vx_innovation_gate; 3.5 sigma off is refused, 2.5 sigma off is used."""
    t = estimator.tuning
    step(estimator, straight(estimator, 20.0))
    spinning = (2.0 * t.vx_wheel_accel_gate / estimator.radius,) * 4
    for _ in range(400):
        step(estimator, straight(estimator, 20.0), accels=spinning)
    sigma = math.sqrt(estimator.variance + t.vx_accel_noise ** 2 * DT + t.vx_wheel_noise ** 2 / 4)
    assert 3.0 * sigma > t.vx_innovation_gate
    step(estimator, straight(estimator, estimator.vx + 3.5 * sigma))
    assert estimator.wheels_used == 0
    step(estimator, straight(estimator, estimator.vx + 2.5 * sigma))
    assert estimator.wheels_used == 4

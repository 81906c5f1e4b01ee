"""The (vy, mu) EKF step by step against the textbook matrix form of the Kalman filter.

Its plant-run tests (tests/daemon/core/test_estimation.py) judge vy and mu within tolerances
that a wrong gain, a wrong covariance step or a swapped sensitivity stays inside; here each
step is computed again with numpy: x+ = x + K y, K = P H^T / (H P H^T + R), P+ = (I - K H) P.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fwid.config.vehicle import GRAVITY
from fwid.daemon.core.estimation.lateral import SideslipFrictionEkf
from fwid.daemon.core.vehicle_model import Linearisation

MU_NOMINAL, PEAK = 1.0, 1.2
DT = 0.01


def _ekf(tuning) -> SideslipFrictionEkf:
    return SideslipFrictionEkf(tuning.estimation, MU_NOMINAL, PEAK)


def _model(a11: float, a21: float, ay_model: float, yaw_accel_model: float, ay_d_mu: float,
           yaw_d_mu: float) -> Linearisation:
    """A linearisation with only what the EKF reads set (the rest distinct, to catch a wrong
    index: a[3][1] and a[1][2] are not the sensitivities)."""
    a = [[0.0] * 5 for _ in range(5)]
    a[1][1], a[2][1] = a11, a21
    a[3][1], a[1][2], a[2][2] = 17.0, -23.0, 29.0
    xdot = (0.1, 0.2, yaw_accel_model, 0.3, 0.4)
    return Linearisation(xdot=xdot, a=tuple(map(tuple, a)), b=((0.0,) * 4,) * 5,
                         lateral_accel=ay_model, lateral_forces=(0.0,) * 4,
                         lateral_accel_d_mu=ay_d_mu, yaw_accel_d_mu=yaw_d_mu)


def _kalman(x: np.ndarray, p: np.ndarray, h: np.ndarray, innovation: float, noise: float):
    s = float(h @ p @ h) + noise ** 2
    k = p @ h / s
    return x + k * innovation, (np.eye(2) - np.outer(k, h)) @ p


def test_predict_integrates_eq2_and_adds_the_process_noise(tuning):
    t = tuning.estimation
    ekf = _ekf(tuning)
    p0 = np.array(ekf.p)
    ekf.predict(ay_kin=3.0, vx=20.0, yaw_rate=0.1, dt=DT)
    assert ekf.vy == pytest.approx(DT * (3.0 - 20.0 * 0.1), rel=1e-12)   # eq. (2)
    expected = p0 + np.diag([t.vy_accel_noise ** 2, t.mu_process_noise ** 2]) * DT
    assert np.array(ekf.p) == pytest.approx(expected, rel=1e-12)
    assert ekf.mu == MU_NOMINAL
    assert ekf.vy_std == pytest.approx(math.sqrt(expected[0, 0]), rel=1e-12)


def test_correct_is_two_sequential_kalman_updates_in_matrix_form(tuning):
    t = tuning.estimation
    ekf = _ekf(tuning)
    ekf.predict(0.5, 15.0, 0.0, DT)           # vy off zero
    ekf.p = [[0.12, 0.03], [0.03, 0.05]]      # a correlated prior, as after corrections
    x = np.array([ekf.vy, ekf.mu])
    p = np.array(ekf.p)
    # Both sensitivities to mu above their thresholds: both measurements update mu.
    model = _model(a11=-4.0, a21=2.5, ay_model=5.0, yaw_accel_model=0.7, ay_d_mu=3.0,
                   yaw_d_mu=-1.8)
    ay_kin, yaw_accel = 5.6, 0.2
    ekf.correct(ay_kin, yaw_accel, ax=0.0, model=model)
    x, p = _kalman(x, p, np.array([-4.0, 3.0]), ay_kin - 5.0, t.ay_noise)
    x, p = _kalman(x, p, np.array([2.5, -1.8]), yaw_accel - 0.7, t.yaw_accel_noise)
    assert (ekf.vy, ekf.mu) == pytest.approx(tuple(x), rel=1e-12)
    assert np.array(ekf.p) == pytest.approx(p, rel=1e-12)
    assert ekf.mu_confidence == 1.0           # excited on this tick


def test_a_weak_mu_sensitivity_updates_vy_only_and_the_confidence_decays(tuning):
    t = tuning.estimation
    ekf = _ekf(tuning)
    assert ekf.mu_confidence == 0.0           # never excited
    weak_ay, weak_yaw = 0.5 * t.mu_excitation, 0.5 * t.mu_yaw_excitation
    model = _model(-4.0, 2.5, 5.0, 0.7, weak_ay, weak_yaw)
    x, p = np.array([ekf.vy, ekf.mu]), np.array(ekf.p)
    ekf.correct(5.6, 0.2, 0.0, model)
    x, p = _kalman(x, p, np.array([-4.0, 0.0]), 0.6, t.ay_noise)
    x, p = _kalman(x, p, np.array([2.5, 0.0]), -0.5, t.yaw_accel_noise)
    assert ekf.mu == MU_NOMINAL and ekf.vy == pytest.approx(x[0], rel=1e-12)
    assert np.array(ekf.p) == pytest.approx(p, rel=1e-12)
    assert ekf.mu_confidence == 0.0
    # One excited update, then the confidence falls linearly to zero over 2 s.
    ekf.correct(5.0, 0.7, 0.0, _model(-4.0, 2.5, 5.0, 0.7, 3.0, 0.0))
    assert ekf.mu_confidence == 1.0
    for _ in range(50):
        ekf.predict(0.0, 15.0, 0.0, DT)
    assert ekf.mu_confidence == pytest.approx(0.75, rel=1e-9)
    for _ in range(200):
        ekf.predict(0.0, 15.0, 0.0, DT)
    assert ekf.mu_confidence == 0.0


def test_the_measured_acceleration_bounds_mu_below_and_the_range_above(tuning):
    t = tuning.estimation
    ekf = _ekf(tuning)
    quiet = _model(-4.0, 2.5, 4.0, 0.0, 0.0, 0.0)   # zero innovation, no mu sensitivity
    ekf.mu = 0.3
    ekf.correct(4.0, 0.0, ax=3.0, model=quiet)
    assert ekf.mu == pytest.approx(math.hypot(3.0, 4.0) / (GRAVITY * PEAK), rel=1e-12)
    ekf.mu = 5.0
    ekf.correct(4.0, 0.0, ax=0.0, model=quiet)
    assert ekf.mu == t.mu_max
    ekf.mu = 0.0
    ekf.correct(0.0, 0.0, ax=0.0, model=_model(-4.0, 2.5, 0.0, 0.0, 0.0, 0.0))
    assert ekf.mu == t.mu_min


def test_reset_returns_to_the_nominal_prior(tuning):
    ekf = _ekf(tuning)
    fresh = (ekf.vy, ekf.mu, [row[:] for row in ekf.p], ekf.mu_confidence)
    ekf.predict(3.0, 20.0, 0.1, DT)
    ekf.correct(6.0, 1.0, 2.0, _model(-4.0, 2.5, 5.0, 0.7, 3.0, 2.0))
    ekf.reset()
    assert (ekf.vy, ekf.mu, ekf.p, ekf.mu_confidence) == fresh

"""Predicted load transfer ratio, eq. (15), after ``n_predict`` steps of the nonlinear model.

The driver's steering over the prediction is extrapolated with a quadratic polynomial fitted by
least squares to the samples of the last ``steering_fit_window`` seconds (``steering_profile``):
the fitted rate is clamped to the handwheel's physical maximum; the quadratic term is used only
while it slows the handwheel down, up to the parabola's vertex (a driver's ramp ends, it does
not steepen for the whole horizon; and at the end of a ramp the window's corner bends the fit
so that an accelerating parabola would invent a reversal the driver has not begun: single-tick
sign flips of the prediction; a fitted rate against the window's net motion is such a bend
and is dropped); the angle is held beyond ``steering_hold_after`` or the vertex
and clipped to the wheel's range. Each sample is timed by its frame's send time on the
sender's cycle grid (``fwid.daemon.sender_clock``), and a tick without a new frame adds none
(the tick's own time, on a bus whose sender and receiver drift, repeated a sample on one tick
in 15 and skipped one on the next; the receive times carry each frame's latency: kinks the fit
read as rate).
While a stall of the sender lies inside the window (a sample spacing over
``steering_stall_factor`` x the median) the fit is not used: the newest angle is carried on at
the sensor's own rate. The wheel forces are the driver's request split equally and
held (what happens if the controller does not intervene). Each step
recomputes the wheel loads from the predicted roll, roll rate and lateral acceleration
(``VehicleModel.wheel_loads``). The LTR adds the geometric roll-centre and unsprung part that
eq. (15) leaves out, estimated from the predicted a_y (``VehicleModel.load_transfer_ratio``).

The rollout (:func:`rollout`) is plain Python over plain floats; :class:`LtrPredictor` runs
it as it is (``kernel: python``, the reference) or compiled by Numba from the same source
(``compiled``, ``fwid.config.kernels``).
"""

from __future__ import annotations

import itertools
from collections import deque
from dataclasses import dataclass

from fwid.config.kernels import Kernel, kernel_part, select
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.tuning import PredictionTuning
from fwid.daemon.core.tyre_model import TyreParams
from fwid.daemon.core.vehicle_model import (
    ModelParams,
    State,
    VehicleModel,
    derivatives,
    load_transfer_ratio,
    wheel_loads,
)

_MIN_SPEED = 1.0   # m/s: the rollout stops when the predicted vehicle has (almost) stopped
_TIME_TOLERANCE = 1e-6  # s: a sample at the window's edge leaves, whatever the times' rounding


class SteeringExtrapolator:
    """Quadratic least-squares extrapolation of the steering-wheel angle."""

    def __init__(self, tuning: PredictionTuning) -> None:
        self.tuning = tuning
        self.samples: deque[tuple[float, float]] = deque()
        self.sensor_rate = 0.0   # rad/s, the steering sensor's own rate at the latest sample

    def add(self, time: float, angle: float, sensor_rate: float) -> None:
        """The sample sent at ``time``: one older than the newest is ignored, one at the
        newest's time (the same frame seen by another tick) replaces it."""
        if self.samples and time <= self.samples[-1][0]:
            if time < self.samples[-1][0]:
                return
            self.samples.pop()
        if self._ramp_ends_at(time, angle):
            while len(self.samples) > 1:
                self.samples.popleft()
        self.sensor_rate = sensor_rate
        self.samples.append((time, angle))
        oldest = time - self.tuning.steering_fit_window + _TIME_TOLERANCE
        while self.samples and self.samples[0][0] < oldest:
            self.samples.popleft()

    def coefficients(self) -> tuple[float, float, float]:
        """(c0, c1, c2) of angle(t_now + tau) = c0 + c1 tau + c2 tau^2, t_now the newest
        sample's time (the instant of the other sensors' frames of the same cycle, which the
        rollout starts from)."""
        if not self.samples:
            return 0.0, 0.0, 0.0
        t_now, latest = self.samples[-1]
        n = len(self.samples)
        if n < 3:   # (samples without a time spread give det = 0 below)
            return latest, 0.0, 0.0
        if self._gap_in_window():
            # The sender stalled inside the window (a frame far later than the others) and
            # caught up: the samples around the stall are not on one time base, and a fit
            # across them bent the rate. Until the stall has left the window the sensor's own
            # rate carries the angle.
            return latest, self.sensor_rate, 0.0
        # Normal equations of the fit in tau = t - t_now, solved by Cramer's rule:
        # s_k = sum tau^k (k <= 4), b_k = sum tau^k y (k <= 2).
        s0 = s1 = s2 = s3 = s4 = b0 = b1 = b2 = 0.0
        for t, y in self.samples:
            tau = t - t_now
            tau2 = tau * tau
            tau3 = tau2 * tau
            s0 += 1.0
            s1 += tau
            s2 += tau2
            s3 += tau3
            s4 += tau3 * tau
            b0 += y
            b1 += tau * y
            b2 += tau2 * y
        det = _det3(((s0, s1, s2), (s1, s2, s3), (s2, s3, s4)))
        if abs(det) < 1e-18:
            return latest, 0.0, 0.0
        coeffs = (_det3(((b0, s1, s2), (b1, s2, s3), (b2, s3, s4))) / det,
                  _det3(((s0, b0, s2), (s1, b1, s3), (s2, b2, s4))) / det,
                  _det3(((s0, s1, b0), (s1, s2, b1), (s2, s3, b2))) / det)
        if coeffs[1] * (latest - self.samples[0][1]) < 0.0:
            # The fitted rate opposes the window's net motion: the corner at the end of a ramp
            # bent the fit, the driver is holding. (A reversal moves the window the new way.)
            return coeffs[0], 0.0, 0.0
        return coeffs

    def _ramp_ends_at(self, time: float, angle: float) -> bool:
        """The newest interval (to ``time``, ``angle``) has stopped the ramp of the one
        before: at most steering_ramp_end_ratio of its rate, that rate at least
        steering_ramp_end_rate. Not across a stall of the sender (an interval over
        steering_stall_factor x the one before), whose samples resume where they stopped."""
        if len(self.samples) < 2:
            return False
        t = self.tuning
        (t1, y1), (t2, y2) = self.samples[-2], self.samples[-1]
        if time - t2 > t.steering_stall_factor * (t2 - t1):
            return False
        ramp_rate = abs(y2 - y1) / (t2 - t1)
        rate = abs(angle - y2) / (time - t2)
        return (ramp_rate >= t.steering_ramp_end_rate
                and rate <= t.steering_ramp_end_ratio * ramp_rate)

    def _gap_in_window(self) -> bool:
        """A spacing over steering_stall_factor x the window's median spacing."""
        times = [t for t, _ in self.samples]
        spacings = sorted(b - a for a, b in itertools.pairwise(times))
        return spacings[-1] > self.tuning.steering_stall_factor * spacings[len(spacings) // 2]

    def reset(self) -> None:
        self.samples.clear()


@dataclass(frozen=True)
class SteeringProfile:
    """angle(tau) = c0 + c1 t + c2 t^2 with t = min(tau, hold), clipped to +-limit."""

    c0: float
    c1: float
    c2: float
    hold: float
    limit: float

    def angle(self, tau: float) -> float:
        return steering_angle(self.c0, self.c1, self.c2, self.hold, self.limit, tau)


@kernel_part
def steering_angle(c0: float, c1: float, c2: float, hold: float, limit: float,
                   tau: float) -> float:
    """``SteeringProfile.angle``."""
    t = min(tau, hold)
    return max(-limit, min(limit, c0 + c1 * t + c2 * t * t))


def steering_profile(coefficients: tuple[float, float, float],
                     tuning: PredictionTuning) -> SteeringProfile:
    """The fit shaped as the module docstring says: rate clamp, decelerating quadratic only."""
    c0, c1, c2 = coefficients
    rate_max = tuning.max_steering_wheel_rate
    c1 = max(-rate_max, min(rate_max, c1))
    hold = tuning.steering_hold_after
    if c1 * c2 < 0.0:
        hold = min(hold, -c1 / (2.0 * c2))   # vertex of the parabola ahead
    else:
        c2 = 0.0                             # accelerating: continue the current rate only
    return SteeringProfile(c0, c1, c2, hold, tuning.max_steering_wheel_angle)


def _det3(m) -> float:
    return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))


@dataclass(frozen=True)
class LtrPrediction:
    ltr: float             # eq. (15) + geometric part at k + n_predict
    roll: float
    roll_rate: float
    peak_ltr: float        # largest |LTR| along the prediction (reported)


class LtrPredictor:
    """Eq. (15)'s prediction with the rollout ``kernel`` asks for.
    A compiled one is compiled and run once here, so its first tick costs what any does; where
    it cannot be compiled the Python source runs (the same results) and ``kernel_unavailable``
    says why, for the shell to log (the core logs nothing)."""

    def __init__(self, model: VehicleModel, tuning: PredictionTuning, steering_ratio: float,
                 kernel: Kernel = Kernel.PYTHON) -> None:
        self.model = model
        self.tuning = tuning
        self.steering_ratio = steering_ratio
        example = (model.params, model.tyre.params, tuning.n_predict, tuning.step,
                   steering_ratio, (10.0, 0.0, 0.0, 0.0, 0.0), 0.1, 0.0, 0.0, 0.0, 1.0,
                   (0.0, 0.0, 0.0, 0.0), 1.0, 0.0, 0.0)
        self.rollout, self.kernel_unavailable = select(kernel, rollout, *example)

    @property
    def kernel(self) -> Kernel:
        """The kernel that runs."""
        return Kernel.PYTHON if self.rollout is rollout else Kernel.COMPILED

    def predict(self, state: State, steering: SteeringProfile, forces: Quad, mu: float,
                ay: float, ax: float) -> LtrPrediction:
        """Euler rollout of eq. (1)-(7) over n_predict steps of ``tuning.step``."""
        ltr, roll, rate, peak = self.rollout(
            self.model.params, self.model.tyre.params, self.tuning.n_predict, self.tuning.step,
            self.steering_ratio, state, steering.c0, steering.c1, steering.c2, steering.hold,
            steering.limit, forces, mu, ay, ax)
        return LtrPrediction(ltr=ltr, roll=roll, roll_rate=rate, peak_ltr=peak)


def rollout(p: ModelParams, tyre: TyreParams, n_predict: int, h: float, steering_ratio: float,
            state: State, c0: float, c1: float, c2: float, hold: float, limit: float,
            forces: Quad, mu: float, ay: float, ax: float) -> tuple[float, float, float, float]:
    """(LTR at the end, roll, roll rate, peak |LTR|) of ``n_predict`` Euler steps of ``h``
    from ``state``, the handwheel following ``steering_angle(c0, c1, c2, hold, limit, .)``."""
    vx, vy, r, roll, rate = state
    peak = abs(load_transfer_ratio(p, roll, rate, ay))
    ltr = 0.0
    for k in range(1, n_predict + 1):
        if vx < _MIN_SPEED:
            break
        angle = steering_angle(c0, c1, c2, hold, limit, (k - 1) * h)
        fz = wheel_loads(p, roll, rate, ay, ax)
        d, ay, _ = derivatives(p, tyre, (vx, vy, r, roll, rate), forces, angle / steering_ratio,
                               fz, mu)
        vx, vy, r, roll, rate = (vx + h * d[0], vy + h * d[1], r + h * d[2], roll + h * d[3],
                                 rate + h * d[4])
        ax = d[0] - vy * r
        ltr = load_transfer_ratio(p, roll, rate, ay)   # eq. (15) + geometric part
        peak = max(peak, abs(ltr))
    return ltr, roll, rate, peak

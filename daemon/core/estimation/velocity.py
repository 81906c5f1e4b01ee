"""Longitudinal speed: a_x integration corrected by slip-compensated wheel speeds (scalar KF).

Every wheel is driven, so no wheel is a free-rolling reference. Each wheel's speed is corrected
for the slip its estimated force needs (the pure-slip tyre curve inverted at the eq. (20) force)
and moved to the CoG. A wheel is used only while its load says it touches the road, its force
is well below its adhesion peak and its acceleration agrees with a_x; where some wheels agree
with the prediction, a wheel farther from it than its own 3 sigma is left out (a lifted wheel
whose load the estimate misses spins free of the road), and the mean's innovation is gated.
When all four wheels slip at once, no wheel qualifies and the estimate coasts on a_x, its
variance and its gate growing until the wheels agree again; the confidence falls linearly
over the coast time.
"""

from __future__ import annotations

import math

from fwid.config.kernels import Kernel, select
from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.estimation.vertical_loads import on_the_road
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.tuning import EstimationTuning
from fwid.daemon.core.tyre_model import MagicFormulaTyre, TyreParams, slip_from_force


def wheel_reference_speeds(tyre: TyreParams, radius: float, pos_x: Quad, pos_y: Quad,
                           wheel_speeds: Quad, fx: Quad, fz: Quad, mu: float, delta: float,
                           vy: float, yaw_rate: float) -> Quad:
    """Each wheel's estimate of vx at the CoG (slip compensated; a kernel,
    ``fwid.config.kernels``)."""
    cd, sd = math.cos(delta), math.sin(delta)
    out = [0.0, 0.0, 0.0, 0.0]
    for i in range(4):
        kappa = slip_from_force(tyre, fx[i], fz[i], mu, False)[0]   # floors a lifted wheel
        v_wheel = wheel_speeds[i] * radius / (1.0 + kappa)   # along the wheel plane
        vy_i = vy + pos_x[i] * yaw_rate
        vx_i = (v_wheel - vy_i * sd) / cd if i < 2 else v_wheel
        out[i] = vx_i + pos_y[i] * yaw_rate
    return (out[0], out[1], out[2], out[3])


class LongitudinalVelocityEstimator:
    def __init__(self, vehicle: VehicleConfig, tyre: MagicFormulaTyre,
                 tuning: EstimationTuning, kernel: Kernel = Kernel.PYTHON) -> None:
        """``kernel``: how the wheels' reference speeds are computed; where a compiled one
        cannot be had the source runs and ``kernel_unavailable`` says why."""
        self.tyre = tyre
        self.tuning = tuning
        self.radius = vehicle.tyre.effective_radius
        body = vehicle.body
        self.pos_x = (body.cg_to_front_axle, body.cg_to_front_axle,
                      -body.cg_to_rear_axle, -body.cg_to_rear_axle)
        self.pos_y = (body.track_front / 2, -body.track_front / 2,
                      body.track_rear / 2, -body.track_rear / 2)
        self.static_loads = vehicle.static_wheel_loads()
        self.vx: float | None = None
        self.variance = 0.0
        self.coast_time = 0.0
        self.wheels_used = 0
        zero = (0.0, 0.0, 0.0, 0.0)
        self._reference_speeds, self.kernel_unavailable = select(
            kernel, wheel_reference_speeds, tyre.params, self.radius, self.pos_x, self.pos_y,
            zero, zero, self.static_loads, 1.0, 0.0, 0.0, 0.0)

    def wheel_reference_speeds(self, wheel_speeds: Quad, fx: Quad, fz: Quad, mu: float,
                               delta: float, vy: float, yaw_rate: float) -> Quad:
        """Each wheel's estimate of vx at the CoG (slip compensated)."""
        return self._reference_speeds(self.tyre.params, self.radius, self.pos_x, self.pos_y,
                                      wheel_speeds, fx, fz, mu, delta, vy, yaw_rate)

    def update(self, wheel_speeds: Quad, wheel_accels: Quad, fx: Quad, fz: Quad, mu: float,
               delta: float, vy: float, yaw_rate: float, ax: float, dt: float) -> float:
        t = self.tuning
        refs = self.wheel_reference_speeds(wheel_speeds, fx, fz, mu, delta, vy, yaw_rate)
        if self.vx is None:
            self.vx = sum(refs) / 4.0
            self.variance = t.vx_wheel_noise ** 2
            return self.vx
        self.vx += dt * (ax + vy * yaw_rate)           # eq. (1) kinematics: vx_dot = a_x + vy r
        self.variance += t.vx_accel_noise ** 2 * dt
        touching = on_the_road(fz, self.static_loads)
        candidates = [
            refs[i] for i in range(4)
            if touching[i]
            and abs(fx[i]) < t.vx_trust_utilisation * self.tyre.longitudinal_peak(fz[i], mu)
            and abs(wheel_accels[i] * self.radius - ax) < t.vx_wheel_accel_gate
        ]
        # A wheel off the road spins on at its own speed: where some wheels agree with the
        # prediction, one farther off than its own 3 sigma is left out.
        wheel_gate = 3.0 * math.sqrt(self.variance + t.vx_wheel_noise ** 2)
        agreeing = [v for v in candidates if abs(v - self.vx) <= wheel_gate]
        trusted = agreeing or candidates
        self.wheels_used = len(trusted)
        if trusted:
            measured = sum(trusted) / len(trusted)
            r = t.vx_wheel_noise ** 2 / len(trusted)
            innovation = measured - self.vx
            gate = max(t.vx_innovation_gate, 3.0 * math.sqrt(self.variance + r))
            if abs(innovation) <= gate:
                gain = self.variance / (self.variance + r)
                self.vx += gain * innovation
                self.variance *= 1.0 - gain
                self.coast_time = 0.0
                return self.vx
            self.wheels_used = 0
        self.coast_time += dt
        return self.vx

    @property
    def confidence(self) -> float:
        return max(0.0, 1.0 - self.coast_time / self.tuning.vx_coast_confidence_time)

    def reset(self) -> None:
        self.vx = None
        self.variance = 0.0
        self.coast_time = 0.0
        self.wheels_used = 0

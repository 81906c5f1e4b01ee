"""Steady cornering and straight-line motion against analytic references from the same data.

References: steady-state bicycle model (Gillespie 1992, ch. 6) with each axle's side force from
MF 5.2 pure side slip (4.E19-E30, with the S_Hy/S_Vy shifts of the mirror-mounted pair: they
push the axle's tyres against each other, net 2 dFz S_Vy/Fz) at its two wheels' loads, plus
the two yaw terms a four-wheel-driven car with rolling resistance adds
(see ``_steady_turn_reference``);
roll gradient and lateral load transfer from the roll-moment balance with the tyres' vertical
compliance in series (elastic + geometric + unsprung, Milliken 1995, ch. 18); Newton's law
with the wheels' rotational inertia; the analytic coast-down solution of
m_eff v' = -f_r m g - c v^2.
"""

from __future__ import annotations

import math

import pytest

from fwid.config.vehicle import GRAVITY
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.driver import DriverInputs
from fwid.plant_emulator.plant import Plant


def _lateral_force(c, tan_alpha: float, fz: float, mu: float) -> float:
    """Fy0 of MF 5.2 (4.E19-E30), camber zero, with its S_Hy/S_Vy shifts (mu' of 4.E8)."""
    dfz = (fz - c.fnomin) / c.fnomin
    x = tan_alpha + c.phy1 + c.phy2 * dfz
    d = (c.pdy1 + c.pdy2 * dfz) * mu * fz
    e = min((c.pey1 + c.pey2 * dfz) * (1 - c.pey3 * math.copysign(1.0, x)), 1.0)
    k = c.pky1 * c.fnomin * math.sin(2 * math.atan(fz / (c.pky2 * c.fnomin)))
    bx = k / (c.pcy1 * d) * x
    shift = fz * (c.pvy1 + c.pvy2 * dfz) * 10 * mu / (1 + 9 * mu)
    return d * math.sin(c.pcy1 * math.atan(bx - e * (bx - math.atan(bx)))) + shift


def _side_force(c, slip: float, fz_inner: float, fz_outer: float, mu: float) -> float:
    """Side force of an axle in a left turn at slip angle -``slip``: the outer (right) tyre is
    the data's tyre, the inner (left) one its mirror image, Fy_L(a) = -Fy_R(-a) (tyre.py)."""
    return _lateral_force(c, -slip, fz_outer, mu) - _lateral_force(c, slip, fz_inner, mu)


def _axle_slip(c, force: float, fz_inner: float, fz_outer: float, mu: float) -> float:
    """Slip angle at which the axle's two wheels together give ``force`` (bisection)."""
    lo, hi = 0.0, 0.2
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _side_force(c, mid, fz_inner, fz_outer, mu) < force:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _steady_roll(vehicle, a: float) -> tuple[float, tuple[float, float], tuple[float, float]]:
    """Steady roll at lateral acceleration ``a`` with compliant tyres: the body's roll relative
    to the road (rad), each axle's suspension roll (rad) and the roll moment (N m) each axle's
    wheels react (elastic + geometric + unsprung).

    Per axle: the tyre load transfer dF = (K_axle phi_s + G a) / t rolls the wheels on their
    tyres by phi_u = 2 dF / (k_t t); the rigid body rolls phi = phi_s + phi_u at both axles,
    and K_f phi_sf + K_r phi_sr = m_s h a + m_s g h phi (eq. 4 in steady state). G a is the
    path past the springs: the links' lateral force (axle side force m a b/L less the wheels'
    inertia) at roll-centre height plus the unsprung inertia at wheel-centre height.
    """
    b, s = vehicle.body, vehicle.suspension
    unsprung = (2 * s.unsprung_mass_front, 2 * s.unsprung_mass_rear)
    ms = b.mass - sum(unsprung)
    h = b.cg_above_roll_axis
    share = s.roll_stiffness_share_front
    stiffness = (share * s.roll_stiffness, (1 - share) * s.roll_stiffness)
    track = (b.track_front, b.track_rear)
    side_force = (b.mass * a * b.cg_to_rear_axle / b.wheelbase,
                  b.mass * a * b.cg_to_front_axle / b.wheelbase)
    roll_centre = (b.roll_centre_height_front, b.roll_centre_height_rear)
    r_u = vehicle.tyre.effective_radius
    bypass = [(side_force[i] - unsprung[i] * a) * roll_centre[i] + unsprung[i] * a * r_u
              for i in (0, 1)]
    tyre = [s.tyre_vertical_stiffness * t * t / 2 for t in track]  # tyre roll stiffness
    # phi_s = gain * phi - offset per axle, from phi = phi_s + (K phi_s + G a) / tyre
    gain = [1 / (1 + stiffness[i] / tyre[i]) for i in (0, 1)]
    offset = [bypass[i] / tyre[i] * gain[i] for i in (0, 1)]
    phi = (ms * h * a + sum(stiffness[i] * offset[i] for i in (0, 1))) / (
        sum(stiffness[i] * gain[i] for i in (0, 1)) - ms * GRAVITY * h)
    suspension = (gain[0] * phi - offset[0], gain[1] * phi - offset[1])
    moments = (stiffness[0] * suspension[0] + bypass[0], stiffness[1] * suspension[1] + bypass[1])
    return phi, suspension, moments


def _roll_moments(vehicle, a: float) -> tuple[float, float]:
    return _steady_roll(vehicle, a)[2]


def _steady_turn_reference(vehicle, speed: float, delta: float) -> tuple[float, float]:
    """Lateral acceleration and understeer gradient K = delta/a_y - L/v^2 (rad per m/s^2) of
    a steady turn at road-wheel angle ``delta``, from the vehicle data alone.

    Bicycle-model balance (small angles) with three things the plain linear model leaves out
    (the first two move K by several times the test's tolerance, the third by half of it):

    * Axle loads of steady driving against drag: the tyres push ``drag`` at the ground, which
      moves ``drag * h_cg / L`` from the front to the rear axle (+6 % / +17 % of K at 15/25 m/s).
    * Rolling resistance under lateral load transfer: all four wheels get the same torque, and
      each loses ``f_r Fz`` of it to rolling resistance, so the outer wheels push less than the
      inner ones: a yaw moment ``-f_r * sum(track * transfer) = -f_r * (overturning moment)``
      against the turn (+15-17 % of K, at both speeds).
    * The drive force of the steered front wheels, ``2 Fx_f`` along the wheel heading, has a
      lateral component ``2 Fx_f delta`` that helps the front axle (-1 % of K).

    Each axle's slip is then solved on the MF curve at its two wheels' actual loads (load
    transfer from the roll-moment balance), which holds the MF curvature and the load
    sensitivity of K_ya (+0.6 % of K at 1.3 m/s^2).
    """
    b, d, t = vehicle.body, vehicle.driveline, vehicle.tyre
    length, m, mu, f_r = b.wheelbase, b.mass, vehicle.road_friction, t.rolling_resistance
    drag = 0.5 * d.air_density * d.drag_area * speed**2
    shift = drag * b.cg_height / length / 2  # per wheel
    fl, _, rl, _ = vehicle.static_wheel_loads()
    fz_f, fz_r = fl - shift, rl + shift
    # Wheel balance T = (Fx + f_r Fz) R with equal T and sum(Fx) = drag:
    fx_front = drag / 4 + f_r * (m * GRAVITY / 4 - fz_f)  # per front wheel, wheel frame

    def steer(a: float) -> float:
        m_front, m_rear = _roll_moments(vehicle, a)
        dz_f, dz_r = m_front / b.track_front, m_rear / b.track_rear
        yaw_moment = -f_r * (m_front + m_rear)
        delta_a = 0.0
        for _ in range(4):  # the drive-force term depends on delta itself
            front = (m * a * b.cg_to_rear_axle - yaw_moment) / length - 2 * fx_front * delta_a
            rear = (m * a * b.cg_to_front_axle + yaw_moment) / length
            alpha_f = _axle_slip(t, front, fz_f - dz_f, fz_f + dz_f, mu)
            alpha_r = _axle_slip(t, rear, fz_r - dz_r, fz_r + dz_r, mu)
            delta_a = length * a / speed**2 + alpha_f - alpha_r
        return delta_a

    a = delta * speed**2 / length  # kinematic start; delta/a_y hardly depends on a_y
    for _ in range(6):
        a = delta / (steer(a) / a)
    return a, steer(a) / a - length / speed**2


@pytest.mark.parametrize("speed", [15.0, 25.0])
def test_understeer_gradient_and_yaw_rate_gain(vehicle, steady_turn, speed):
    swa = 6.0  # deg handwheel: 0.5 / 1.3 m/s^2, the linear range
    left, right = steady_turn(speed, swa), steady_turn(speed, -swa)
    # The tyre set is mirrored (tyre.py): left and right runs are mirror images; the half
    # difference is the same figure.
    yaw_rate = 0.5 * (left.body.yaw_rate - right.body.yaw_rate)
    lat = 0.5 * (left.body.lat_accel - right.body.lat_accel)
    delta = math.radians(swa) / vehicle.driveline.steering_ratio
    b = vehicle.body
    _, k = _steady_turn_reference(vehicle, speed, delta)
    gain_reference = speed / (b.wheelbase + k * speed**2)
    understeer = delta / lat - b.wheelbase / speed**2
    # Tolerance. K = m (l_r/C_f - l_f/C_r)/L is a difference of two terms 11x larger than
    # itself, so a 0.1 % error in one axle's side force moves K by 1.1 %: the test is that
    # sensitive on purpose. What the reference still leaves out, each estimated from the tyre
    # data: the kappa-induced side force S_Vyk and G_yk at the kappa the S_Hx offset holds
    # (~2.5e-3; ~0.15 %), the extra drive for the front side force's drag component delta*F_yf
    # (~0.1 %), the two-track kinematics (r t / 2 v_x ~ 0.2 % of the slip, opposite at the two
    # wheels; second order) and the axle loads the roll centres' jacking shifts (tens of N).
    # Together <= 0.7 %; 2 % holds them with margin for other tyre data and
    # still catches a 0.2 % axle-stiffness error. The yaw-rate gain carries K's error times
    # K v^2/(L + K v^2) <= 0.16, so 2 % of K is 0.3 % of the gain: 0.5 %.
    assert understeer == pytest.approx(k, rel=0.02)
    assert yaw_rate / delta == pytest.approx(gain_reference, rel=0.005)


def test_steady_roll_gradient(vehicle, steady_turn):
    plant = steady_turn(20.0, 40.0)
    a = plant.body.lat_accel
    phi, (front, rear), _ = _steady_roll(vehicle, a)
    assert plant.body.roll / a == pytest.approx(phi / a, rel=0.005)
    # The springs' share (what the displacement sensors see): each axle's spring travel.
    travel = plant.body.suspension.travel
    b = vehicle.body
    assert (travel[1] - travel[0]) / b.track_front == pytest.approx(front, rel=0.005)
    assert (travel[3] - travel[2]) / b.track_rear == pytest.approx(rear, rel=0.005)
    # The tyres roll the body a fifth more than Table 1's K alone (rigid tyres) would.
    ms, h, k = plant.body.sprung_mass, plant.body.roll_lever, vehicle.suspension.roll_stiffness
    assert phi / a > 1.2 * ms * h / (k - ms * GRAVITY * h)
    assert abs(plant.body.roll_rate) < 1e-3


def test_steady_lateral_load_transfer(vehicle, steady_turn):
    plant = steady_turn(20.0, 60.0)
    body, b = plant.body, vehicle.body
    a = body.lat_accel
    ms = body.sprung_mass
    m_front, m_rear = _roll_moments(vehicle, a)
    front, rear = m_front / b.track_front, m_rear / b.track_rear
    loads = body.loads
    assert a > 4.0 and min(loads) > 0.0
    assert 0.5 * (loads[1] - loads[0]) == pytest.approx(front, rel=0.01)
    assert 0.5 * (loads[3] - loads[2]) == pytest.approx(rear, rel=0.01)
    # The geometric path is a real share (PAPER-NOTES: eq. 15 alone misses it).
    geometric = ms * a * b.roll_centre_height_front * b.cg_to_rear_axle / b.wheelbase
    assert geometric / b.track_front > 0.1 * front


def _straight(vehicle, settings, speed, torque, seconds):
    plant = Plant(vehicle, settings)
    plant.body.reset(speed)
    samples = []
    for _ in range(round(seconds / 0.01)):
        plant.apply_motor_commands((torque,) * 4, CommandState.ACTIVE)
        plant.step(0.01)
        samples.append((plant.time, plant.body.vx))
    return samples


def _reference_speed(vehicle, v0, torque, seconds):
    """RK4 on m_eff v' = 4T/R - f_r m g - c v|v| (an independent integrator)."""
    m, r = vehicle.body.mass, vehicle.tyre.effective_radius
    m_eff = m + 4 * vehicle.motor.wheel_spin_inertia / r**2
    c = 0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area

    def f(v):
        return (
            4 * torque / r - vehicle.tyre.rolling_resistance * m * GRAVITY - c * v * abs(v)
        ) / m_eff

    v, h = v0, 1e-3
    for _ in range(round(seconds / h)):
        k1 = f(v)
        k2 = f(v + h / 2 * k1)
        k3 = f(v + h / 2 * k2)
        k4 = f(v + h * k3)
        v += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return v


def test_constant_torque_follows_newton(vehicle, settings):
    torque = 300.0  # N m per wheel, well inside adhesion and motor limits
    samples = _straight(vehicle, settings, 10.0, torque, 8.0)
    t0, v0 = samples[199]  # after the motor lag and slip transients (2 s)
    t1, v1 = samples[-1]
    assert v1 == pytest.approx(_reference_speed(vehicle, v0, torque, t1 - t0), rel=2e-3)
    assert v1 - v0 > 3.0


def test_coast_down_matches_the_analytic_decay(vehicle, settings):
    samples = _straight(vehicle, settings, 30.0, 0.0, 30.0)
    m, r = vehicle.body.mass, vehicle.tyre.effective_radius
    m_eff = m + 4 * vehicle.motor.wheel_spin_inertia / r**2
    a = vehicle.tyre.rolling_resistance * m * GRAVITY
    c = 0.5 * vehicle.driveline.air_density * vehicle.driveline.drag_area
    t0, v0 = samples[99]
    for t, v in samples[100::300]:
        # v(t) = sqrt(a/c) tan(atan(v0 sqrt(c/a)) - sqrt(a c) (t - t0) / m_eff)
        reference = math.sqrt(a / c) * math.tan(
            math.atan(v0 * math.sqrt(c / a)) - math.sqrt(a * c) * (t - t0) / m_eff
        )
        assert v == pytest.approx(reference, rel=2e-3)
    assert samples[-1][1] < 0.8 * 30.0


def test_standstill_start_and_stop(vehicle, settings):
    plant = Plant(vehicle, settings)
    plant.set_driver_inputs(DriverInputs(accel_pedal=0.5))
    plant.step(5.0)
    assert plant.body.vx > 5.0
    plant.set_driver_inputs(DriverInputs(brake_pedal=1.0))
    plant.step(8.0)
    assert abs(plant.body.vx) < 0.05 and all(abs(w) < 0.5 for w in plant.body.omega)


def test_imu_reads_specific_force_in_body_axes(vehicle, settings):
    """IMU at the sprung CoG, body-fixed (sensors.py): in a steady turn it reads the lateral
    acceleration tilted by the body's roll plus gravity's share, g sin(phi)."""
    from dataclasses import replace

    from fwid.plant_emulator.driver import SpeedHolder
    from fwid.plant_emulator.settings import Mismatch

    plant = Plant(vehicle, replace(settings, mismatch=Mismatch(sensor_noise_scale=0.0)))
    plant.body.reset(20.0)
    holder = SpeedHolder(vehicle)
    for _ in range(800):
        accel, brake = holder.pedals(20.0, plant.body.vx, 0.01)
        plant.set_driver_inputs(DriverInputs(math.radians(40.0), 0.0, accel, brake))
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
    body = plant.body
    imu = plant.sensor_signals()["IMU"]
    roll = body.roll
    assert roll > 0.03  # a left turn rolls the body right side down
    expected = body.lat_accel * math.cos(roll) + GRAVITY * math.sin(roll)
    assert imu["LAT_ACCEL"] == pytest.approx(expected, rel=2e-3)
    assert imu["LAT_ACCEL"] > 1.05 * body.lat_accel  # gravity's share is real, ~5 %
    assert imu["ROLL_RATE"] == pytest.approx(0.0, abs=1e-3)
    assert imu["YAW_RATE"] == pytest.approx(body.yaw_rate, rel=1e-9)

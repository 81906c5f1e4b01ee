"""Supervisor (section 3.1, Fig. 3): references eq. (8)-(19) and the mode decision.

Reading of eq. (16): phi_d is the steady roll at the driver's desired lateral acceleration
vx * yaw_rate_d (eq. 9), phi_s the steady roll at the measured one; steady states have zero roll
rate, so phi_dot_d = phi_dot_s = 0 and the desired LTR is the steady LTR the driver asks for
(eq. 15 plus the geometric part), reduced by k1 |phi - phi_s| + k2 |phi_dot| and capped at
LTR_max. Eq. (17) inverts the same steady roll moment balance, geometric part included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.daemon.core.estimation.filters import LowPass
from fwid.daemon.core.tuning import SupervisorTuning
from fwid.daemon.core.vehicle_model import VehicleModel
from fwid.dbc.enums import ControlMode

_MIN_YAW_RATE = 0.02   # rad/s: below it eq. (18)'s a_y / |yaw rate| is not used
_MAX_REF_GAP = 0.1     # s: a previous yaw-rate reference older than this is not rate-limited from
_FRICTION_SHARE = 0.85  # eq. (13), (17): references ask at most this share of mu g laterally
TIME_TOLERANCE = 1e-9  # s: dwell, delay and window comparisons forgive tick times' rounding


def usable_lateral_accel(mu: float) -> float:
    """The lateral acceleration eq. (13) and (17) never exceed: 0.85 mu g."""
    return _FRICTION_SHARE * mu * GRAVITY


def desired_yaw_rate(vx: float, delta: float, wheelbase: float, understeer_quad: float,
                     mu: float) -> float:
    """Eq. (8)-(9): delta = L a_y / vx^2 + C a_y^2 solved for a_y >= 0, capped at mu g."""
    k = wheelbase / (vx * vx)
    ay_ref = (math.sqrt(k * k + 4.0 * understeer_quad * abs(delta)) - k) / (2.0 * understeer_quad)
    return math.copysign(min(ay_ref, mu * GRAVITY) / vx, delta)


def desired_speed_rate(accel_pedal: float, brake_pedal: float, vx: float,
                       vehicle: VehicleConfig) -> float:
    """Eq. (10) per unit time: (F_xd - F_air - M_RR / r) / m."""
    d = vehicle.driveline
    force = accel_pedal * d.max_drive_force - brake_pedal * d.max_brake_force
    drag = 0.5 * d.air_density * d.drag_area * vx * abs(vx)
    rolling = vehicle.tyre.rolling_resistance * vehicle.body.mass * GRAVITY * (
        1.0 if vx >= 0.0 else -1.0)
    return (force - drag - rolling) / vehicle.body.mass


def slip_weight(rear_slip: float, beta_act: float, beta_lim: float) -> float:
    """Eq. (12)."""
    b = abs(rear_slip)
    if b <= beta_act:
        return 0.0
    if b >= beta_lim:
        return 1.0
    return (b - beta_act) / (beta_lim - beta_act)


def stable_yaw_rate(ay: float, vx: float, driver_yaw_rate: float, k_gamma_s: float,
                    mu: float) -> float:
    """Eq. (13), never above the driver's own yaw rate (eq. 9) and in its direction.

    Beyond the paper: eq. (13) alone is k |a_y| / vx with the sign of delta, whatever the driver
    asks; with the handwheel back at zero (FMVSS 126 after COS: delta ~ 0, a_y still large) it
    asked the MPC to keep the car yawing in the direction of the handwheel's noise, and the car
    was held at 0.3 rad/s (yaw ratio 38 % at COS + 1 s, 10.5A). The stable yaw rate is the most
    the measured a_y supports, a bound on the driver's wish, not a second wish."""
    bound = k_gamma_s * min(abs(ay), usable_lateral_accel(mu)) / vx
    return math.copysign(min(bound, abs(driver_yaw_rate)), driver_yaw_rate)


def permitted_lateral_accel(ltr_desired: float, steady_roll: float, ay: float, mu: float,
                            model: VehicleModel) -> float:
    """Eq. (17) with the geometric part: the a_y whose steady roll moment gives LTR_d (the
    sprung mass m_s rolls, eq. 4; the geometric part acts on the whole mass)."""
    m, ms, h, t = model.params.mass, model.params.roll_mass, model.params.h, model.params.track
    value = (m * GRAVITY * t * ltr_desired - 2.0 * ms * GRAVITY * h * math.sin(steady_roll)) / (
        2.0 * (ms * h * math.cos(steady_roll) + m * model.params.geometric_height))
    return min(abs(value), abs(ay), usable_lateral_accel(mu))


def ramp(value: float, start: float, width: float) -> float:
    """0 up to ``start``, 1 from ``start + width``, linear between (a step at ``start`` when
    ``width`` is 0)."""
    if width <= 0.0:
        return 1.0 if value >= start else 0.0
    return min(1.0, max(0.0, (value - start) / width))


def intervention_share(threat: float, ltr_enter: float, ltr_full: float) -> float:
    """Share of the rollover references in force: 0 at the entry threshold, 1 from ltr_full."""
    return ramp(threat, ltr_enter, ltr_full - ltr_enter)


@dataclass(frozen=True)
class References:
    mode: ControlMode
    yaw_rate_ref: float        # rad/s
    speed_rate: float          # m/s^2, eq. (10) slope of the speed reference
    speed_cap: float           # m/s, eq. (14) or (18) cap (inf when none)
    ltr_desired: float         # eq. (16), nan outside rollover prevention
    ltr_max: float             # LTR_max in force (lower without suspension data)
    slip_weight: float         # k_beta, eq. (12)
    mode_since: float          # s, when the mode was entered

    speed_decel: float = math.inf   # m/s^2, the most the cap asks for over the horizon

    def speed_ref(self, vx: float, time_ahead: float) -> float:
        """The driver's eq. (10) ramp under the eq. (14) / (18) cap, the cap reached at no more
        than ``speed_decel`` from the present speed (the driver's own braking is not bounded)."""
        return self.speed_refs(vx, (time_ahead,))[0]

    def speed_refs(self, vx: float, times_ahead: tuple[float, ...]) -> tuple[float, ...]:
        """``speed_ref`` at each of ``times_ahead`` (the MPC's steps: one call a tick)."""
        rate, cap, decel = self.speed_rate, self.speed_cap, self.speed_decel
        return tuple([min(vx + rate * t, max(cap, vx - decel * t)) for t in times_ahead])


class ModeSelector:
    """Fig. 3 with hysteresis (separate entry/exit thresholds), a minimum dwell and a release
    delay: a mode of higher priority is entered at once; a mode is left for a lower one only
    min_dwell after its entry and once lower modes have been wanted without a break for
    release_delay.

    Beyond the paper (the release delay): leaving on a single tick's wish, the 70 km/h fishhook
    left ROLLOVER_PREVENTION for one tick at the steering reversal (the predicted LTR passes
    through zero on its way from +0.75 to -1.0) and re-entered with its eq. (18) lag and
    yaw-rate limit restarted."""

    def __init__(self, tuning: SupervisorTuning) -> None:
        self.tuning = tuning
        self.reset()

    def reset(self) -> None:
        self.mode = ControlMode.NORMAL
        self.since: float | None = None         # entry into the mode
        self.lower_since: float | None = None   # since when a lower mode is wanted

    @property
    def entered(self) -> float:
        """When the present mode was entered (s; the first update's time for the first)."""
        if self.since is None:
            raise ValueError("no mode entered before the first update")
        return self.since

    def update(self, time: float, ltr_predicted: float, rear_slip: float,
               ltr_margin: float) -> ControlMode:
        t = self.tuning
        if self.since is None:
            self.since = time
        ltr = abs(ltr_predicted)
        beta = abs(rear_slip)
        mode = self.mode
        if ltr >= t.ltr_enter - ltr_margin or (
                mode is ControlMode.ROLLOVER_PREVENTION and ltr > t.ltr_exit - ltr_margin):
            wanted = ControlMode.ROLLOVER_PREVENTION
        elif beta >= t.beta_act or (mode is ControlMode.LATERAL_STABILITY and beta > t.beta_exit):
            wanted = ControlMode.LATERAL_STABILITY
        else:
            wanted = ControlMode.NORMAL
        if wanted >= mode:
            self.lower_since = None
        elif self.lower_since is None:
            self.lower_since = time
        leave = (wanted < mode and self.lower_since is not None
                 and time - self.since >= t.min_dwell - TIME_TOLERANCE
                 and time - self.lower_since >= t.release_delay - TIME_TOLERANCE)
        if wanted > mode or leave:
            self.mode = wanted
            self.since = time
            self.lower_since = None
        return self.mode


class Supervisor:
    def __init__(self, vehicle: VehicleConfig, model: VehicleModel,
                 tuning: SupervisorTuning) -> None:
        self.vehicle = vehicle
        self.model = model
        self.tuning = tuning
        self.modes = ModeSelector(tuning)
        self.speed_lag = 0.0   # eq. (18) first-order lag state
        self.yaw_ref: float | None = None   # last yaw-rate reference (rollover rate limit)
        self.yaw_ref_time = 0.0
        self.blending = False   # the yaw-rate reference returning from rollover prevention
        self.ay_filter = LowPass(tuning.accel_filter_time)   # measured a_y in the references
        self.threat = 0.0   # highest predicted |LTR| since rollover prevention was entered

    def reset(self) -> None:
        """Forget the mode, the last yaw-rate reference and the a_y filter (the eq. 18 lag and
        the threat restart from zero at every entry into rollover prevention anyway)."""
        self.modes.reset()
        self.yaw_ref = None
        self.blending = False
        self.ay_filter.reset()

    def _rate_limited(self, yaw_ref: float, time: float, dt: float, rate: float) -> float:
        """``yaw_ref`` within ``rate`` (rad/s^2) of the previous reference (unless that is
        missing or older than _MAX_REF_GAP)."""
        previous = self.yaw_ref
        if previous is None or time - self.yaw_ref_time > _MAX_REF_GAP:
            return yaw_ref
        step = rate * dt
        return max(previous - step, min(previous + step, yaw_ref))

    def update(self, time: float, dt: float, vx: float, roll: float, roll_rate: float,
               yaw_rate: float, ay: float, delta: float, rear_slip: float, mu: float,
               accel_pedal: float, brake_pedal: float, ltr_predicted: float,
               suspension_valid: bool) -> References:
        t, model = self.tuning, self.model
        # Beyond the paper: eq. (13), (14), (16), (17) read the measured a_y low-passed; raw,
        # its noise reached the yaw reference through eq. (17)'s |a_y| bound (which binds on
        # most rollover ticks) and the MPC turned it into torque chatter.
        ay = self.ay_filter.update(ay, dt)
        margin = 0.0 if suspension_valid else t.ltr_margin_no_suspension
        ltr_max = t.ltr_max - margin
        previous = self.modes.mode
        mode = self.modes.update(time, ltr_predicted, rear_slip, margin)
        yaw_d = desired_yaw_rate(vx, delta, self.vehicle.body.wheelbase, t.understeer_quad, mu)
        speed_rate = desired_speed_rate(accel_pedal, brake_pedal, vx, self.vehicle)
        k_beta = slip_weight(rear_slip, t.beta_act, t.beta_lim)
        speed_cap = math.inf
        speed_decel = math.inf
        ltr_desired = math.nan
        if mode is ControlMode.ROLLOVER_PREVENTION:
            if previous is not ControlMode.ROLLOVER_PREVENTION:   # each entry starts afresh
                self.threat = 0.0
                self.speed_lag = 0.0
            self.threat = max(self.threat, abs(ltr_predicted))
            share = intervention_share(self.threat, t.ltr_enter - margin,
                                       t.ltr_full_intervention - margin)
            ay_driver = vx * yaw_d
            roll_d = model.steady_roll(ay_driver)
            roll_s = model.steady_roll(ay)
            # eq. (16): the driver's steady LTR less what the roll motion's departure from its
            # steady state costs, capped at LTR_max; the allowed LTR is LTR_max less the same
            roll_cost = t.k1 * abs(roll - roll_s) + t.k2 * abs(roll_rate)
            ltr_desired = max(0.0, min(abs(model.load_transfer_ratio(roll_d, 0.0, ay_driver))
                                       - roll_cost, ltr_max))
            ltr_allowed = max(0.0, ltr_max - roll_cost)
            # Eq. (17)'s measured bound: the a_y the car has, or the one its yaw rate gives at
            # this speed if larger and the car yaws the way the driver steers. The a_y alone
            # (below vx r while the yaw builds up) asked the car to yaw less than it did at
            # every onset and held FMVSS 126 5A's first lobe to a true LTR of 0.58.
            ay_now = max(abs(ay), math.copysign(1.0, delta) * vx * yaw_rate)
            ay_d = permitted_lateral_accel(ltr_desired, roll_s, ay_now, mu, model)   # eq. (17)
            # Eq. (18) with the a_y the allowed LTR permits, not the driver's wish: at each
            # zero crossing of the handwheel the wish (and LTR_d) is zero, and the target -vx
            # braked the car by 15-25 km/h of reference for no LTR; with the yaw rate near zero
            # no speed is too high (target 0: the cap stays at vx, it no longer jumps to none).
            ay_allowed = permitted_lateral_accel(ltr_allowed, roll_s, ay, mu, model)
            # Beyond the paper: the speed pull fades out as the present prediction falls to
            # ltr_exit, so leaving the mode ends no braking in a step.
            pull = share * ramp(abs(ltr_predicted), t.ltr_exit - margin,
                                t.rollover_speed_release)
            target = pull * (min(ay_allowed / abs(yaw_rate) - vx, 0.0)
                             if abs(yaw_rate) > _MIN_YAW_RATE else 0.0)
            self.speed_lag += dt / (t.tau + dt) * (target - self.speed_lag)          # eq. (18)
            speed_cap = vx + self.speed_lag
            # Beyond the paper: the horizon approaches the cap at no more than
            # rollover_speed_decel, in proportion to the share below rollover_speed_decel_share
            # (handed the cap at once, an entry with a share of 0.1 braked every motor at its
            # limit, and in the holds the speed fought the yaw rate for the inner motors).
            speed_decel = t.rollover_speed_decel * min(1.0, pull / t.rollover_speed_decel_share)
            # Beyond the paper: eq. (19) flips sign with the steering, faster than the car's
            # yaw rate, so through a reversal the MPC helped the car swing into the new turn and
            # built the roll rate of the overshoot. Rate-limited from the previous reference
            # (continuous through the mode entry), it holds the car back instead. Blended with
            # eq. (9) by the share of the intervention the threat calls for.
            rollover_yaw = math.copysign(ay_d / vx, delta)                            # eq. (19)
            rate = t.exit_yaw_ref_rate + share * (t.rollover_yaw_ref_rate - t.exit_yaw_ref_rate)
            yaw_ref = self._rate_limited(share * rollover_yaw + (1.0 - share) * yaw_d, time, dt,
                                         rate)
        else:
            if mode is ControlMode.LATERAL_STABILITY:
                yaw_s = stable_yaw_rate(ay, vx, yaw_d, t.k_gamma_s, mu)
                yaw_ref = (1.0 - k_beta) * yaw_d + k_beta * yaw_s                  # eq. (11)
                if abs(rear_slip) > t.beta_lim and abs(yaw_ref) > _MIN_YAW_RATE:   # eq. (14)
                    speed_cap = abs(ay / yaw_ref)
            else:
                yaw_ref = yaw_d
            # Leaving rollover prevention the reference returns to this mode's at
            # exit_yaw_ref_rate, not in one step (blended until it has caught up).
            if previous is ControlMode.ROLLOVER_PREVENTION:
                self.blending = True
            if self.blending:
                limited = self._rate_limited(yaw_ref, time, dt, t.exit_yaw_ref_rate)
                self.blending = limited != yaw_ref
                yaw_ref = limited
        self.yaw_ref, self.yaw_ref_time = yaw_ref, time
        return References(mode=mode, yaw_rate_ref=yaw_ref, speed_rate=speed_rate,
                          speed_cap=speed_cap, ltr_desired=ltr_desired, ltr_max=ltr_max,
                          slip_weight=k_beta, mode_since=self.modes.entered,
                          speed_decel=speed_decel)

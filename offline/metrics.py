"""A run's figures and its verdict by the test's own rule, from its bus traffic.

The same function reads a lockstep run and a real-time recording, so the two can be compared
figure by figure. The plant's own summary (full-resolution ground truth) supplies what the bus
carries only quantised or not at all: wheel-lift durations and heights, cones, path deviation.
FMVSS 126 is scored from the plant's 1 ms truth (``offline/fmvss126.py``), which only a lockstep
run has: the bus yaw rate clips at +/-100 deg/s.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from fwid.config.vehicle import VehicleConfig
from fwid.dbc.enums import ControlMode, ManoeuvrePhase, SystemState
from fwid.offline import fmvss126
from fwid.offline.fmvss126 import Fmvss126Score
from fwid.offline.trace import BusTrace
from fwid.offline.truth import TruthTrace

MODE_NAMES = tuple(mode.name for mode in ControlMode)   # CTRL_STATUS.CONTROL_MODE
STABLE_SIDESLIP_DEG = 10.0       # |beta| beyond this counts as a loss of stability (chosen)
FALSE_ALARM_LTR = 0.6            # issue 13: rollover mode in a run whose true |LTR| stays below
# A handwheel hold (the fishhook's and the sine with dwell's dwell, a step steer's plateau): the
# angle at least HOLD_MIN_ANGLE off centre and within HOLD_TOLERANCE of its value
# HOLD_LOOKBACK earlier (chosen: the bus angle is quantised to 0.1 deg).
HOLD_MIN_ANGLE = math.radians(5.0)
HOLD_TOLERANCE = math.radians(1.0)
HOLD_LOOKBACK = 0.1              # s
OSCILLATION_HZ = 2.0             # issue 13: no oscillation above this in the commanded torques
MIN_SEGMENT = 0.5                # s: shorter holds give no spectrum
MIN_HOLD_STEPS = 10              # tick pairs: a shorter hold is a passing moment of the handwheel


@dataclass(frozen=True)
class RunMetrics:
    max_true_ltr: float
    max_predicted_ltr: float
    two_wheel_lift_time: float       # s
    tip_up: bool                     # NHTSA: both wheels of one side >= 2 in (50.8 mm) up
    max_lift_height_mm: float        # the highest two-wheel lift, mm
    outcome: str                     # what physically happened (see ``outcome``)
    max_sideslip_deg: float
    max_rear_slip_deg: float
    yaw_rate_rms_error_dps: float    # measured vs reference, over the manoeuvre
    entry_speed_kph: float
    speed_loss_kph: float
    cones_struck: int
    max_path_deviation: float        # m
    peak_torque: float               # N m, any wheel
    rms_torque: float                # N m, all wheels
    mode_time: dict[str, float]      # s in each supervisor mode during the manoeuvre
    failsafe_time: float             # s in SYSTEM_STATE FAILSAFE during the manoeuvre
    verdict: str                     # "pass", "fail" or "n/a"
    rule: str                        # what the verdict checked
    fmvss126: Fmvss126Score | None = None    # sine with dwell scored from truth
    # The LTR prediction (CTRL_STATUS.LTR_PREDICTED at t) against the true LTR at t + its
    # look-ahead, over the manoeuvre (nan without a look-ahead or samples).
    ltr_prediction_rms_error: float = math.nan
    ltr_prediction_max_error: float = math.nan   # largest |predicted - happened|
    rollover_false_alarm: bool = False   # ROLLOVER_PREVENTION entered, true |LTR| <= 0.6
    # Torque smoothness in the handwheel holds (``torque_smoothness``), N m; nan without a hold.
    hold_torque_step_rms: float = math.nan      # RMS tick-to-tick change of the sent torques
    hold_torque_rms_above_2hz: float = math.nan  # RMS of their content above 2 Hz
    hold_torque_step_rms_worst: float = math.nan  # the first figure in the busiest single hold

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def _window(trace: BusTrace) -> tuple[float, float]:
    t = trace.time("RIG_TRUTH_EVENTS")
    phase = trace.signal("RIG_TRUTH_EVENTS", "MANOEUVRE_PHASE")
    running = t[phase == ManoeuvrePhase.RUN]
    if len(running) == 0:
        return float(t[0]), float(t[-1])
    return float(running[0]), float(running[-1])


def _in(times: np.ndarray, window: tuple[float, float]) -> np.ndarray:
    return (times >= window[0]) & (times <= window[1])


def outcome(summary: dict) -> str:
    """The run's physical events, worst first ('+'-joined), or 'stable'."""
    events = [name for name, happened in (
        ("rollover", summary["rolled_over"]),
        ("spin-out", summary["spun_out"]),
        ("tip-up", summary["tip_up"]),
        ("two-wheel lift", summary["two_wheel_lift"] and not summary["tip_up"]),
        (f"|beta| > {STABLE_SIDESLIP_DEG:g} deg",
         summary["max_abs_sideslip_deg"] > STABLE_SIDESLIP_DEG and not summary["spun_out"]),
    ) if happened]
    return "+".join(events) or "stable"


def ltr_prediction_errors(trace: BusTrace, window: tuple[float, float], lookahead: float
                          ) -> np.ndarray:
    """Predicted LTR at each status time t in the window minus the true LTR at t + lookahead
    (only where t + lookahead is still in the recording)."""
    status_t = trace.time("CTRL_STATUS")
    truth_t = trace.time("RIG_TRUTH_EVENTS")
    ahead = status_t + lookahead
    keep = _in(status_t, window) & (ahead <= truth_t[-1])
    predicted = trace.signal("CTRL_STATUS", "LTR_PREDICTED")[keep]
    happened = np.interp(ahead[keep], truth_t, trace.signal("RIG_TRUTH_EVENTS", "TRUE_LTR"))
    return predicted - happened


def hold_mask(trace: BusTrace, times: np.ndarray) -> np.ndarray:
    """True where the handwheel is held (see HOLD_MIN_ANGLE)."""
    angle = trace.at("STEERING", "STEER_WHEEL_ANGLE", times)
    earlier = trace.at("STEERING", "STEER_WHEEL_ANGLE", times - HOLD_LOOKBACK)
    return (np.abs(angle) >= HOLD_MIN_ANGLE) & (np.abs(angle - earlier) <= HOLD_TOLERANCE)


def torque_smoothness(times: np.ndarray, torques: np.ndarray, hold: np.ndarray
                      ) -> tuple[float, float, float]:
    """(RMS of the tick-to-tick change, RMS of the content above OSCILLATION_HZ, the largest
    RMS tick-to-tick change of any single hold) of the four commanded torques (``torques``: 4 x
    n at ``times``) over the holds, pooled over the wheels. The second is Parseval over each
    hold of at least MIN_SEGMENT with its linear trend removed (a slow ramp of the torque is not
    an oscillation); the third counts holds of at least MIN_HOLD_STEPS tick pairs (issue 13 asks
    the limit of every hold phase; pooled, a long calm hold hides a short busy one)."""
    pairs = hold[1:] & hold[:-1]
    all_steps = np.diff(torques, axis=1)
    steps = all_steps[:, pairs]
    step_rms = float(np.sqrt(np.mean(steps ** 2))) if steps.size else math.nan
    power, samples, worst_hold = 0.0, 0, math.nan
    edges = np.flatnonzero(np.diff(np.concatenate(([0], hold.astype(np.int8), [0]))))
    for start, end in zip(edges[::2], edges[1::2], strict=True):
        if end - 1 - start >= MIN_HOLD_STEPS:
            hold_rms = float(np.sqrt(np.mean(all_steps[:, start:end - 1] ** 2)))
            worst_hold = hold_rms if math.isnan(worst_hold) else max(worst_hold, hold_rms)
        t = times[start:end]
        if len(t) < 4 or t[-1] - t[0] < MIN_SEGMENT:
            continue
        dt = float(np.median(np.diff(t)))
        freqs = np.fft.rfftfreq(len(t), dt)
        for x in torques[:, start:end]:
            residual = x - np.polyval(np.polyfit(t, x, 1), t)
            spectrum = np.abs(np.fft.rfft(residual)) ** 2
            weight = np.full(len(freqs), 2.0)   # one-sided: DC and Nyquist once
            weight[0] = 1.0
            if len(t) % 2 == 0:
                weight[-1] = 1.0
            power += float(np.sum((weight * spectrum)[freqs > OSCILLATION_HZ])) / len(t)
            samples += len(t)
    high_rms = math.sqrt(power / samples) if samples else math.nan
    return step_rms, high_rms, worst_hold


def false_alarm(modes: np.ndarray, max_true_ltr: float) -> bool:
    """Issue 13's false alarm: ROLLOVER_PREVENTION entered (``modes``: CTRL_STATUS.CTRL_MODE
    over the manoeuvre) in a run whose true |LTR| never exceeds 0.6."""
    return bool(np.any(modes == ControlMode.ROLLOVER_PREVENTION)) and \
        max_true_ltr <= FALSE_ALARM_LTR


def compute_metrics(trace: BusTrace, summary: dict, vehicle: VehicleConfig, kind: str,
                    truth: TruthTrace | None = None,
                    ltr_lookahead: float | None = None) -> RunMetrics:
    """``ltr_lookahead``: the LTR prediction's look-ahead in s (n_predict x step), for its
    error; None leaves the error figures nan."""
    window = _window(trace)
    motion_t = trace.time("RIG_TRUTH_MOTION")
    vx = trace.signal("RIG_TRUTH_MOTION", "TRUE_VX")
    vy = trace.signal("RIG_TRUTH_MOTION", "TRUE_VY")
    yaw_rate = trace.at("IMU", "YAW_RATE", motion_t)
    rear_slip = np.degrees(np.arctan2(vy - vehicle.body.cg_to_rear_axle * yaw_rate,
                                      np.maximum(np.abs(vx), 1.0)))
    status_t = trace.time("CTRL_STATUS")
    in_run = _in(status_t, window)
    tracking = trace.at("IMU", "YAW_RATE", status_t) - trace.signal("CTRL_STATUS", "YAW_RATE_REF")
    status_period = float(np.median(np.diff(status_t))) if len(status_t) > 1 else 0.0
    modes = trace.signal("CTRL_STATUS", "CTRL_MODE")[in_run]
    states = trace.signal("CTRL_STATUS", "SYSTEM_STATE")[in_run]
    cmd_t = trace.time("MOTOR_TORQUE_CMD")
    in_window = _in(cmd_t, window)
    torques = np.stack([trace.signal("MOTOR_TORQUE_CMD", f"TORQUE_CMD_{w}")
                        for w in ("FL", "FR", "RL", "RR")])[:, in_window]
    step_rms, high_rms, worst_hold = torque_smoothness(cmd_t[in_window], torques,
                                                       hold_mask(trace, cmd_t[in_window]))
    vx_start, vx_end = np.interp(window, motion_t, vx)
    score = fmvss126.score(truth) if kind == "sine_with_dwell" and truth is not None else None
    verdict, rule = judge(kind, summary, score)
    errors = (ltr_prediction_errors(trace, window, ltr_lookahead) if ltr_lookahead is not None
              else np.empty(0))
    return RunMetrics(
        max_true_ltr=float(summary["max_abs_ltr"]),
        max_predicted_ltr=float(np.max(np.abs(trace.signal("CTRL_STATUS", "LTR_PREDICTED")
                                                [in_run]), initial=0.0)),
        two_wheel_lift_time=float(summary["two_wheel_lift_time"]),
        tip_up=bool(summary["tip_up"]),
        max_lift_height_mm=1000.0 * float(summary["max_lift_height"]),
        outcome=outcome(summary),
        max_sideslip_deg=float(summary["max_abs_sideslip_deg"]),
        max_rear_slip_deg=float(np.max(np.abs(rear_slip[_in(motion_t, window)]), initial=0.0)),
        yaw_rate_rms_error_dps=math.degrees(float(np.sqrt(np.mean(tracking[in_run] ** 2))))
        if in_run.any() else 0.0,
        entry_speed_kph=float(vx_start) * 3.6,
        speed_loss_kph=float(vx_start - vx_end) * 3.6,
        cones_struck=int(summary["cones_struck"]),
        max_path_deviation=float(summary["max_path_deviation"]),
        peak_torque=float(np.max(np.abs(torques), initial=0.0)),
        rms_torque=float(np.sqrt(np.mean(torques ** 2))) if torques.size else 0.0,
        mode_time={mode.name: float(np.count_nonzero(modes == mode)) * status_period
                   for mode in ControlMode},
        failsafe_time=float(np.count_nonzero(states == SystemState.FAILSAFE)) * status_period,
        verdict=verdict,
        rule=rule,
        fmvss126=score,
        ltr_prediction_rms_error=float(np.sqrt(np.mean(errors ** 2))) if errors.size
        else math.nan,
        ltr_prediction_max_error=float(np.max(np.abs(errors))) if errors.size else math.nan,
        rollover_false_alarm=false_alarm(modes, float(summary["max_abs_ltr"])),
        hold_torque_step_rms=step_rms,
        hold_torque_rms_above_2hz=high_rms,
        hold_torque_step_rms_worst=worst_hold,
    )


def judge(kind: str, summary: dict, score: Fmvss126Score | None = None) -> tuple[str, str]:
    """Pass/fail by the test's own rule."""
    if kind == "fishhook":
        # Stricter than NHTSA's tip-up (reported beside it): any two-wheel lift fails, and so
        # does a spin (a vehicle that spins out never tips up; without the sideslip check a spin
        # would pass, and pass/fail would not be monotone in speed).
        ok = not summary["two_wheel_lift"] and \
            summary["max_abs_sideslip_deg"] <= STABLE_SIDESLIP_DEG
        return ("pass" if ok else "fail"), \
            f"no two-wheel lift, |sideslip| <= {STABLE_SIDESLIP_DEG:g} deg (no spin-out)"
    if kind == "lane_change":
        stable = (summary["max_abs_sideslip_deg"] <= STABLE_SIDESLIP_DEG
                  and not summary["two_wheel_lift"] and not summary["aborted"])
        ok = stable and summary["cones_struck"] == 0
        return ("pass" if ok else "fail"), \
            f"no cone struck, |sideslip| <= {STABLE_SIDESLIP_DEG:g} deg, no two-wheel lift"
    if kind == "sine_with_dwell":
        if score is None:
            return "n/a", f"{fmvss126.RULE}: scored from the plant's 1 ms truth (lockstep only)"
        return score.verdict, fmvss126.RULE
    return "n/a", "no pass/fail rule"

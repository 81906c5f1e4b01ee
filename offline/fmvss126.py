"""FMVSS 126 (49 CFR 571.126) sine with dwell: the test series and each run's score.

Definitions, as the regulation gives them (S5.2, S7.9; /work/shared/REFERENCES.md):

- BOS, beginning of steer: the first time the handwheel angle reaches 5 deg in the initial
  steering direction.
- COS, completion of steer: the handwheel's return to zero after the dwell.
- Lateral stability: yaw rate at COS + 1.0 s at most 35 %, at COS + 1.75 s at most 20 % of the
  first local peak of yaw rate produced by the steering reversal (the peak in the second lobe's
  direction after the handwheel changes sign), signed.
- Responsiveness: the lateral displacement of the CoG from its initial straight path, in the
  initial steering direction, at BOS + 1.07 s, at least 1.83 m (GVWR up to 3500 kg), required
  only for runs of 5A and above.
- The series: A = the handwheel angle giving 0.3 g in the slowly increasing steer at 80 km/h;
  runs from 1.5A in steps of 0.5A up to the greater of 6.5A and 270 deg, the final run at most
  300 deg; both initial directions; entry 80 km/h, coasting; the vehicle passes only if every
  run passes.

Data, chosen where the regulation describes a measured vehicle: the scoring reads the plant's
1 ms truth (``offline/truth.py``), not the bus (the bus yaw rate clips at +/-100 deg/s). The
handwheel angle is the applied angle itself, which has no sensor offset, so it is not zeroed.
The yaw rate gets the regulation's 6 Hz, 12-pole phaseless Butterworth (6th order forward and
backward; recalled, not in REFERENCES.md), which also keeps a control ripple from passing for
a peak. The displacement is the CoG's true position across the path it drove in the 0.1 s before
BOS (the regulation double-integrates the lateral acceleration to approximate the same figure).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.signal import butter, sosfiltfilt

from fwid.offline.truth import TruthTrace

BOS_ANGLE = math.radians(5.0)
YAW_RATIO_LIMITS = ((1.0, 0.35), (1.75, 0.20))    # (s after COS, largest ratio allowed)
DISPLACEMENT_TIME = 1.07                          # s after BOS
DISPLACEMENT_MIN = 1.83                           # m, GVWR <= 3500 kg
DISPLACEMENT_FROM_FACTOR = 5.0                    # runs of 5A and above
FILTER_CUTOFF = 6.0                               # Hz
PATH_WINDOW = 0.1                                 # s before BOS: the initial straight path
PEAK_FLOOR = math.radians(1.0)    # rad/s: a smaller "peak" is no response (chosen; the runs'
                                  # reversal peaks are 15-60 deg/s)
SERIES_FIRST, SERIES_STEP, SERIES_LAST = 1.5, 0.5, 6.5     # x A
SERIES_LEAST_FINAL = math.radians(270.0)
SERIES_CAP = math.radians(300.0)
FACTOR_TOLERANCE = 1e-6


def series_factors(reference_angle: float) -> list[float]:
    """Amplitude factors (x A) of the series: 1.5A, 2A, ... below the final run, then the final
    run at the greater of 6.5A and 270 deg, at most 300 deg."""
    final = min(max(SERIES_LAST * reference_angle, SERIES_LEAST_FINAL), SERIES_CAP)
    factors = []
    k = 0
    while (SERIES_FIRST + SERIES_STEP * k) * reference_angle < final * (1.0 - FACTOR_TOLERANCE):
        factors.append(SERIES_FIRST + SERIES_STEP * k)
        k += 1
    return [*factors, final / reference_angle]


@dataclass(frozen=True)
class SteerEvents:
    direction: float     # +1 left first, -1 right first
    bos: float           # s
    reversal: float      # s, the handwheel changes sign
    cos: float           # s


@dataclass(frozen=True)
class Fmvss126Score:
    amplitude_deg: float
    factor: float                    # amplitude / A
    direction: str                   # initial steer: "left" / "right"
    bos: float                       # s
    cos: float                       # s
    peak_time: float                 # s, first local yaw-rate peak after the reversal
    peak_yaw_rate_dps: float         # in the second lobe's direction
    ratio_1s: float                  # yaw rate at COS + 1.0 s / peak, signed
    ratio_175s: float                # at COS + 1.75 s
    displacement: float              # m at BOS + 1.07 s, + = initial steer direction
    displacement_required: bool      # run of 5A and above
    verdict: str                     # "pass" / "fail"
    failures: str                    # what failed, "" when it passed

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def _crossing(time: np.ndarray, value: np.ndarray, level: float, start: int) -> tuple[int, float]:
    """First index ``i >= start`` with ``value[i] >= level`` and the time it was reached,
    linearly interpolated from the sample before."""
    above = np.flatnonzero(value[start:] >= level)
    if len(above) == 0:
        raise ValueError(f"the handwheel never reaches {math.degrees(level):g} deg")
    i = start + int(above[0])
    if i == 0 or value[i - 1] >= level:
        return i, float(time[i])
    share = (level - value[i - 1]) / (value[i] - value[i - 1])
    return i, float(time[i - 1] + share * (time[i] - time[i - 1]))


def steer_events(time: np.ndarray, handwheel: np.ndarray) -> SteerEvents:
    """BOS, the reversal and COS of a sine-with-dwell handwheel trace."""
    moved = np.flatnonzero(np.abs(handwheel) >= BOS_ANGLE)
    if len(moved) == 0:
        raise ValueError("the handwheel never reaches 5 deg")
    direction = float(np.sign(handwheel[moved[0]]))
    signed = direction * handwheel
    i_bos, bos = _crossing(time, signed, BOS_ANGLE, 0)
    i_rev, reversal = _crossing(time, -signed, np.nextafter(0.0, 1.0), i_bos)
    # The handwheel back at zero after the second lobe and its dwell: the return is the first
    # sample that is no longer on the second lobe's side.
    _, cos = _crossing(time, signed, 0.0, i_rev)
    return SteerEvents(direction, bos, reversal, cos)


def filtered_yaw_rate(time: np.ndarray, yaw_rate: np.ndarray) -> np.ndarray:
    rate = 1.0 / float(np.median(np.diff(time)))
    sos = butter(6, FILTER_CUTOFF, fs=rate, output="sos")
    return sosfiltfilt(sos, yaw_rate)


def reversal_peak(time: np.ndarray, yaw_rate: np.ndarray, events: SteerEvents
                  ) -> tuple[float, float] | None:
    """(time, value) of the first local peak of yaw rate after the handwheel reversal, in the
    second lobe's direction (above ``PEAK_FLOOR``); a plateau counts at its last sample.
    None: no peak."""
    second = -events.direction * yaw_rate
    for i in range(max(int(np.searchsorted(time, events.reversal)), 1), len(second) - 1):
        if second[i] > PEAK_FLOOR and second[i] >= second[i - 1] and second[i] > second[i + 1]:
            return float(time[i]), float(second[i])
    return None


def lateral_displacement(truth: TruthTrace, events: SteerEvents) -> float:
    """CoG displacement across the initial straight path at BOS + 1.07 s, + = initial steer."""
    t = truth.time
    x0, y0 = np.interp(events.bos, t, truth.x), np.interp(events.bos, t, truth.y)
    xb, yb = (np.interp(events.bos - PATH_WINDOW, t, truth.x),
              np.interp(events.bos - PATH_WINDOW, t, truth.y))
    heading = math.atan2(y0 - yb, x0 - xb)
    check = events.bos + DISPLACEMENT_TIME
    dx, dy = np.interp(check, t, truth.x) - x0, np.interp(check, t, truth.y) - y0
    return events.direction * float(dy * math.cos(heading) - dx * math.sin(heading))


def score(truth: TruthTrace) -> Fmvss126Score:
    """One run of the series, scored by S5.2."""
    if truth.reference_angle is None or truth.reference_angle <= 0.0:
        raise ValueError("FMVSS 126 scoring needs the run's 0.3 g angle A")
    events = steer_events(truth.time, truth.handwheel)
    if truth.time[-1] < events.cos + YAW_RATIO_LIMITS[-1][0]:
        raise ValueError(f"the trace ends {truth.time[-1]:.2f} s, before COS + 1.75 s")
    yaw = filtered_yaw_rate(truth.time, truth.yaw_rate)
    found = reversal_peak(truth.time, yaw, events)
    peak_time, peak = found if found is not None else (math.nan, math.nan)
    ratios = [-events.direction * float(np.interp(events.cos + dt, truth.time, yaw)) / peak
              for dt, _ in YAW_RATIO_LIMITS]
    factor = truth.amplitude / truth.reference_angle
    required = factor >= DISPLACEMENT_FROM_FACTOR - FACTOR_TOLERANCE
    displacement = lateral_displacement(truth, events)
    failures = [f"yaw ratio {100 * r:.1f} % > {100 * limit:g} % at COS + {dt:g} s"
                for r, (dt, limit) in zip(ratios, YAW_RATIO_LIMITS, strict=True) if r > limit]
    if found is None:
        failures.append("no yaw-rate peak after the steering reversal")
    if required and displacement < DISPLACEMENT_MIN:
        failures.append(f"displacement {displacement:.2f} m < {DISPLACEMENT_MIN:g} m")
    return Fmvss126Score(
        amplitude_deg=math.degrees(truth.amplitude), factor=factor,
        direction="left" if events.direction > 0 else "right", bos=events.bos, cos=events.cos,
        peak_time=peak_time, peak_yaw_rate_dps=math.degrees(peak), ratio_1s=ratios[0],
        ratio_175s=ratios[1], displacement=displacement, displacement_required=required,
        verdict="fail" if failures else "pass", failures="; ".join(failures))


RULE = ("FMVSS 126 S5.2: yaw rate <= 35 % / 20 % of the first reversal peak at COS + 1.0 / "
        "1.75 s; displacement >= 1.83 m at BOS + 1.07 s for runs of 5A and above")

"""``fwid-offline trace``: a run tick by tick, what the controller saw and what it did.

One row per CTRL_STATUS frame (one per control tick) in a time window: the handwheel and the
predicted LTR the controller worked from, its mode, the torques it commanded, and the plant's
true LTR now and one look-ahead later (what the prediction should have said). Every column is
the newest frame at or before the tick (a zero-order hold: what a receiver has at that moment),
decoded from the bus through the DBC contract, as a logger on the rig would have it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fwid.daemon.core.measurements import WHEELS
from fwid.dbc.enums import ControlMode
from fwid.offline.trace import BusTrace

TORQUE_SIGNALS = tuple(f"TORQUE_CMD_{wheel}" for wheel in WHEELS)


@dataclass(frozen=True)
class TickRow:
    time: float                  # s since the first frame of the run
    handwheel_deg: float         # STEERING.STEER_WHEEL_ANGLE
    mode: str                    # CTRL_STATUS.CTRL_MODE
    ltr_predicted: float         # CTRL_STATUS.LTR_PREDICTED
    ltr_true: float              # RIG_TRUTH_EVENTS.TRUE_LTR at the tick
    ltr_true_ahead: float        # the same one look-ahead later (nan past the recording's end)
    torques: tuple[float, float, float, float]   # N m, MOTOR_TORQUE_CMD FL FR RL RR


def tick_rows(trace: BusTrace, start: float, end: float, lookahead: float) -> list[TickRow]:
    """The ticks with ``start <= t <= end``; ``lookahead`` (s) is the prediction's horizon."""
    if end < start:
        raise ValueError(f"trace window: end {end:g} s is before start {start:g} s")
    status_t = trace.time("CTRL_STATUS")
    in_window = (status_t >= start) & (status_t <= end)
    times = status_t[in_window]
    truth_end = trace.time("RIG_TRUTH_EVENTS")[-1]
    ahead = times + lookahead
    true_ahead = np.where(ahead <= truth_end,
                          trace.held("RIG_TRUTH_EVENTS", "TRUE_LTR", ahead), math.nan)
    columns = (
        np.degrees(trace.held("STEERING", "STEER_WHEEL_ANGLE", times)),
        trace.signal("CTRL_STATUS", "CTRL_MODE")[in_window],      # the tick's own frame
        trace.signal("CTRL_STATUS", "LTR_PREDICTED")[in_window],
        trace.held("RIG_TRUTH_EVENTS", "TRUE_LTR", times),
        true_ahead,
        *(trace.held("MOTOR_TORQUE_CMD", s, times) for s in TORQUE_SIGNALS),
    )
    return [TickRow(float(t), float(hw), ControlMode(int(mode)).name, float(pred),
                    float(now), float(later), (float(fl), float(fr), float(rl), float(rr)))
            for t, hw, mode, pred, now, later, fl, fr, rl, rr in zip(times, *columns,
                                                                      strict=True)]


HEADER = ("time_s", "handwheel_deg", "mode", "ltr_predicted", "ltr_true", "ltr_true_ahead",
          "torque_fl_nm", "torque_fr_nm", "torque_rl_nm", "torque_rr_nm")


def _cells(row: TickRow) -> tuple[str, ...]:
    return (f"{row.time:.3f}", f"{row.handwheel_deg:.1f}", row.mode, f"{row.ltr_predicted:.3f}",
            f"{row.ltr_true:.3f}", f"{row.ltr_true_ahead:.3f}",
            *(f"{torque:.0f}" for torque in row.torques))


def format_rows(rows: list[TickRow]) -> str:
    """A fixed-width table, one line per tick."""
    widths = [max(len(h), 8) for h in HEADER]
    widths[2] = max(len(m.name) for m in ControlMode)
    lines = ["  ".join(h.rjust(w) for h, w in zip(HEADER, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(_cells(r), widths, strict=True))
              for r in rows]
    return "\n".join(lines)


def write_rows(rows: list[TickRow], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(HEADER)
        writer.writerows(_cells(r) for r in rows)

"""The torque rate the controller plans with and sends at, tick by tick (beyond the paper).

Eq. (26) bounds each force increment by one rate. At one fixed rate (``mpc.torque_rate_max``,
100 N m per tick) the MPC's re-plan of every tick reached the motors in full while the driver
held the handwheel: noise of the suspension and the gyro through the loads and the references,
and swings of 800-1400 N m from counter-yaw to pro-yaw where rollover prevention was left
inside a hold (RMS tick-to-tick change 29 N m per tick in the dry fishhook's holds, 80 in the
sine with dwell's). The rate now follows what calls for fast torque:

- the driver's handwheel rate: ``hold_torque_rate`` with the handwheel still, rising linearly
  to ``torque_rate_max`` at ``full_rate_steering_rate_deg``;
- a rollover threat: ``torque_rate_max`` for ``full_rate_after_entry`` after each entry into
  ROLLOVER_PREVENTION (at the entry the references jump, and the torques of the ramp may have
  to cross from one limit to the other: 2000 N m, 0.2 s at the full rate);
- a sliding rear axle: in LATERAL_STABILITY, eq. (12)'s weight k_beta (0 at beta_act, 1 at
  beta_lim), the share of eq. (13)'s stable yaw rate in the reference (eq. 11), raises the rate
  the same way, so a car that starts to slide in a steady corner gets the full rate. (In
  ROLLOVER_PREVENTION the references do not use k_beta; with it there, the inner wheels'
  torques followed their vanishing loads at up to 60 N m per tick in the dwell of the sine
  with dwell from 7A on, with the same true LTR and sideslip as without.)

Leaving a mode, or in a steady corner, the torques move at the hold rate. The controller sends
no faster than the rate it planned with; the daemon's safety limiter (``safety.max_torque_rate``)
stays the bound on both.
"""

from __future__ import annotations

import math

from fwid.daemon.core.supervisor import TIME_TOLERANCE
from fwid.daemon.core.tuning import MpcTuning
from fwid.dbc.enums import ControlMode


def torque_rate(tuning: MpcTuning, time: float, steering_wheel_rate: float,
                mode: ControlMode, mode_since: float, slip_weight: float) -> float:
    """N m/s per wheel this tick; ``steering_wheel_rate`` in rad/s, ``mode_since`` the time
    the supervisor entered ``mode`` (its ModeSelector's)."""
    t = tuning
    if (mode is ControlMode.ROLLOVER_PREVENTION
            and time - mode_since < t.full_rate_after_entry - TIME_TOLERANCE):
        share = 1.0
    else:
        steering = abs(math.degrees(steering_wheel_rate)) / t.full_rate_steering_rate_deg
        sliding = slip_weight if mode is ControlMode.LATERAL_STABILITY else 0.0
        share = min(1.0, max(steering, sliding))
    return t.hold_torque_rate + share * (t.torque_rate_max - t.hold_torque_rate)

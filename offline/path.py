"""The vehicle's x/y path from a trace (the plant does not put its position on the bus).

Heading is the integrated IMU yaw rate, velocity the rig's TRUE_VX/TRUE_VY rotated by it,
integrated with the trapezoid rule.
The sensor's noise and bias and the quantisation make this an approximation of the plant's own
path: good to a few centimetres over a lane change (tests/offline compare it with the plant's
path deviation).
"""

from __future__ import annotations

import numpy as np

from fwid.dbc.enums import ManoeuvrePhase
from fwid.offline.trace import BusTrace


def vehicle_path(trace: BusTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Trace time, x and y (m, start at the origin heading along +x) at RIG_TRUTH_MOTION."""
    t = trace.time("RIG_TRUTH_MOTION")
    vx = trace.signal("RIG_TRUTH_MOTION", "TRUE_VX")
    vy = trace.signal("RIG_TRUTH_MOTION", "TRUE_VY")
    imu_t = trace.time("IMU")
    yaw_rate = trace.signal("IMU", "YAW_RATE")
    heading = np.concatenate(([0.0], np.cumsum(np.diff(imu_t) * 0.5
                                              * (yaw_rate[1:] + yaw_rate[:-1]))))
    psi = np.interp(t, imu_t, heading)
    dx = vx * np.cos(psi) - vy * np.sin(psi)
    dy = vx * np.sin(psi) + vy * np.cos(psi)
    dt = np.diff(t)
    x = np.concatenate(([0.0], np.cumsum(dt * 0.5 * (dx[1:] + dx[:-1]))))
    y = np.concatenate(([0.0], np.cumsum(dt * 0.5 * (dy[1:] + dy[:-1]))))
    return t, x, y


def course_path(trace: BusTrace) -> tuple[np.ndarray, np.ndarray]:
    """x/y in the course frame: x = 0 where the manoeuvre's RUN phase starts (the entry gate
    for lane changes)."""
    t, x, y = vehicle_path(trace)
    events_t = trace.time("RIG_TRUTH_EVENTS")
    phase = trace.signal("RIG_TRUTH_EVENTS", "MANOEUVRE_PHASE")
    running = events_t[phase == ManoeuvrePhase.RUN]
    start = float(np.interp(running[0], t, x)) if len(running) else 0.0
    return x - start, y

"""Passive and controlled runs overlaid, as the paper's Fig. 4 shows them (PNG)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fwid.offline.figures import plt, save_figure
from fwid.offline.metrics import MODE_NAMES
from fwid.offline.trace import BusTrace

STYLES = {"passive": {"color": "tab:gray"}, "active": {"color": "tab:blue"}}


def plot_comparison(traces: dict[str, BusTrace], title: str, path: Path) -> Path:
    """One figure: yaw rate and its reference, true and predicted LTR, roll, speed and its
    reference, sideslip, wheel torques, supervisor mode; one line per run (label -> trace)."""
    fig, axes = plt.subplots(4, 2, figsize=(13, 12), sharex=True)
    ax = dict(zip(("yaw", "ltr", "roll", "speed", "beta", "torque", "mode", "steer"),
                  axes.flat, strict=True))
    for label, trace in traces.items():
        style = STYLES.get(label, {})
        imu_t, st_t = trace.time("IMU"), trace.time("CTRL_STATUS")
        motion_t, events_t = trace.time("RIG_TRUTH_MOTION"), trace.time("RIG_TRUTH_EVENTS")
        ax["yaw"].plot(imu_t, np.degrees(trace.signal("IMU", "YAW_RATE")), label=label, **style)
        ax["yaw"].plot(st_t, np.degrees(trace.signal("CTRL_STATUS", "YAW_RATE_REF")), "--",
                       label=f"{label} reference", **style)
        ax["ltr"].plot(events_t, trace.signal("RIG_TRUTH_EVENTS", "TRUE_LTR"),
                       label=f"{label} true", **style)
        ax["ltr"].plot(st_t, trace.signal("CTRL_STATUS", "LTR_PREDICTED"), ":",
                       label=f"{label} predicted", **style)
        ax["roll"].plot(motion_t, np.degrees(trace.signal("RIG_TRUTH_MOTION", "TRUE_ROLL")),
                        label=label, **style)
        ax["speed"].plot(motion_t, 3.6 * trace.signal("RIG_TRUTH_MOTION", "TRUE_VX"),
                         label=label, **style)
        ax["speed"].plot(st_t, 3.6 * trace.signal("CTRL_STATUS", "SPEED_REF"), "--",
                         label=f"{label} reference", **style)
        ax["beta"].plot(motion_t, np.degrees(trace.signal("RIG_TRUTH_MOTION", "TRUE_SIDESLIP")),
                        label=label, **style)
        ax["mode"].step(st_t, trace.signal("CTRL_STATUS", "CTRL_MODE"), where="post",
                        label=label, **style)
        ax["steer"].plot(trace.time("STEERING"),
                         np.degrees(trace.signal("STEERING", "STEER_WHEEL_ANGLE")),
                         label=label, **style)
    controlled = traces.get("active") or next(iter(traces.values()))
    cmd_t = controlled.time("MOTOR_TORQUE_CMD")
    for wheel, line in zip(("FL", "FR", "RL", "RR"), ("-", "--", "-.", ":"), strict=True):
        ax["torque"].plot(cmd_t, controlled.signal("MOTOR_TORQUE_CMD", f"TORQUE_CMD_{wheel}"),
                          line, label=wheel)
    for key, ylabel in (("yaw", "yaw rate (deg/s)"), ("ltr", "load transfer ratio (-)"),
                        ("roll", "roll angle (deg)"), ("speed", "speed (km/h)"),
                        ("beta", "sideslip (deg)"), ("torque", "wheel torque cmd (N m)"),
                        ("mode", "supervisor mode"), ("steer", "handwheel angle (deg)")):
        ax[key].set_ylabel(ylabel)
        ax[key].grid(True, alpha=0.3)
        ax[key].legend(fontsize=7, loc="best")
    ax["torque"].set_title("controlled run: motor torque commands", fontsize=9)
    ax["ltr"].axhline(1.0, color="tab:red", lw=0.8)
    ax["ltr"].axhline(-1.0, color="tab:red", lw=0.8)
    ax["mode"].set_yticks(range(len(MODE_NAMES)), [m.replace("_", "\n") for m in MODE_NAMES],
                          fontsize=7)
    for a in axes[-1]:
        a.set_xlabel("time (s)")
    fig.suptitle(title)
    return save_figure(fig, path)


def plot_path(traces: dict[str, BusTrace], manoeuvre: str, speed_kph: float, direction: str,
              summaries: dict[str, dict], title: str, path: Path) -> Path:
    """Lane changes: each run's path (derived from the trace, offline/path.py) over the course's
    lanes and cones, and its lateral deviation from the driver's reference path."""
    from fwid.config.vehicle import load_vehicle
    from fwid.offline.path import course_path
    from fwid.plant_emulator.courses import COURSES
    from fwid.plant_emulator.manoeuvres import load_manoeuvre

    spec = load_manoeuvre(manoeuvre, entry_speed_kph=speed_kph, direction=direction).spec
    course = COURSES[spec.course](load_vehicle().body.width, 1.0 if direction == "left" else -1.0)
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(13, 7.5), sharex=True,
                                      gridspec_kw={"height_ratios": (2, 1)})
    xs = np.linspace(-10.0, course.end + 10.0, 600)
    ref = np.array([course.reference_y(x) for x in xs])
    top.plot(xs, ref, color="tab:green", lw=0.8, ls="--", label="driver reference path")
    cx, cy = zip(*course.cones, strict=True)
    top.plot(cx, cy, "^", color="tab:orange", ms=5, ls="none", label="cones")
    for lane in course.lanes:
        for edge in (-0.5, 0.5):
            y = course.side * (lane.centre + edge * lane.width)
            top.plot((lane.start, lane.end), (y, y), color="tab:orange", lw=0.6)
    for label, trace in traces.items():
        style = STYLES.get(label, {})
        x, y = course_path(trace)
        cones = summaries.get(label, {}).get("cones_struck", "?")
        name = "controlled" if label == "active" else label
        top.plot(x, y, label=f"{name} CoG path ({cones} cones struck)", **style)
        bottom.plot(x, y - np.interp(x, xs, ref), label=name, **style)
    top.set_ylabel("lateral position y (m)")
    top.set_xlim(-10.0, course.end + 10.0)
    bottom.set_ylabel("deviation from reference (m)")
    bottom.set_xlabel("distance along the course x (m), 0 = entry gate")
    for a in (top, bottom):
        a.grid(True, alpha=0.3)
        a.legend(fontsize=8, loc="best")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)

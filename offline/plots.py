"""Passive and controlled runs overlaid, as the paper's Fig. 4 shows them (PNG)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from offline.metrics import MODE_NAMES
from offline.trace import BusTrace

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
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

"""Benchmark: the daemon's loop over vcan0 with the plant as a separate process.

Run inside a vcan0 (``scripts/with-vcan -- .venv/bin/python bench/bench_daemon_loop.py``).
For each configuration (100 Hz fixed, 100 Hz sensor-synced, 500 Hz fixed) it records the bus
with candump for ``--seconds`` and prints, from the kernel timestamps of the recording:
command send time after the tick's deadline (lateness plus compute), sensor-to-command latency
(from the newest WHEEL_SPEEDS frame and the newest DRIVER frame before each command),
overruns (CTRL_DIAG.OVERRUN_TOTAL), and the CPU share of the daemon, the plant and candump
(inside user-mode Linux: of the guest's one CPU, the HIL rig's budget).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from fwid.config.vehicle import CONFIG_DIR
from fwid.offline.trace import BusTrace
from fwid.rig.processes import Rig, read_candump_log, require_interface, wait_for_line

CONFIGURATIONS = (("100 Hz fixed", 100.0, "fixed"), ("100 Hz sensor_sync", 100.0, "sensor_sync"),
                  ("500 Hz fixed", 500.0, "fixed"))


def slug(rate: float, schedule: str) -> str:
    return f"{rate:g}hz-{schedule}"


def cpu_seconds(pid: int) -> float:
    """CPU time of ``pid`` from the scheduler's own clock (/proc/PID/schedstat, ns): exact at
    each context switch, where /proc/PID/stat samples at the kernel tick (HZ=100 in the UML
    guest, in phase with a 100 Hz loop)."""
    return int(Path(f"/proc/{pid}/schedstat").read_text().split()[0]) * 1e-9


def percentiles(values: np.ndarray) -> str:
    if len(values) == 0:
        return "n/a"
    p50, p99 = np.percentile(values, [50, 99])
    return f"p50 {1e3 * p50:6.2f}  p99 {1e3 * p99:6.2f}  max {1e3 * values.max():6.2f} ms"


def latency(command_t: np.ndarray, sensor_t: np.ndarray) -> np.ndarray:
    index = np.searchsorted(sensor_t, command_t) - 1
    valid = index >= 0
    return command_t[valid] - sensor_t[index[valid]]


def cruise(workdir: Path, run_time: float) -> Path:
    """The straight line at constant speed, run for ``run_time`` s (the file's own 60 s would
    end the plant's traffic in the middle of a longer measurement)."""
    manoeuvre = yaml.safe_load((CONFIG_DIR / "manoeuvres" / "straight_line.yaml").read_text())
    manoeuvre["run_time"] = run_time
    path = workdir / "straight_line.yaml"
    path.write_text(yaml.safe_dump(manoeuvre))
    return path


def run(channel: str, workdir: Path, rate: float, schedule: str, seconds: float) -> dict:
    settings = yaml.safe_load((CONFIG_DIR / "daemon.yaml").read_text())
    settings["loop"].update(rate_hz=rate, schedule=schedule)
    config = workdir / "daemon.yaml"
    config.write_text(yaml.safe_dump(settings))
    rig = Rig(channel, workdir)
    recorder = rig.candump(workdir / "bus.log")
    try:
        daemon = rig.daemon("--config", str(config))
        if not wait_for_line(daemon, f"bus {channel} open", 60):
            raise RuntimeError(daemon.output())
        plant = rig.plant("--manoeuvre", str(cruise(workdir, seconds + 30.0)),
                          "--duration", str(seconds + 30))
        if not wait_for_line(daemon, "inputs valid", 60):
            raise RuntimeError(daemon.output())
        pids = {"daemon": daemon.popen.pid, "plant": plant.popen.pid,
                "candump": recorder.popen.pid}
        cpu_start = {name: cpu_seconds(pid) for name, pid in pids.items()}
        wall_start = time.monotonic()
        time.sleep(seconds)
        wall = time.monotonic() - wall_start
        cpu = {name: (cpu_seconds(pid) - cpu_start[name]) / wall for name, pid in pids.items()}
        daemon.stop()
    finally:
        rig.stop_all()
    trace = BusTrace(read_candump_log(recorder.log_path))
    cmd_t = trace.time("MOTOR_TORQUE_CMD")
    end = cmd_t[-1] - 0.5
    start = end - seconds + 0.5
    cmd = cmd_t[(cmd_t >= start) & (cmd_t <= end)]
    period = 1.0 / rate
    phase = np.mod(cmd - cmd[0], period)
    grid = np.median(phase)       # the deadline grid's phase in the recording
    send_after_deadline = np.mod(phase - grid + 0.1 * period, period) - 0.1 * period
    diag_t = trace.time("CTRL_DIAG")
    in_run = (diag_t >= start) & (diag_t <= end)
    overruns = np.ptp(trace.signal("CTRL_DIAG", "OVERRUN_TOTAL")[in_run])
    return {
        "ticks": len(cmd), "expected": (end - start) / period, "overruns": overruns,
        "send": send_after_deadline - send_after_deadline.min(),
        "from_wheel_speeds": latency(cmd, trace.time("WHEEL_SPEEDS")),
        "from_driver": latency(cmd, trace.time("DRIVER")),
        "diag_lateness": trace.signal("CTRL_DIAG", "TICK_LATENESS_MAX")[in_run],
        "diag_tick_time": trace.signal("CTRL_DIAG", "TICK_TIME_MAX")[in_run],
        "cpu": cpu,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--only", action="append",
                        choices=[slug(rate, schedule) for _, rate, schedule in CONFIGURATIONS],
                        help="run only this configuration (repeatable; default: all)")
    args = parser.parse_args()
    require_interface(args.channel)
    print(f"daemon loop over {args.channel}, {args.seconds:g} s per configuration "
          "(command: scripts/with-vcan -- .venv/bin/python bench/bench_daemon_loop.py)")
    for label, rate, schedule in CONFIGURATIONS:
        if args.only and slug(rate, schedule) not in args.only:
            continue
        print(f"... {label}", file=sys.stderr, flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            figures = run(args.channel, Path(tmp), rate, schedule, args.seconds)
        shares = ", ".join(f"{name} {share:.0%}" for name, share in figures["cpu"].items())
        print(f"\n{label}: {figures['ticks']} commands of {figures['expected']:.0f} ticks, "
              f"{figures['overruns']:.0f} overruns; CPU of one core (/proc/PID/schedstat): "
              f"{shares}, together {sum(figures['cpu'].values()):.0%}")
        print(f"  command sent after its deadline (jitter)  {percentiles(figures['send'])}")
        print(f"  worst lateness per 100 ms (CTRL_DIAG)     "
              f"{percentiles(figures['diag_lateness'])}")
        print(f"  worst tick time per 100 ms (CTRL_DIAG)    "
              f"{percentiles(figures['diag_tick_time'])}")
        print(f"  latency from WHEEL_SPEEDS (burst start)   "
              f"{percentiles(figures['from_wheel_speeds'])}")
        print(f"  latency from DRIVER (burst end)           "
              f"{percentiles(figures['from_driver'])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: offline closed-loop real-time factor (plant + controller core in lockstep,
frames through the DBC codec) for full manoeuvres, passive and controlled. Target: at least
20 times faster than real time for a controlled manoeuvre."""

from __future__ import annotations

import statistics
import sys

from fwid.offline.lockstep import Configs, RunSpec, run_lockstep

RUNS = (("fishhook", 65.0), ("iso3888_2", 55.0), ("sine_with_dwell", 80.0))
REPEATS = 3


def main() -> int:
    configs = Configs.load()
    print("offline closed loop, real-time factor (simulated s / wall s), median of "
          f"{REPEATS} (command: .venv/bin/python bench/bench_closed_loop.py)")
    for manoeuvre, speed in RUNS:
        for mode in ("passive", "active"):
            results = [run_lockstep(RunSpec(manoeuvre, mode, speed), configs)
                       for _ in range(REPEATS)]
            factor = statistics.median(r.real_time_factor for r in results)
            print(f"  {manoeuvre:<16} {speed:5.0f} km/h {mode:<8} {results[0].sim_time:5.1f} s "
                  f"simulated: {factor:5.1f}x real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())

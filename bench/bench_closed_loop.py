"""Benchmark: offline closed-loop real-time factor (plant + controller core in lockstep,
frames through the DBC codec) for full manoeuvres, passive and controlled, with the kernel of
config/controller.yaml; and the wall time of a batch of controlled runs against the number of
worker processes (``--parallel``, as ``fwid-offline grid --processes N`` spreads them).
Issue 14's targets: 20x real time controlled, 50x passive.

    python bench/bench_closed_loop.py [--parallel]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import statistics
import sys
import time

from fwid.offline.lockstep import Configs, RunSpec, run_lockstep

RUNS = (("fishhook", 65.0), ("iso3888_2", 55.0), ("sine_with_dwell", 80.0))
REPEATS = 3


BATCH = tuple(("fishhook", 60.0 + 2.5 * k) for k in range(8))   # controlled runs


def _controlled(case: tuple[str, float]) -> float:
    return run_lockstep(RunSpec(case[0], "active", case[1]), Configs.load()).sim_time


def parallel() -> None:
    """Wall time of BATCH against the number of worker processes (fork, as the grid)."""
    cores = os.cpu_count() or 1
    print(f"wall time of {len(BATCH)} controlled fishhooks (60-77.5 km/h) against worker "
          f"processes, {cores} cores (command: .venv/bin/python bench/bench_closed_loop.py "
          "--parallel):")
    serial = None
    for processes in (1, 2, 4):
        start = time.perf_counter()
        with multiprocessing.get_context("fork").Pool(processes) as pool:
            simulated = sum(pool.map(_controlled, BATCH, chunksize=1))
        wall = time.perf_counter() - start
        serial = serial or wall
        print(f"  {processes} process(es): {wall:6.1f} s wall, {simulated / wall:5.1f}x real "
              f"time in all, {serial / wall:4.2f}x the one-process batch")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--parallel", action="store_true")
    args = parser.parse_args()
    configs = Configs.load()
    print(f"offline closed loop, real-time factor (simulated s / wall s), median of {REPEATS}, "
          f"kernel {configs.tuning.kernel.value} (command: .venv/bin/python "
          "bench/bench_closed_loop.py)")
    for manoeuvre, speed in RUNS:
        for mode in ("passive", "active"):
            results = [run_lockstep(RunSpec(manoeuvre, mode, speed), configs)
                       for _ in range(REPEATS)]
            factor = statistics.median(r.real_time_factor for r in results)
            print(f"  {manoeuvre:<16} {speed:5.0f} km/h {mode:<8} {results[0].sim_time:5.1f} s "
                  f"simulated: {factor:5.1f}x real time")
    if args.parallel:
        parallel()
    return 0


if __name__ == "__main__":
    sys.exit(main())

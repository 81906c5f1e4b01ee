"""The loop's lateness with its log writer thread at the loop's priority and as an ordinary
thread (prints figures; not a timed test; needs SCHED_FIFO, i.e. root or LimitRTPRIO).

One CPU, as in the HIL rig's guest: a 100 Hz loop at SCHED_FIFO 40 that computes for 7 ms a
tick (the daemon's tick inside user-mode Linux is 3-8 ms) and logs one line every 10th tick
through the daemon's background writer (fwid.config.startup); beside it a hog at SCHED_FIFO 30
(the plant's place), busy 20 ms of every 40. With the writer left an ordinary thread, it waits
for the interpreter's lock behind the loop; after 5 ms CPython makes the loop hand the lock
over and wait until the writer has taken it, and the writer waits behind the hog for the CPU.
``realtime.apply`` gives every thread the loop's priority.

    python bench/bench_log_writer_priority.py [--ticks 2000] [--repeats 3] [--cpu N]
"""

from __future__ import annotations

import argparse
import logging
import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np

from fwid.config.startup import setup_logging
from fwid.daemon import realtime
from fwid.daemon.settings import load_daemon_settings

LOOP_PRIORITY, HOG_PRIORITY = 40, 30
PERIOD, WORK = 0.010, 0.007
HOG = ("import time\nwhile True:\n    end = time.monotonic() + 0.02\n"
       "    while time.monotonic() < end: pass\n    time.sleep(0.02)")


def run_loop(writer_at_loop_priority: bool, ticks: int, cpu: int) -> np.ndarray:
    """One child process: the loop as described; returns each tick's lateness (s)."""
    child = subprocess.run(
        [sys.executable, __file__, "--child", str(int(writer_at_loop_priority)),
         "--ticks", str(ticks), "--cpu", str(cpu)],
        capture_output=True, text=True, check=True)
    return np.array([float(x) for x in child.stdout.split()])


def child(writer_at_loop_priority: bool, ticks: int, cpu: int) -> None:
    os.sched_setaffinity(0, {cpu})
    hog = subprocess.Popen(["chrt", "-f", str(HOG_PRIORITY), "taskset", "-c", str(cpu),
                            sys.executable, "-c", HOG])
    setup_logging("INFO", background=True, stream=open(os.devnull, "w"))  # noqa: SIM115
    if writer_at_loop_priority:
        realtime.apply(replace(load_daemon_settings().loop, realtime_priority=LOOP_PRIORITY,
                               cpu_affinity=(), lock_memory=False, freeze_gc=False))
    else:   # as before realtime.apply raised every thread: the calling one only
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(LOOP_PRIORITY))
    log = logging.getLogger("bench")
    lateness = []
    deadline = time.monotonic()
    try:
        for tick in range(ticks):
            deadline = max(deadline + PERIOD, time.monotonic())
            while (left := deadline - time.monotonic()) > 0:
                time.sleep(left)
            lateness.append(time.monotonic() - deadline)
            if tick % 10 == 0:
                log.info("tick %d", tick)
            end = time.monotonic() + WORK
            while time.monotonic() < end:
                pass
    finally:
        hog.kill()
    print(" ".join(f"{x:.6f}" for x in lateness))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpu", type=int, default=max(os.sched_getaffinity(0)))
    parser.add_argument("--child", type=int, choices=[0, 1], help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(bool(args.child), args.ticks, args.cpu)
        return
    print(f"loop FIFO {LOOP_PRIORITY}, {WORK * 1e3:.0f} ms of work per {PERIOD * 1e3:.0f} ms "
          f"tick, hog FIFO {HOG_PRIORITY} busy 20 of 40 ms, CPU {args.cpu}, {args.ticks} ticks "
          f"per run (command: python bench/bench_log_writer_priority.py)")
    for repeat in range(args.repeats):   # the two variants alternate within one run
        for at_loop in (False, True):
            late = run_loop(at_loop, args.ticks, args.cpu) * 1e3
            name = "writer at the loop's priority" if at_loop else "writer an ordinary thread"
            print(f"  run {repeat + 1}, {name:30s} lateness p50 {np.median(late):5.2f}  "
                  f"p99 {np.percentile(late, 99):5.2f}  max {late.max():6.2f} ms; "
                  f"ticks > 5 ms late: {int((late > 5).sum())}", flush=True)


if __name__ == "__main__":
    main()

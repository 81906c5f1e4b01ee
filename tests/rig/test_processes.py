"""The rig's stop: SIGTERM, the time to the exit, SIGKILL after the timeout."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from fwid.rig.processes import Process, real_time_observer

from ..support.scheduling import may_use_sched_fifo

# A child that takes EXIT_DELAY s to exit on SIGTERM, with code 3, once it has said it is ready.
SLOW_EXIT = """
import signal, sys, time
def stop(*_):
    time.sleep({delay})
    sys.exit(3)
signal.signal(signal.SIGTERM, {handler})
print("ready", flush=True)
while True:
    time.sleep(1)
"""
EXIT_DELAY = 0.3


def _start(tmp_path: Path, handler: str) -> Process:
    log_path = tmp_path / "child.log"
    with log_path.open("wb") as handle:
        popen = subprocess.Popen(
            [sys.executable, "-c", SLOW_EXIT.format(delay=EXIT_DELAY, handler=handler)],
            stdout=handle, stderr=subprocess.STDOUT)
    process = Process("child", popen, log_path)
    end = time.monotonic() + 30
    while "ready" not in process.output():
        assert time.monotonic() < end and process.alive(), process.output()
        time.sleep(0.01)
    return process


def test_stop_returns_the_exit_code_and_the_time_from_the_signal_to_the_exit(tmp_path):
    process = _start(tmp_path, "stop")
    code, took = process.stop(timeout=10.0)
    assert code == 3
    # The child sleeps EXIT_DELAY after the signal: the time cannot be shorter; a stop that
    # waited for the timeout, or polled in coarse steps far past the exit, would be longer.
    assert EXIT_DELAY <= took < 10.0 / 2
    assert not process.alive()


def test_a_process_that_ignores_sigterm_is_killed_at_the_timeout(tmp_path):
    process = _start(tmp_path, "signal.SIG_IGN")
    code, took = process.stop(timeout=0.5)
    assert code == -9
    assert 0.5 <= took < 5.0


def test_stopping_a_process_that_has_exited_reports_its_code(tmp_path):
    popen = subprocess.Popen([sys.executable, "-c", "raise SystemExit(7)"])
    popen.wait()
    assert Process("gone", popen, tmp_path / "none.log").stop() == (7, 0.0)


def test_the_observer_gives_back_the_scheduling_it_found():
    before = os.sched_getscheduler(0), os.sched_getparam(0).sched_priority
    with real_time_observer():
        inside = os.sched_getscheduler(0)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    # Where real-time scheduling is permitted (root, as in CI) the block ran at SCHED_FIFO.
    assert inside == (os.SCHED_FIFO if may_use_sched_fifo() else before[0])

"""The real-time steps at start: SCHED_FIFO for every thread of the daemon."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

# In a child process (the test process must not become real-time): the daemon's background
# log writer is started first, as fwid.daemon.cli does, then realtime.apply; print each
# thread's policy and priority.
CHILD = """
import os
from dataclasses import replace
from fwid.config.startup import setup_logging
from fwid.daemon import realtime
from fwid.daemon.settings import load_daemon_settings
setup_logging("INFO", background=True)
loop = replace(load_daemon_settings().loop, realtime_priority=3, cpu_affinity=(),
               lock_memory=False, freeze_gc=False)
realtime.apply(loop)
for tid in sorted(map(int, os.listdir("/proc/self/task"))):
    print(tid, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
"""


def _may_use_sched_fifo() -> bool:
    child = subprocess.run(["chrt", "-f", "1", "true"], capture_output=True)
    return child.returncode == 0


@pytest.mark.skipif(not _may_use_sched_fifo(), reason="SCHED_FIFO not permitted here")
def test_every_thread_of_the_daemon_runs_at_the_loop_priority():
    """A log writer left an ordinary thread stalls the loop through the interpreter's lock
    (realtime._threads); the writer exists before apply() runs, so it must be raised too."""
    result = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                            timeout=60, check=True)
    threads = [line.split() for line in result.stdout.splitlines()]
    assert len(threads) >= 2, result.stdout   # the main thread and the log writer
    assert all((int(policy), int(priority)) == (os.SCHED_FIFO, 3)
               for _tid, policy, priority in threads), result.stdout

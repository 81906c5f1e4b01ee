"""The real-time steps at start: SCHED_FIFO for the loop, and just below it for the log writer."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from ..support.scheduling import may_use_sched_fifo

# In a child process (the test process must not become real-time): the daemon's background
# log writer is started first, as fwid.daemon.cli does, then realtime.apply; print each
# thread's role, policy and priority.
CHILD = """
import os, threading
import numpy  # OpenBLAS starts its worker threads here on a multi-core host
from dataclasses import replace
from fwid.config.startup import log_writer_threads, setup_logging
from fwid.daemon import realtime
from fwid.daemon.settings import load_daemon_settings
setup_logging("INFO", background=True)
loop = replace(load_daemon_settings().loop, realtime_priority=3, cpu_affinity=(),
               lock_memory=False, freeze_gc=False)
realtime.apply(loop)
writers = log_writer_threads()
for tid in sorted(map(int, os.listdir("/proc/self/task"))):
    role = "main" if tid == threading.get_native_id() else "writer" if tid in writers else "other"
    print(role, os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority)
"""


@pytest.mark.skipif(not may_use_sched_fifo(), reason="SCHED_FIFO not permitted here")
def test_the_log_writer_runs_just_below_the_loop_and_above_the_plant():
    """An ordinary writer thread stalls the loop through the interpreter's lock (CPython makes
    the holder wait until a thread that waited 5 ms has taken it; the writer then waits behind
    the plant for the CPU): it is raised to one below the loop. Other threads (OpenBLAS's
    spinning workers on a multi-core host) are left as they are."""
    result = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                            timeout=60, check=True)
    threads = [line.split() for line in result.stdout.splitlines()]
    roles = {role: (int(policy), int(priority)) for role, policy, priority in threads
             if role != "other"}
    assert roles == {"main": (os.SCHED_FIFO, 3), "writer": (os.SCHED_FIFO, 2)}, result.stdout
    assert all(int(policy) != os.SCHED_FIFO for role, policy, _ in threads if role == "other")

"""Optional real-time hygiene: SCHED_FIFO, CPU affinity, mlockall, a frozen garbage collector.

Each step is optional in config; one that the system does not permit logs one clear line and
the daemon goes on without it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import os
import resource

from fwid.config.startup import log_writer_threads
from fwid.daemon.settings import LoopSettings

log = logging.getLogger("fwid.daemon")

_MCL_CURRENT, _MCL_FUTURE = 1, 2


def apply(settings: LoopSettings) -> None:
    if settings.cpu_affinity:
        try:
            os.sched_setaffinity(0, settings.cpu_affinity)
            log.info("pinned to CPUs %s", list(settings.cpu_affinity))
        except OSError as exc:
            log.warning("CPU affinity %s not permitted: %s", settings.cpu_affinity, exc.strerror)
    if settings.realtime_priority > 0:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(settings.realtime_priority))
            for writer in log_writer_threads():
                os.sched_setscheduler(writer, os.SCHED_FIFO,
                                      os.sched_param(max(1, settings.realtime_priority - 1)))
            log.info("SCHED_FIFO priority %d", settings.realtime_priority)
        except OSError as exc:
            log.warning("SCHED_FIFO priority %d not permitted (%s); %s",
                        settings.realtime_priority, exc.strerror,
                        _rt_refusal_hint(settings.realtime_priority))
    if settings.lock_memory:
        libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
        if libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            log.warning("mlockall not permitted (%s); raise LimitMEMLOCK",
                        os.strerror(ctypes.get_errno()))
        else:
            log.info("memory locked")
    if settings.freeze_gc:
        gc.collect()
        gc.freeze()
        gc.disable()
        log.info("garbage collector frozen; collecting only when a tick has slack")


def _rt_refusal_hint(priority: int) -> str:
    soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    if soft == resource.RLIM_INFINITY or soft >= priority:
        # The rlimit allows it, so the kernel's real-time group scheduling refused it: the
        # process's cgroup has no real-time budget (cpu.rt_runtime_us 0, systemd/README.md).
        return (f"RLIMIT_RTPRIO {soft} allows it: a kernel with CONFIG_RT_GROUP_SCHED gives "
                "the service's cgroup no real-time budget (systemd/README.md)")
    return f"RLIMIT_RTPRIO is {soft}: raise LimitRTPRIO"


def collect_if_slack(settings: LoopSettings, slack: float, period: float) -> None:
    """Run a young-generation collection when more than half the tick period is left."""
    if settings.freeze_gc and slack > 0.5 * period:
        gc.collect(0)

"""The HIL rig: start the plant, the daemon and a ``candump -L`` recorder as separate
processes on one CAN channel, stop them with SIGTERM, and read the recording back.

It only launches programs (it imports nothing of the daemon), so the HIL tests and the demo
drive exactly what an integrator runs.
"""

from __future__ import annotations

import contextlib
import os
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import can

from fwid.config.keys import TEST_KEY_DIR

# The plant runs below the daemon (daemon.yaml: 40) and above everything else, as a HIL rig's
# real-time model would.
PLANT_PRIORITY = 30
# The recorder runs below the plant and above every ordinary process, so that a flood from one
# (cangen -g 0) cannot starve it. Starved, candump fell 1.5 s behind the bus in
# tests/hil/test_daemon_lifecycle.py's flood, and stopping it discarded the frames still queued
# in its socket: the recording lost its last 1.5 s, and the test counted 74 % of the commands
# the daemon had sent (an earlier 38 % on a slower guest looks like the same loss). At nice
# -10 it still fell behind in 1 of 4 runs.
RECORDER_PRIORITY = 20
# An attacker stands in for another node on the bus, with a CPU of its own: above the plant,
# the recorder and every ordinary process, it acts on each frame it sniffs soon after it comes.
# As an ordinary process it was starved by the daemon and the plant on the guest's one CPU,
# then worked off a second of sniffed frames at once: a spoofer meant to forge one command in
# ten sent ten in a burst, and two bursts locked the motors out. Above the daemon, a spoofer of
# every DRIVER frame took the CPU at each of the daemon's ticks (the 65 km/h fishhook with
# spoofers failed safe for 0.5 s).
ATTACKER_PRIORITY = 35
# The rig's own thread while it times a process's stop: above every rig process. As an
# ordinary thread on the guest's one CPU, with the real-time processes taking ~95 % of it, it
# ran mostly in the 50 ms a second that RT throttling leaves ordinary threads, and saw a
# daemon's exit up to a second after it happened (the walking skeleton's stop took 1.25 s).
OBSERVER_PRIORITY = 45
SPOOL_DIR = "/dev/shm"
# Bytes of socket receive buffer (the kernel doubles it; about 1 KiB per frame): the recorder,
# lowest of the rig's real-time processes on a guest CPU the others keep ~95 % busy, can be
# starved for seconds. At 4 MiB a starved candump dropped every frame from the moment its
# queue was full until the daemon exited (a 5.5 s hole; one forged frame of 29 missing).
CANDUMP_BUFFER = 16 << 20


class RigError(RuntimeError):
    """The rig cannot run here (no such interface, no can-utils)."""


def require_interface(channel: str) -> None:
    """Fail loudly, never skip, when the CAN interface is missing."""
    if not Path(f"/sys/class/net/{channel}").exists():
        raise RigError(
            f"CAN interface {channel} does not exist: run through scripts/with-vcan (native vcan "
            "or user-mode Linux; apt-get install user-mode-linux kmod can-utils)")
    if shutil.which("candump") is None:
        raise RigError("candump not found: apt-get install can-utils")


@contextlib.contextmanager
def real_time_observer() -> Iterator[None]:
    """Run the calling thread at SCHED_FIFO :data:`OBSERVER_PRIORITY` inside the block (as
    it was where that is not permitted: an unprivileged native vcan)."""
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(OBSERVER_PRIORITY))
    except PermissionError:
        yield
        return
    try:
        yield
    finally:
        os.sched_setscheduler(0, policy, param)


@contextlib.contextmanager
def _exit_notice(pid: int) -> Iterator[int]:
    """A descriptor that becomes readable when process ``pid`` exits (a pidfd): the waiter
    wakes at the exit, where Popen.wait(timeout) polls at up to 50 ms."""
    descriptor = os.pidfd_open(pid)
    try:
        yield descriptor
    finally:
        os.close(descriptor)


@dataclass
class Process:
    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, timeout: float = 3.0) -> tuple[int, float]:
        """SIGTERM; return (exit code, seconds from the signal to the exit). SIGKILL after
        ``timeout``."""
        if not self.alive():
            return self.popen.wait(), 0.0
        with real_time_observer(), _exit_notice(self.popen.pid) as exit_notice:
            start = time.monotonic()
            self.popen.send_signal(signal.SIGTERM)
            exited = bool(select.select([exit_notice], [], [], timeout)[0])
            took = time.monotonic() - start
        if not exited:
            self.popen.kill()
        return self.popen.wait(), took

    def output(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""


@dataclass
class Recorder(Process):
    """candump writing to a spool file on a local tmpfs, moved to ``log_path`` on stop. In
    user-mode Linux every write to the host's filesystem (hostfs) is done synchronously by
    the guest kernel, and a recorder flushing there stalled the plant by 50-100 ms."""

    spool: Path | None = None

    def stop(self, timeout: float = 3.0) -> tuple[int, float]:
        result = super().stop(timeout)
        if self.spool is not None and self.spool.exists():
            shutil.move(self.spool, self.log_path)
            self.spool = None
        return result


@dataclass
class Rig:
    channel: str
    workdir: Path
    processes: list[Process] = field(default_factory=list)

    def _start(self, name: str, argv: list[str]) -> Process:
        log_path = self.workdir / f"{name}.log"
        handle = log_path.open("wb")
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        popen = subprocess.Popen(argv, stdout=handle, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, env=env)
        handle.close()
        process = Process(name, popen, log_path)
        self.processes.append(process)
        return process

    def candump(self, path: Path) -> Recorder:
        """Record the channel in ``candump -L`` format (can-utils, an outside client); the
        recording is at ``path`` once the recorder is stopped."""
        spool = Path(tempfile.mkstemp(prefix="candump-", suffix=".log", dir=SPOOL_DIR)[1]) \
            if os.access(SPOOL_DIR, os.W_OK) else path
        with spool.open("wb") as handle:
            popen = subprocess.Popen(["candump", "-L", "-r", str(CANDUMP_BUFFER), self.channel],
                                     stdout=handle, stderr=subprocess.DEVNULL,
                                     stdin=subprocess.DEVNULL)
        with contextlib.suppress(PermissionError):   # unprivileged native vcan: as it is
            os.sched_setscheduler(popen.pid, os.SCHED_FIFO, os.sched_param(RECORDER_PRIORITY))
        recorder = Recorder("candump", popen, path, spool if spool != path else None)
        self.processes.append(recorder)
        time.sleep(0.2)
        return recorder

    def plant(self, *args: str) -> Process:
        return self._start("plant", [sys.executable, "-m", "fwid.plant_emulator.cli",
                                     "--channel", self.channel, "--realtime-priority",
                                     str(PLANT_PRIORITY), *self._security_options(), *args])

    def daemon(self, *args: str) -> Process:
        return self._start("daemon", [sys.executable, "-m", "fwid.daemon.cli",
                                      "--channel", self.channel, *self._security_options(),
                                      *args])

    def attacker(self, *args: str) -> Process:
        """An attacker on the channel (:mod:`rig.attacker`): sniffs and injects, no keys."""
        number = sum(p.name.startswith("attacker") for p in self.processes)
        process = self._start(f"attacker{number}", [sys.executable, "-m", "fwid.rig.attacker",
                                                    *args, "--channel", self.channel])
        with contextlib.suppress(PermissionError):   # unprivileged native vcan: as it is
            os.sched_setscheduler(process.popen.pid, os.SCHED_FIFO,
                                  os.sched_param(ATTACKER_PRIORITY))
        return process

    def _security_options(self) -> list[str]:
        return rig_security_options(self.workdir)

    def stop_all(self) -> None:
        for process in reversed(self.processes):
            if process.alive():
                process.stop()


def rig_security_options(workdir: Path) -> list[str]:
    """The repository's test keys; the freshness bounds persist in ``workdir`` (so a process
    restarted by a test or the soak continues from its bound)."""
    return ["--key-dir", str(TEST_KEY_DIR), "--state-dir", str(workdir / "state")]


def wait_for_line(process: Process, text: str, timeout: float) -> bool:
    """Wait until ``text`` appears in the process's output (or it exits, or time runs out)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in process.output():
            return True
        if not process.alive():
            return False
        time.sleep(0.05)
    return False


def read_candump_log(path: Path) -> list[can.Message]:
    """Frames of a ``candump -L`` recording, via python-can's reader."""
    with can.CanutilsLogReader(str(path)) as reader:
        return list(reader)

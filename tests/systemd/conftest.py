"""Fixtures for the systemd tests: a real AF_UNIX datagram socket standing in for PID 1's notify
socket (a path or an abstract '@' name), and the daemon started with NOTIFY_SOCKET set."""

from __future__ import annotations

import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from fwid.config.keys import TEST_KEY_DIR

REPO = Path(__file__).resolve().parents[2]
SYSTEMD_DIR = REPO / "systemd"
UNIT = SYSTEMD_DIR / "fwid-daemon.service"

_CREDS = struct.Struct("3i")   # struct ucred: pid, uid, gid


@dataclass
class Datagram:
    at: float          # time.monotonic() when received
    pid: int           # sender's PID from SCM_CREDENTIALS (what NotifyAccess=main checks)
    fields: list[str]

    def has(self, assignment: str) -> bool:
        return assignment in self.fields

    def status(self) -> str | None:
        return next((f[len("STATUS="):] for f in self.fields if f.startswith("STATUS=")), None)


@dataclass
class NotifyListener:
    """What systemd does with $NOTIFY_SOCKET: a SOCK_DGRAM socket with SO_PASSCRED."""
    address: str                       # the value for NOTIFY_SOCKET
    sock: socket.socket
    received: list[Datagram] = field(default_factory=list)

    def receive(self, timeout: float) -> Datagram | None:
        """The next datagram, or None after ``timeout`` seconds."""
        self.sock.settimeout(max(timeout, 0.0))
        try:
            data, ancdata, _, _ = self.sock.recvmsg(4096, socket.CMSG_SPACE(_CREDS.size))
        except (TimeoutError, BlockingIOError):
            return None
        pid = -1
        for level, kind, payload in ancdata:
            if level == socket.SOL_SOCKET and kind == socket.SCM_CREDENTIALS:
                pid = _CREDS.unpack(payload[:_CREDS.size])[0]
        datagram = Datagram(time.monotonic(), pid, data.decode().split("\n"))
        self.received.append(datagram)
        return datagram

    def collect(self, seconds: float) -> list[Datagram]:
        end = time.monotonic() + seconds
        got = []
        while (left := end - time.monotonic()) > 0:
            datagram = self.receive(left)
            if datagram is not None:
                got.append(datagram)
        return got

    def wait_for(self, assignment: str, timeout: float) -> Datagram | None:
        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            datagram = self.receive(left)
            if datagram is not None and datagram.has(assignment):
                return datagram
        return None

    def drain(self) -> list[Datagram]:
        got = []
        while (datagram := self.receive(0.0)) is not None:
            got.append(datagram)
        return got


def _listener(kind: str) -> Iterator[NotifyListener]:
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_PASSCRED, 1)
    directory = None
    if kind == "abstract":
        name = f"fwid-test-notify-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        sock.bind("\0" + name)
        address = "@" + name
    else:
        # A short directory: sun_path holds 107 characters, pytest's tmp_path can be longer.
        directory = tempfile.mkdtemp(prefix="fwid-notify-")
        address = os.path.join(directory, "notify")
        sock.bind(address)
    try:
        yield NotifyListener(address, sock)
    finally:
        sock.close()
        if directory is not None:
            Path(address).unlink(missing_ok=True)
            os.rmdir(directory)


@pytest.fixture(params=["path", "abstract"])
def notify_listener(request: pytest.FixtureRequest) -> Iterator[NotifyListener]:
    yield from _listener(request.param)


@pytest.fixture
def abstract_notify_listener() -> Iterator[NotifyListener]:
    yield from _listener("abstract")


@dataclass
class DaemonProcess:
    popen: subprocess.Popen[bytes]
    log_path: Path

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """Whether ``text`` reaches the log within ``timeout``: the daemon's log lines go
        through a writer thread, so one can land after a datagram sent at the same tick."""
        end = time.monotonic() + timeout
        while text not in self.output():
            if time.monotonic() > end:
                return False
            time.sleep(0.05)
        return True

    def state(self) -> str:
        """The process state letter from /proc (R, S, T for stopped, ...)."""
        stat = Path(f"/proc/{self.popen.pid}/stat").read_text()
        return stat[stat.rindex(")") + 2]


# What systemd gives the unit (LoadCredential=, StateDirectory=): here the published test keys.
SYSTEMD_SECURITY_ENV = {"CREDENTIALS_DIRECTORY": str(TEST_KEY_DIR)}


@pytest.fixture
def start_daemon(tmp_path: Path) -> Iterator:
    """Start ``python -m fwid.daemon.cli ARGS`` (Rig.daemon's argv) with extra environment."""
    started: list[DaemonProcess] = []

    def start(args: list[str], env: dict[str, str]) -> DaemonProcess:
        log_path = tmp_path / f"daemon{len(started)}.log"
        with log_path.open("wb") as handle:
            popen = subprocess.Popen(
                [sys.executable, "-m", "fwid.daemon.cli", *args], cwd=REPO,
                stdin=subprocess.DEVNULL, stdout=handle, stderr=subprocess.STDOUT,
                env={**os.environ, "PYTHONUNBUFFERED": "1", **SYSTEMD_SECURITY_ENV,
                     "STATE_DIRECTORY": str(tmp_path / "state"), **env})
        process = DaemonProcess(popen, log_path)
        started.append(process)
        return process

    yield start
    for process in started:
        if process.popen.poll() is None:
            process.popen.send_signal(signal.SIGCONT)
            process.popen.kill()
            process.popen.wait()

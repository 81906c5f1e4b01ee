"""The sd_notify protocol of the real daemon process, against a real AF_UNIX datagram socket.

``--channel fwidtest0`` names a CAN interface that does not exist: the daemon runs its loop
without inputs and keeps retrying to open the bus, so this needs no CAN at all. READY=1 means
"the loop runs" and comes without inputs too; the test that the status then turns ACTIVE needs
the plant on a real vcan0 and is a HIL test.
"""

from __future__ import annotations

import itertools
import os
import re
import signal
import socket
import statistics
import tempfile
import time
from pathlib import Path

import pytest

from fwid.daemon.sdnotify import Notifier
from fwid.rig.processes import Rig, RigError, require_interface

WATCHDOG_USEC = 1_000_000
INTERVAL = WATCHDOG_USEC / 2e6            # the daemon pings at half of WATCHDOG_USEC: 0.5 s
START_TIMEOUT = 60.0                      # python imports take ~2 s in user-mode Linux
HIL_CHANNEL = os.environ.get("FWID_HIL_CHANNEL", "vcan0")


def _pings(datagrams) -> list[float]:
    return [d.at for d in datagrams if d.has("WATCHDOG=1")]


def _wait_stopped(daemon, timeout: float = 5.0) -> None:
    end = time.monotonic() + timeout
    while daemon.state() != "T":
        assert time.monotonic() < end, "the daemon did not stop on SIGSTOP"
        time.sleep(0.01)


def _terminate_and_check(daemon, listener) -> None:
    """SIGTERM: STOPPING=1 arrives and the process exits 0 within 1 s."""
    sent_at = time.monotonic()
    daemon.popen.send_signal(signal.SIGTERM)
    stopping = listener.wait_for("STOPPING=1", timeout=1.0)
    code = daemon.popen.wait(timeout=5.0)
    took = time.monotonic() - sent_at
    print(f"SIGTERM -> exit {code} in {took * 1e3:.0f} ms")
    assert stopping is not None, daemon.output()
    assert stopping.pid == daemon.popen.pid
    assert code == 0, daemon.output()
    assert took < 1.0, daemon.output()


def test_notify_without_valid_inputs(notify_listener, start_daemon):
    """STATUS=, then READY=1 with the first WATCHDOG=1 although no input is valid, pings at
    half WATCHDOG_USEC; SIGSTOP stops the pings, SIGCONT resumes them; SIGTERM gives
    STOPPING=1 and exit 0 within 1 s."""
    listener = notify_listener
    daemon = start_daemon(["--channel", "fwidtest0"],
                          {"NOTIFY_SOCKET": listener.address,
                           "WATCHDOG_USEC": str(WATCHDOG_USEC)})
    first = listener.receive(START_TIMEOUT)
    assert first is not None, daemon.output()
    # The first message is the status, before the loop's first ping.
    assert first.status() == "mode INIT: waiting for valid inputs", first
    assert first.pid == daemon.popen.pid      # from the main process (NotifyAccess=main)
    # READY=1 after the loop's first tick: the start job ends, the watchdog is armed, and the
    # status says the inputs are not valid.
    ready = listener.receive(START_TIMEOUT)
    assert ready is not None and ready.has("READY=1") and ready.has("WATCHDOG=1"), ready
    assert ready.status() == "mode INIT: waiting for valid inputs", ready
    assert ready.at - first.at < 1.0, (first, ready)

    running = listener.collect(4.0)
    pings = _pings(running)
    gaps = [b - a for a, b in itertools.pairwise(pings)]
    print(f"{len(pings)} pings, interval median {statistics.median(gaps) * 1e3:.0f} ms, "
          f"max {max(gaps) * 1e3:.0f} ms (WATCHDOG_USEC/2 = {INTERVAL * 1e3:.0f} ms)")
    assert len(pings) >= 6, (running, daemon.output())
    assert 0.9 * INTERVAL <= statistics.median(gaps) <= 1.3 * INTERVAL
    assert max(gaps) < 2 * INTERVAL           # systemd would have fired the watchdog
    assert all(d.pid == daemon.popen.pid for d in running)

    # A stopped loop sends nothing: no datagram for well over two intervals.
    daemon.popen.send_signal(signal.SIGSTOP)
    _wait_stopped(daemon)
    listener.drain()                          # whatever was sent before it stopped
    silent = listener.collect(3.5 * INTERVAL)
    assert silent == [], silent
    daemon.popen.send_signal(signal.SIGCONT)
    resumed_at = time.monotonic()
    resumed = listener.wait_for("WATCHDOG=1", timeout=2 * INTERVAL)
    assert resumed is not None, daemon.output()
    print(f"ping {(resumed.at - resumed_at) * 1e3:.0f} ms after SIGCONT")
    later = _pings(listener.collect(4 * INTERVAL))
    assert len(later) >= 2

    _terminate_and_check(daemon, listener)
    assert sum(d.has("READY=1") for d in listener.received) == 1, listener.received
    assert listener.received[-1].status() == "stopping"


def test_no_pings_for_another_process(abstract_notify_listener, start_daemon):
    """WATCHDOG_PID naming another process (an inherited environment): STATUS=, no pings."""
    listener = abstract_notify_listener
    daemon = start_daemon(["--channel", "fwidtest0"],
                          {"NOTIFY_SOCKET": listener.address,
                           "WATCHDOG_USEC": str(WATCHDOG_USEC), "WATCHDOG_PID": "1"})
    first = listener.receive(START_TIMEOUT)
    assert first is not None and first.status() is not None, daemon.output()
    assert not _pings(listener.collect(4 * INTERVAL))
    _terminate_and_check(daemon, listener)


def test_refused_ping_is_retried_on_the_next_tick():
    """A ping that could not be sent does not count: the next tick tries again."""
    directory = tempfile.mkdtemp(prefix="fwid-notify-")
    path = os.path.join(directory, "notify")
    notifier = Notifier({"NOTIFY_SOCKET": path, "WATCHDOG_USEC": "2000000",
                         "WATCHDOG_PID": str(os.getpid())})
    assert notifier.watchdog_interval == 1.0
    receiver = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    try:
        notifier.watchdog(100.0)              # nobody listens yet: ENOENT
        receiver.bind(path)
        receiver.settimeout(1.0)
        notifier.watchdog(100.01)             # one tick later, not one interval later
        assert receiver.recv(64) == b"WATCHDOG=1"
        notifier.watchdog(100.5)              # within the interval: nothing
        notifier.watchdog(101.01)
        assert receiver.recv(64) == b"WATCHDOG=1"
        receiver.settimeout(0.05)
        with pytest.raises(TimeoutError):
            receiver.recv(64)
    finally:
        notifier.close()
        receiver.close()
        Path(path).unlink(missing_ok=True)
        os.rmdir(directory)


def test_missing_bus_backs_off_with_rate_limited_logs(abstract_notify_listener, start_daemon):
    """The bus missing for 12 s: reopen attempts back off 0.1, 0.2, ... up to 2 s (about 10,
    not 100 at 0.1 s), and each kind of line comes at most once per 5 s."""
    listener = abstract_notify_listener
    daemon = start_daemon(["--channel", "fwidtest0"], {"NOTIFY_SOCKET": listener.address})
    assert listener.wait_for("READY=1", START_TIMEOUT) is not None, daemon.output()
    time.sleep(12.0)
    _terminate_and_check(daemon, listener)
    lines = [line for line in daemon.output().splitlines() if "cannot open fwidtest0" in line]
    suppressed = sum(int(n) for n in re.findall(r"\((\d+) more since\)", "\n".join(lines)))
    attempts = len(lines) + suppressed
    print(f"12 s without the bus: {attempts} open attempts, {len(lines)} log lines")
    assert 2 <= len(lines) <= 4, lines                  # one per 5 s
    assert 6 <= attempts <= 13, lines                   # 0.1+0.2+0.4+0.8+1.6 = 3.1 s, then 2 s
    assert "retry in 2.0 s" in lines[-1], lines


@pytest.mark.hil
def test_ready_once_and_status_active_once_inputs_are_valid(abstract_notify_listener,
                                                            start_daemon, tmp_path):
    """HIL: with the plant on vcan0, READY=1 comes once (at the first tick, with the INIT
    status), then STATUS=mode ACTIVE once the inputs are valid, and the pings go on. Fails,
    never skips, without vcan0."""
    try:
        require_interface(HIL_CHANNEL)
    except RigError as error:
        pytest.fail(str(error), pytrace=False)
    listener = abstract_notify_listener
    rig = Rig(HIL_CHANNEL, tmp_path)
    try:
        plant = rig.plant("--manoeuvre", "straight_line")
        daemon = start_daemon(["--channel", HIL_CHANNEL],
                              {"NOTIFY_SOCKET": listener.address,
                               "WATCHDOG_USEC": str(WATCHDOG_USEC)})
        started = time.monotonic()
        ready = listener.wait_for("READY=1", timeout=START_TIMEOUT)
        assert ready is not None, daemon.output() + plant.output()
        print(f"READY=1 {ready.at - started:.2f} s after start: {ready.fields}")
        assert ready.pid == daemon.popen.pid
        active = None
        end = time.monotonic() + 30.0
        while active is None and time.monotonic() < end:
            datagram = listener.receive(end - time.monotonic())
            if datagram is not None and "ACTIVE" in (datagram.status() or ""):
                active = datagram
        assert active is not None, daemon.output() + plant.output()
        print(f"STATUS {active.status()!r} {active.at - ready.at:.2f} s after READY=1")
        assert daemon.wait_for_output("inputs valid", timeout=5.0), daemon.output()

        after = listener.collect(6 * INTERVAL)
        assert len(_pings(after)) >= 4, after
        _terminate_and_check(daemon, listener)
        assert sum(d.has("READY=1") for d in listener.received) == 1
    finally:
        rig.stop_all()

"""The real-time shell's timing paths without a real bus (issue 18.3): overrun skipping, the
sensor_sync half-period floor, the reconnect backoff and the ENOBUFS retry, driven by a fake
clock through python-can's in-process ``virtual`` interface.

The fake world: :class:`FakeClock` is the shell's ``clock``, ``wall_clock`` and ``sleep``; a
:class:`Vehicle` sends scheduled frames on a virtual bus when fake time reaches them (stamped
with that time, as the kernel would); :class:`ClockedBus` is the daemon's end of the virtual
bus, whose blocking ``recv`` lets fake time pass up to the next scheduled frame or the timeout.
"""

from __future__ import annotations

import errno
import heapq
import itertools
import logging
import uuid
from dataclasses import replace

import can
import pytest

from fwid.config.keys import published_signers
from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.sdnotify import Notifier
from fwid.daemon.service import DaemonService
from fwid.daemon.settings import DaemonSettings, Schedule, load_daemon_settings
from fwid.daemon.tick import ControlTick
from fwid.dbc.contract import Contract, FrameEncoder

from ..support.scripted_vehicle import steady_values

CONTRACT = Contract()
VEHICLE = load_vehicle()
TUNING = load_tuning()
WALL_OFFSET = 1.7e9          # the wall clock runs this far ahead of the monotonic one
START = 100.0
STEADY = steady_values(VEHICLE.tyre.effective_radius)


def settings(schedule: Schedule = Schedule.FIXED) -> DaemonSettings:
    """daemon.yaml with the process-wide real-time steps off (no SCHED_FIFO, no frozen gc in
    the test process)."""
    shipped = load_daemon_settings()
    loop = replace(shipped.loop, schedule=schedule, realtime_priority=0, cpu_affinity=(),
                   lock_memory=False, freeze_gc=False)
    return replace(shipped, loop=loop)


class FakeClock:
    def __init__(self) -> None:
        self.now = START
        self.vehicle: Vehicle | None = None

    def monotonic(self) -> float:
        return self.now

    def wall(self) -> float:
        return self.now + WALL_OFFSET

    def sleep(self, seconds: float) -> None:
        self.advance_to(self.now + max(seconds, 0.0))

    def advance_to(self, when: float) -> None:
        if self.vehicle is not None:
            self.vehicle.deliver(when)
        self.now = max(self.now, when)


class Vehicle:
    """Sends frames on a virtual channel at scheduled fake times."""

    def __init__(self, clock: FakeClock, channel: str) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel, preserve_timestamps=True)
        self.schedule: list[tuple[float, int, int, bytes]] = []
        self._order = itertools.count()
        self.encoder = FrameEncoder(CONTRACT, published_signers())
        clock.vehicle = self

    def at(self, when: float, name: str) -> None:
        frame_id, payload = self.encoder.encode(name, STEADY[name])
        heapq.heappush(self.schedule, (when, next(self._order), frame_id, payload))

    def next_time(self) -> float | None:
        return self.schedule[0][0] if self.schedule else None

    def deliver(self, until: float) -> None:
        while self.schedule and self.schedule[0][0] <= until:
            when, _, frame_id, payload = heapq.heappop(self.schedule)
            self.bus.send(can.Message(arbitration_id=frame_id, data=payload,
                                      is_extended_id=False, is_fd=len(payload) > 8,
                                      timestamp=when + WALL_OFFSET))


class ClockedBus:
    """The daemon's end of the virtual channel: a blocking recv lets fake time pass."""

    def __init__(self, clock: FakeClock, channel: str) -> None:
        self.clock = clock
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.sent: list[tuple[float, can.Message]] = []

    def recv(self, timeout: float | None = None) -> can.Message | None:
        message = self.bus.recv(0.0)
        if message is not None or not timeout:
            return message
        until = self.clock.now + timeout
        due = self.clock.vehicle.next_time() if self.clock.vehicle else None
        self.clock.advance_to(min(until, due) if due is not None else until)
        return self.bus.recv(0.0)

    def send(self, message: can.Message, timeout: float | None = None) -> None:
        self.bus.send(message, timeout)
        self.sent.append((self.clock.now, message))

    def shutdown(self) -> None:
        self.bus.shutdown()


class Harness:
    """A DaemonService on the fake clock with its ticks recorded."""

    def __init__(self, schedule: Schedule = Schedule.FIXED, bus_factory=None,
                 tick_time: dict[int, float] | None = None) -> None:
        self.clock = FakeClock()
        self.channel = f"test-{uuid.uuid4().hex[:8]}"
        self.control = ControlTick(settings(schedule), VEHICLE,
                                   StabilityController(VEHICLE, TUNING), CONTRACT)
        self.buses: list[ClockedBus] = []
        self.service = DaemonService(
            self.control, self.channel, "virtual", Notifier(environ={}),
            clock=self.clock.monotonic, wall_clock=self.clock.wall, sleep=self.clock.sleep,
            bus_factory=bus_factory or self.open_bus)
        self.ticks: list[float] = []
        self.tick_time = tick_time or {}          # tick index -> seconds it takes
        self.end = START
        tick = self.control.tick

        def timed_tick(now, *args, **kwargs):
            if now >= self.end:
                self.service.request_stop()
            self.ticks.append(now)
            result = tick(now, *args, **kwargs)
            self.clock.sleep(self.tick_time.get(len(self.ticks) - 1, 0.0))
            return result

        self.control.tick = timed_tick

    def open_bus(self) -> ClockedBus:
        bus = ClockedBus(self.clock, self.channel)
        self.buses.append(bus)
        return bus

    def run(self, seconds: float) -> None:
        self.end = START + seconds
        try:
            assert self.service.run() == 0
        finally:
            if self.clock.vehicle is not None:
                self.clock.vehicle.bus.shutdown()


def test_overrun_skips_the_missed_ticks_and_keeps_the_grid():
    """A tick taking 2.5 periods: the two ticks it covered are skipped, not sent late in a
    burst, and the loop goes on on the same 10 ms grid."""
    harness = Harness(tick_time={20: 0.025})
    harness.run(0.5)
    period = harness.control.period
    ticks = harness.ticks
    stats = harness.control.stats
    assert (stats.overruns, stats.skipped_ticks) == (1, 2)
    gaps = [round((b - a) / period, 6) for a, b in itertools.pairwise(ticks[:40])]
    assert gaps[19] == 1.0 and gaps[20] == 3.0, gaps      # tick 21 at +3 periods
    assert set(gaps[:19] + gaps[21:]) == {1.0}
    # still on the grid of the first tick
    assert all(abs((t - ticks[0]) / period - round((t - ticks[0]) / period)) < 1e-6
               for t in ticks[:40])


def synchronise_freshness(harness: Harness, vehicle: Vehicle) -> None:
    """DRIVER's freshness value synchronised before the schedule starts (the first three
    cycles of a secured message are observation only, tests/dbc/test_secoc.py)."""
    for k in range(4):
        harness.control.receive(*vehicle.encoder.encode("DRIVER", STEADY["DRIVER"]),
                                START - 0.05 + 0.01 * k)


def test_sensor_sync_ticks_on_the_sync_frame_never_closer_than_half_a_period():
    """Each tick waits for its sync frame from half a period before its deadline (the tick
    before + 10 ms) to sync_timeout (half a period) after it. One sync frame 4 ms late, the
    next 3 ms after it: the late one is waited for, the one right after it is held back to
    half a period after the tick before; a missing one ticks at the timeout, on the grid."""
    harness = Harness(Schedule.SENSOR_SYNC)
    vehicle = Vehicle(harness.clock, harness.channel)
    synchronise_freshness(harness, vehicle)
    # 0.036 is 4 ms late (deadline 0.032), 0.039 comes 3 ms after it; none for the deadline
    # 0.062 (nor for 0.072), then punctual again at 0.082 and 0.092.
    for when in (0.012, 0.022, 0.036, 0.039, 0.052, 0.082, 0.092):
        vehicle.at(START + when, "DRIVER")
    harness.run(0.095)
    period = harness.control.period
    ticks = [t - START for t in harness.ticks]
    expected = [0.012, 0.022, 0.036,
                0.041,            # 0.039 held back to 0.036 + half a period
                0.052,
                0.067, 0.077,     # no sync: deadline 0.062 (0.072) + sync_timeout 5 ms
                0.082, 0.092]     # the grid continues from the missed deadline
    assert ticks[:9] == pytest.approx(expected, abs=1e-6), ticks
    assert min(b - a for a, b in itertools.pairwise(harness.ticks[:9])) >= 0.5 * period - 1e-6


def test_reconnect_backoff_doubles_while_the_bus_cannot_be_opened(caplog):
    """can0 missing: attempts 0.1, 0.2, 0.4, 0.8, 1.6, then every 2 s; one line per 5 s."""
    attempts = []
    harness = None

    def refuse():
        attempts.append(harness.clock.now)
        raise OSError(errno.ENODEV, "No such device")

    harness = Harness(bus_factory=refuse)
    with caplog.at_level(logging.INFO, logger="fwid.daemon"):
        harness.run(12.0)
    gaps = [round(b - a, 3) for a, b in itertools.pairwise(attempts)]
    assert gaps == [0.1, 0.2, 0.4, 0.8, 1.6, 2.0, 2.0, 2.0, 2.0], gaps
    lines = [r.getMessage() for r in caplog.records if "cannot open" in r.getMessage()]
    assert len(lines) == 3, lines                        # at 0, 5.1 and 11.1 s
    assert "(5 more since)" in lines[1] and "(2 more since)" in lines[2], lines
    # the loop kept its 100 Hz grid meanwhile (FAILSAFE/INIT with the safe command)
    assert len(harness.ticks) == pytest.approx(1200, abs=25)


class DownBus(ClockedBus):
    """What a socket on a CAN interface that is down does: it opens, then every send and
    receive fails with ENETDOWN."""

    def recv(self, timeout: float | None = None) -> can.Message | None:
        raise can.CanOperationError("Network is down", error_code=errno.ENETDOWN)

    def send(self, message: can.Message, timeout: float | None = None) -> None:
        raise can.CanOperationError("Network is down", error_code=errno.ENETDOWN)


def test_a_bus_that_opens_and_fails_at_once_still_backs_off(caplog):
    """can0 down: the open succeeds and the bus fails at once, each time. Before issue 17 the
    backoff reset on every successful open (9 reopens and 18 log lines a second)."""
    harness = None
    opened = []

    def open_down():
        opened.append(harness.clock.now)
        return DownBus(harness.clock, harness.channel)

    harness = Harness(bus_factory=open_down)
    with caplog.at_level(logging.INFO, logger="fwid.daemon"):
        harness.run(12.0)
    # Each loss shows at the first receive, at most a tick (10 ms) after the open.
    gaps = [b - a for a, b in itertools.pairwise(opened)]
    waits = [0.1, 0.2, 0.4, 0.8, 1.6] + [2.0] * (len(gaps) - 5)
    assert len(gaps) == 9 and all(0.0 <= gap - wait <= 0.0101
                                  for gap, wait in zip(gaps, waits, strict=True)), gaps
    messages = [r.getMessage() for r in caplog.records]
    lost = [m for m in messages if " lost: " in m]
    opens = [m for m in messages if m.startswith(f"bus {harness.channel} open")]
    assert len(lost) == 3 and len(opens) == 3, messages


def test_a_bus_up_for_the_maximum_backoff_starts_afresh():
    """A bus lost after it was up for reconnect_backoff_max (2 s) is reopened after the
    minimum (0.1 s), not after the doubled wait of the episode before."""
    harness = None
    opened = []
    fail_at = {0: 0.0, 1: 0.0, 2: 3.0}     # open index -> seconds it stays up; then for good

    class FailingLater(ClockedBus):
        def __init__(self, clock, channel, life):
            super().__init__(clock, channel)
            self.dies_at = clock.now + life

        def recv(self, timeout=None):
            if self.clock.now >= self.dies_at:
                raise can.CanOperationError("Network is down", error_code=errno.ENETDOWN)
            return super().recv(timeout)

    def factory():
        opened.append(harness.clock.now)
        return FailingLater(harness.clock, harness.channel, fail_at.get(len(opened) - 1, 1e9))

    harness = Harness(bus_factory=factory)
    harness.run(5.0)
    gaps = [round(b - a, 2) for a, b in itertools.pairwise(opened)]
    # lost at once twice (waits 0.1 and 0.2 s after the loss, a tick after each open), then
    # up for 3 s, lost, and reopened 0.1 s after the loss, not 0.4 s
    assert gaps == pytest.approx([0.11, 0.21, 3.11], abs=0.011), gaps
    assert harness.control.stats.reconnects == 3


class FullQueueBus(ClockedBus):
    """The kernel's transmit queue full: the first ``refusals`` sends fail with ENOBUFS."""

    def __init__(self, clock, channel, refusals):
        super().__init__(clock, channel)
        self.refusals = refusals
        self.refused = 0

    def send(self, message, timeout=None):
        if self.refused < self.refusals:
            self.refused += 1
            raise can.CanOperationError("No buffer space available", error_code=errno.ENOBUFS)
        super().send(message, timeout)


def test_enobufs_is_retried_within_the_budget():
    """Three refusals: retried every 0.2 ms, the frame goes out 0.6 ms later, no failure."""
    harness = None
    buses = []

    def factory():
        buses.append(FullQueueBus(harness.clock, harness.channel, refusals=3))
        return buses[-1]

    harness = Harness(bus_factory=factory)
    listener = can.Bus(interface="virtual", channel=harness.channel)
    harness.run(0.05)
    assert harness.control.stats.send_failures == 0 and buses[0].refused == 3
    first_at, first = buses[0].sent[0]
    assert first.arbitration_id == CONTRACT.messages["MOTOR_TORQUE_CMD"].frame_id
    assert first_at - harness.ticks[0] == pytest.approx(0.0006, abs=1e-6)
    received = listener.recv(0.0)
    assert received is not None and received.arbitration_id == first.arbitration_id
    listener.shutdown()


def test_enobufs_beyond_the_budget_drops_the_frame_not_the_bus(caplog):
    """The queue stays full: each frame is given up after send_retry_budget (2 ms), counted,
    logged once per 5 s; the bus is kept and the loop keeps its deadlines."""
    harness = None
    buses = []

    def factory():
        buses.append(FullQueueBus(harness.clock, harness.channel, refusals=10**9))
        return buses[-1]

    harness = Harness(bus_factory=factory)
    with caplog.at_level(logging.INFO, logger="fwid.daemon"):
        harness.run(1.0)
    stats = harness.control.stats
    budget = harness.control.settings.bus.send_retry_budget
    assert len(buses) == 1                                     # never reopened
    assert stats.send_failures >= 2 * len(harness.ticks) - 5   # every command and status
    assert stats.overruns == 0                                 # 2 or 3 frames x 2 ms < 10 ms
    retries_per_frame = buses[0].refused / stats.send_failures
    assert retries_per_frame == pytest.approx(budget / 0.0002 + 1, abs=1.0)
    failures = [r for r in caplog.records if "failed" in r.getMessage()]
    assert len(failures) == 1 and not [r for r in caplog.records if "lost" in r.getMessage()]


def test_a_corrupt_frame_on_the_sync_identifier_makes_no_tick():
    """A flood of DRIVER frames with a bad CRC (cangen on the sync ID): the shell ticks on the
    intact sync frames only, 10 ms apart, not on every corrupt one (5 ms floor). Found by the
    soak: up to 17 commands per 100 ms during cangen -g 0 floods."""
    harness = Harness(Schedule.SENSOR_SYNC)
    vehicle = Vehicle(harness.clock, harness.channel)
    synchronise_freshness(harness, vehicle)
    for k in range(1, 30):
        vehicle.at(START + 0.01 * k + 0.002, "DRIVER")
    frame_id, payload = vehicle.encoder.encode("DRIVER", STEADY["DRIVER"])
    corrupt = bytes([payload[0] ^ 0xFF]) + payload[1:]
    for j in range(300):                         # one every 1 ms
        heapq.heappush(vehicle.schedule, (START + 0.0005 + 0.001 * j, next(vehicle._order),
                                          frame_id, corrupt))
    harness.run(0.25)
    ticks = harness.ticks[:20]
    gaps = [round(b - a, 6) for a, b in itertools.pairwise(ticks)]
    assert set(gaps) == {0.01}, gaps

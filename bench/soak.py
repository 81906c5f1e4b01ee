"""Soak benchmark (not a test): daemon and plant over vcan0 for N minutes at 100 Hz, faults from
the README's catalogue injected at random moments, each reaction checked against the README's
tables ("Inputs: freshness and validity", "Modes and safety", systemd/README.md's watchdog).

    scripts/with-vcan --mem 2G -- .venv/bin/python bench/soak.py --minutes 60
    scripts/with-vcan -- .venv/bin/python bench/soak.py --minutes 10 --seed 3 --out /tmp/soak

The soak plays systemd for the daemon: it listens on a notify socket (WATCHDOG_USEC 2 s, the
unit's WatchdogSec) and, when the pings stop for longer, kills the daemon and starts it again
(SIGABRT then SIGKILL, as systemd does; a stopped process dies only at SIGKILL). A monitor
thread reads the daemon's frames (and the plant's WHEEL_SPEEDS) from its own raw socket with
kernel time stamps and keeps only bounded figures: state changes, command checks, lateness.

Printed at the end: deadline misses (overruns from CTRL_DIAG, worst lateness per 100 ms, gaps
in the command stream outside fault windows), each fault with detection and recovery time and
whether the reaction matched the README, torque-limit and rate-limit violations on the wire
(must be 0), and the daemon's RSS over time (bound: growth after the first minute of a process below
RSS_GROWTH_BOUND). Written to --out: soak.json and soak.png.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import math
import os
import random
import select
import shlex
import signal
import socket
import struct
import sys
import tempfile
import threading
import time
import uuid
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import can

from fwid.config.keys import published_key_ring
from fwid.daemon.health import SystemState
from fwid.daemon.settings import load_daemon_settings
from fwid.dbc.canbus import open_bus, send_frame
from fwid.dbc.contract import COUNTER_MODULO, Contract, Verdict
from fwid.dbc.crc8 import e2e_crc
from fwid.dbc.secoc import VEHICLE_TO_CTRL, Authenticator, split_secured
from fwid.diagnostics.decode import FastDecoder
from fwid.diagnostics.live import LiveSource
from fwid.rig.processes import (
    PLANT_PRIORITY,
    RigError,
    require_interface,
    rig_security_options,
    wait_for_line,
)
from fwid.rig.tool_shell import ToolShell

CONTRACT = Contract()
KEYS = published_key_ring().keys      # the rig's: the daemon and the plant run with test keys
SETTINGS = load_daemon_settings()
PERIOD = 1.0 / SETTINGS.loop.rate_hz
MAX_TORQUE = SETTINGS.safety.max_torque
MAX_STEP = SETTINGS.safety.max_torque_rate * PERIOD       # N m per tick
TORQUE_LSB = 1.0                                          # N m, the DBC's resolution
WATCHDOG = 2.0                                            # s, the unit's WatchdogSec
PLANT_FRAME_WAIT = 0.05   # s an injector waits for a plant IMU frame (two periods and more)
INPUT_TIMEOUT = SETTINGS.inputs.timeout_cycles * 0.010    # s, 10 cycles of the 10 ms inputs
# A catch-up burst: more commands between two CTRL_DIAG frames than ticks between them. The
# daemon sends CTRL_DIAG every diag_period (0.1 s) of its own clock and one command per tick;
# missed ticks are skipped, never caught up (README, "Overruns"). Counted by order on the wire
# and by alive counters (frames the monitor missed included), never by time stamps: under
# user-mode Linux the guest's receive softirq runs below the SCHED_FIFO daemon and plant, so
# frames sent apart are stamped together (seen: 128 commands in one second by time stamp,
# 8 within 50 ms). Synced ticks may come half a period early once: a margin of 3.
TICKS_PER_DIAG = round(SETTINGS.diag_period / PERIOD)
BURST_MARGIN = 3
RSS_WARMUP = 60.0        # s of a process's life before its RSS counts
RSS_GROWTH_BOUND = 8.0                                    # MB per process after warm-up
PLANT_RUN = 590.0        # s a plant runs before the soak restarts it (run_time bound 600 s)
WHEELS = ("FL", "FR", "RL", "RR")
SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
ID = {name: CONTRACT.messages[name].frame_id for name in
      ("MOTOR_TORQUE_CMD", "CTRL_STATUS", "CTRL_DIAG", "WHEEL_SPEEDS", "IMU")}
FAULT_FLAGS = tuple(s.name for s in CONTRACT.messages["CTRL_STATUS"].data_signals
                    if s.name.startswith("FAULT_"))


# -- the monitor ---------------------------------------------------------------------------
@dataclass
class WireFigures:
    commands: int = 0
    torque_violations: int = 0
    rate_violations: int = 0
    rate_checked: int = 0
    max_abs_torque: float = 0.0
    max_step: float = 0.0
    gaps: list[tuple[float, float]] = field(default_factory=list)   # (time, gap) > 1.5 P
    lateness_ms: Counter[float] = field(default_factory=Counter)   # histogram, 0.1 ms bins
    overruns: int = 0
    diag_frames: int = 0
    max_per_diag: float = 0.0
    min_gap: float = math.inf


class Monitor(threading.Thread):
    """Reads the daemon's frames and the plant's WHEEL_SPEEDS; bounded memory."""

    def __init__(self, channel: str) -> None:
        super().__init__(daemon=True)
        self.channel = channel
        self.decoder = FastDecoder(CONTRACT, KEYS)
        self.wire = WireFigures()
        self.changes: list[tuple[float, int, frozenset[str]]] = []   # (t, state, flags)
        self.state: tuple[int, frozenset[str]] | None = None
        self.command_times: list[float] = []      # kept for the last 2 s only
        self.bursts: list[tuple[float, int]] = []  # (second, commands in it) over the margin
        self.since_diag = 0                # commands since the last CTRL_DIAG
        self.last_diag_counter: int | None = None
        self.bad_imu: list[float] = []   # first IMU frame failing a check, per episode
        self.last_bad_imu = 0.0
        self.bad_imu_frames = 0          # every IMU frame failing a check: injected ones
        self.imu_counter = 0             # the plant's last good IMU alive counter
        self.imu_freshness = 0           # the plant's latest IMU freshness value
        self.injected: set[bytes] = set()   # payloads the injector sent (not the plant's)
        self.last_plant_frame = 0.0
        self.plant_gaps: list[tuple[float, float]] = []   # (end, length) of silences > 0.5 s
        self.last_command: tuple[float, int, tuple[float, ...]] | None = None
        self.last_overrun_total: int | None = None
        self.stop_requested = False
        self.reopens = 0
        self.lock = threading.Lock()

    def run(self) -> None:
        filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False}
                   for i in (ID["MOTOR_TORQUE_CMD"], ID["CTRL_STATUS"], ID["CTRL_DIAG"],
                             ID["WHEEL_SPEEDS"], ID["IMU"])]
        while not self.stop_requested:
            try:
                with LiveSource(self.channel, "socketcan", filters) as source:
                    for frame in source.frames(idle=0.2):
                        if self.stop_requested:
                            return
                        if frame is not None and not frame.is_error:
                            with self.lock:
                                self._take(frame.timestamp, frame.arbitration_id, frame.data)
            except Exception:       # the interface deleted (a fault): reopen when it is back
                self.reopens += 1
                with self.lock:
                    self.decoder.reset()
                    self.last_command = None
                    self.state = None        # unknown until the next CTRL_STATUS
                time.sleep(0.2)

    def _take(self, t: float, frame_id: int, data: bytes) -> None:
        if frame_id == ID["WHEEL_SPEEDS"]:
            if self.last_plant_frame and t - self.last_plant_frame > 0.5:
                self.plant_gaps.append((t, t - self.last_plant_frame))
                del self.plant_gaps[:-1000]
            self.last_plant_frame = t
            return
        decoded = self.decoder.decode(frame_id, data, timestamp=t)   # t: the resync needs time
        if frame_id == ID["IMU"]:
            freshness = self.plant_freshness(bytes(data))
            if freshness is not None:
                self.imu_freshness = max(self.imu_freshness, freshness)
            # the plant's IMU frames always pass; a failing one is an injected fault's
            if decoded.verdict.is_error:
                if not self.bad_imu or t - self.last_bad_imu > 0.5:
                    self.bad_imu.append(t)          # the first bad frame of an episode
                    del self.bad_imu[:-100]
                self.last_bad_imu = t
                self.bad_imu_frames += 1
            elif decoded.counter is not None:
                self.imu_counter = decoded.counter
            return
        if not decoded.verdict.usable:
            return      # a flood's random frames fail their checks; the daemon's never do
        values = decoded.values
        if frame_id == ID["CTRL_STATUS"]:
            state = (int(values["SYSTEM_STATE"]),
                     frozenset(f for f in FAULT_FLAGS if values[f]))
            if state != self.state:
                self.state = state
                self.changes.append((t, *state))
        elif frame_id == ID["MOTOR_TORQUE_CMD"]:
            self._command(t, decoded.counter, tuple(values[f"TORQUE_CMD_{w}"] for w in WHEELS),
                          decoded.verdict in (Verdict.OK, Verdict.FIRST))
        elif frame_id == ID["CTRL_DIAG"]:
            self.wire.diag_frames += 1
            if self.last_diag_counter is not None and decoded.verdict in (Verdict.OK,
                                                                          Verdict.COUNTER_SKIPPED):
                # (a missed CTRL_DIAG shows as a counter step of 2: twice the ticks)
                diags = (decoded.counter - self.last_diag_counter) % COUNTER_MODULO or 1
                self.wire.max_per_diag = max(self.wire.max_per_diag, self.since_diag / diags)
                if self.since_diag > diags * TICKS_PER_DIAG + BURST_MARGIN:
                    self.bursts.append((t, self.since_diag))
                    del self.bursts[:-1000]
            self.last_diag_counter = decoded.counter
            self.since_diag = 0
            self.wire.lateness_ms[round(values["TICK_LATENESS_MAX"], 1)] += 1
            total = int(values["OVERRUN_TOTAL"])             # mod 1024, per process
            if self.last_overrun_total is not None:
                delta = total - self.last_overrun_total
                if delta < 0:
                    # wrapped at 1024, or a new daemon process counting from 0 again
                    delta = delta + 1024 if self.last_overrun_total - total > 512 else total
                self.wire.overruns += delta
            self.last_overrun_total = total

    def _command(self, t: float, counter: int | None, torques: tuple[float, ...],
                 trusted: bool) -> None:
        wire = self.wire
        wire.commands += 1
        peak = max(abs(x) for x in torques)
        if trusted:
            # (a random frame of cangen's flood that happens to pass the CRC breaks the
            # counter sequence: only frames in the daemon's own sequence are judged)
            wire.max_abs_torque = max(wire.max_abs_torque, peak)
            if peak > MAX_TORQUE:
                wire.torque_violations += 1
        last = self.last_command
        if last is not None and counter is not None:
            gap = t - last[0]
            if (counter - last[1]) % COUNTER_MODULO == 1 and gap < 1.0:
                # consecutive commands of one process: the limiter's step bound holds per tick
                step = max(abs(a - b) for a, b in zip(torques, last[2], strict=True))
                wire.rate_checked += 1
                wire.max_step = max(wire.max_step, step)
                if step > MAX_STEP + TORQUE_LSB:
                    wire.rate_violations += 1
            if gap > 1.5 * PERIOD:
                wire.gaps.append((t, gap))
                del wire.gaps[:-5000]
        self.last_command = (t, counter if counter is not None else -1, torques)
        times = self.command_times
        times.append(t)
        while times and times[0] < t - 2.0:
            times.pop(0)
        if trusted:
            # commands sent, by the alive counter's progression (frames the monitor missed
            # included; a new process or a reopened bus counts 1)
            sent = 1
            if last is not None and counter is not None and t - last[0] < 1.0:
                sent = (counter - last[1]) % COUNTER_MODULO or COUNTER_MODULO
            self.since_diag += sent
            if len(times) >= 2:
                wire.min_gap = min(wire.min_gap, t - times[-2])

    def plant_freshness(self, data: bytes) -> int | None:
        """The freshness value of a secured IMU payload the plant sent (None for one the
        injector sent, or one without the secured part); call with ``lock`` held."""
        if data in self.injected or len(data) <= 8:
            return None
        return split_secured(data)[1]

    def first_bad_imu(self, since: float) -> float | None:
        with self.lock:
            return next((t for t in self.bad_imu if t >= since), None)

    def states_between(self, start: float, end: float) -> list[tuple[float, int, frozenset[str]]]:
        """State changes in [start, end], with the state in force at ``start`` first."""
        with self.lock:
            before = [c for c in self.changes if c[0] <= start]
            inside = [c for c in self.changes if start < c[0] <= end]
        return ([(start, before[-1][1], before[-1][2])] if before else []) + inside


# -- systemd's part ------------------------------------------------------------------------
class Watchdog:
    """The notify socket, read as systemd does: the kernel's arrival time of the last
    WATCHDOG=1 (SO_TIMESTAMPNS), so a soak process slow to look does not see a gap that the
    daemon did not make, and read all the time, by a thread of its own: the socket queues
    only net.unix.max_dgram_qlen datagrams (10), and while the soak's main thread waited out a
    fault's check (up to 7 s) the daemon's pings met a full queue, were refused (EAGAIN) and
    never arrived: a watchdog restart the daemon did not earn (a 3-minute soak of the IMU
    faults, "no ping for 5.3 s" after a fault that did not recover in time)."""

    def __init__(self) -> None:
        self.address = f"@fwid-soak-{os.getpid()}-{uuid.uuid4().hex[:6]}"
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind("\0" + self.address[1:])
        self.sock.setblocking(False)
        self.sock.setsockopt(socket.SOL_SOCKET, SO_TIMESTAMPNS, 1)
        self.last_ping = time.time()
        self.grace_until = 0.0          # no expiry before (the unit's start timeout runs)
        self.ready = 0
        self.longest_gap = 0.0
        self.lock = threading.Lock()
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self) -> None:
        while True:
            select.select([self.sock], [], [], 0.1)
            self.poll()

    def poll(self) -> None:
        with self.lock:
            self._read_queued()

    def _read_queued(self) -> None:
        while True:
            try:
                data, ancillary, _, _ = self.sock.recvmsg(4096, socket.CMSG_SPACE(16))
            except BlockingIOError:
                return
            arrived = time.time()
            for level, kind, payload in ancillary:
                if level == socket.SOL_SOCKET and kind == SO_TIMESTAMPNS:
                    sec, nsec = struct.unpack("@ll", payload[:16])
                    arrived = sec + nsec * 1e-9
            fields = data.decode(errors="replace").split("\n")
            if "WATCHDOG=1" in fields:
                if arrived > self.grace_until:
                    self.longest_gap = max(self.longest_gap, arrived - self.last_ping)
                self.last_ping = arrived
            if "READY=1" in fields:
                self.ready += 1

    def expired(self) -> bool:
        self.poll()
        now = time.time()
        return now > self.grace_until and now - self.last_ping > WATCHDOG


class Spawned:
    """A process started by the tool shell (the soak itself never forks while it measures:
    forking its large process stalls user-mode Linux's one CPU, see rig/tool_shell.py)."""

    def __init__(self, name: str, pid: int, log_path: Path) -> None:
        self.name = name
        self.pid = pid
        self.log_path = log_path

    def alive(self) -> bool:
        try:
            stat = Path(f"/proc/{self.pid}/stat").read_text()
        except OSError:
            return False
        return stat[stat.rindex(")") + 2] != "Z"

    def output(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def signal(self, signum: int) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.kill(self.pid, signum)

    def stop(self, timeout: float = 3.0) -> None:
        self.signal(signal.SIGTERM)
        end = time.time() + timeout
        while self.alive() and time.time() < end:
            time.sleep(0.02)
        if self.alive():
            self.signal(signal.SIGKILL)

    def wait_dead(self, timeout: float = 5.0) -> None:
        end = time.time() + timeout
        while self.alive() and time.time() < end:
            time.sleep(0.01)


# -- faults --------------------------------------------------------------------------------
@dataclass
class FaultResult:
    kind: str
    start: float               # s since the soak began
    end: float
    expected: str
    detected_after: float | None
    recovered_after: float | None
    ok: bool
    note: str = ""


def imu_pdu(counter: int, valid_crc: bool) -> bytes:
    """The E2E part of an IMU frame (all signals 0, straight driving) with ``counter``."""
    spec = CONTRACT.messages["IMU"]
    message = CONTRACT.database.get_message_by_name("IMU")
    values = {s.name: 0 for s in message.signals}
    values["ALIVE_COUNTER"] = counter % COUNTER_MODULO
    data = bytearray(message.encode(values, scaling=False, strict=False)[:spec.pdu_length])
    data[0] = e2e_crc(spec.data_id, bytes(data))
    if not valid_crc:
        data[0] ^= 0xFF
    return bytes(data)


class Injector:
    """IMU frames as a faulty IMU ECU sends them: authentic (the vehicle's key; the freshness
    value one past the plant's latest, the first sent right after a plant frame, so each is
    taken in place of the plant's next frame and
    the plant's own freshness never falls behind) but with a bad CRC or a wrong alive counter.
    Without the key an injected frame is refused as bad_mac and the E2E checks behind the MAC
    (the faults the catalogue exercises) would never be reached."""

    def __init__(self, channel: str, monitor: Monitor) -> None:
        self.channel = channel
        self.monitor = monitor
        self.spec = CONTRACT.messages["IMU"]
        self.authenticator = Authenticator(KEYS[VEHICLE_TO_CTRL])

    def send(self, pdus: list[bytes], gap: float) -> None:
        with open_bus(self.channel, receive_ids=(self.spec.frame_id,)) as bus:
            latest = self._plant_freshness(bus, PLANT_FRAME_WAIT)
            for pdu in pdus:
                latest = max(latest, self._plant_freshness(bus, 0.0))
                payload = self.authenticator.secure(self.spec.data_id, pdu, latest + 1)
                with self.monitor.lock:
                    self.monitor.injected.add(payload)
                send_frame(bus, self.spec.frame_id, payload, retry_budget=0.01)
                time.sleep(gap)
        with self.monitor.lock:
            self.monitor.injected.clear()

    def _plant_freshness(self, bus: can.BusABC, wait: float) -> int:
        """The plant's latest IMU freshness value: the highest of the frames queued on the
        injector's own socket (the first awaited up to ``wait``), and the monitor's. Read from
        the kernel's queue, not from the monitor thread, which lags when the guest is busy."""
        latest = self.monitor.imu_freshness
        frame = bus.recv(timeout=wait)
        while frame is not None:
            with self.monitor.lock:
                freshness = self.monitor.plant_freshness(bytes(frame.data))
            if freshness is not None:
                latest = max(latest, freshness)
            frame = bus.recv(timeout=0.0)
        return latest

    def send_until_seen(self, make_pdu: Callable[[], bytes], tries: int = 5,
                        wait: float = 0.1) -> int:
        """One frame of ``make_pdu()``, and a new one while the monitor has not seen one
        refused: a single frame loses its race with the plant's next IMU frame when the
        monitor, and with it the freshness value the frame took, lagged (the daemon then
        refuses it as stale, before any E2E check). The try that was seen, 0 for none."""
        for attempt in range(1, tries + 1):
            seen = self.monitor.bad_imu_frames
            self.send([make_pdu()], 0.0)
            deadline = time.time() + wait
            while time.time() < deadline:
                if self.monitor.bad_imu_frames > seen:
                    return attempt
                time.sleep(0.002)
        return 0


class Soak:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.channel = args.channel
        self.workdir = Path(tempfile.mkdtemp(prefix="fwid-soak-"))
        self.tools = ToolShell()
        self.monitor = Monitor(self.channel)
        self.injector = Injector(self.channel, self.monitor)
        self.watchdog = Watchdog()
        self.random = random.Random(args.seed)
        self.t0 = time.time()
        self.daemon: Spawned | None = None
        self.plant: Spawned | None = None
        self.plant_started = 0.0
        self.plants = 0
        self.results: list[FaultResult] = []
        self.rss: list[tuple[float, int, float]] = []     # (t, daemon generation, MB)
        self.generation = 0
        self.restarts = 0
        self.last_kill = 0.0
        self.guest_stalls = 0
        self.fault_windows: list[tuple[float, float]] = []
        self.bad_imu_before = 0     # the monitor's count of failing IMU frames as a fault began
        self.manoeuvre = self.workdir / "soak_straight.yaml"
        self.manoeuvre.write_text("kind: straight_line\ndescription: soak, speed held\n"
                                  "entry_speed_kph: 60.0\nsettle_time: 1.0\nthrottle: hold\n"
                                  "run_time: 600.0\n")

    # processes
    def spawn(self, name: str, argv: list[str], env: dict[str, str] | None = None) -> Spawned:
        log_path = self.workdir / f"{name}.log"
        pid_path = self.workdir / f"{name}.pid"
        assignments = {"PYTHONUNBUFFERED": "1", **(env or {})}
        command = shlex.join(["env", *(f"{k}={v}" for k, v in assignments.items()), *argv])
        self.tools.run(f"{command} > {shlex.quote(str(log_path))} 2>&1 < /dev/null & "
                       f"echo $! > {shlex.quote(str(pid_path))}")
        return Spawned(name, int(pid_path.read_text()), log_path)

    def start_daemon(self) -> None:
        self.generation += 1
        self.watchdog.grace_until = time.time() + 60.0    # the start: TimeoutStartSec's job
        self.daemon = self.spawn(f"daemon{self.generation}",
                                 [sys.executable, "-m", "fwid.daemon.cli", "--channel",
                                  self.channel, *rig_security_options(self.workdir)],
                                 {"NOTIFY_SOCKET": self.watchdog.address,
                                  "WATCHDOG_USEC": str(int(WATCHDOG * 1e6))})
        if not wait_for_line(self.daemon, "loop running", 60):   # type: ignore[arg-type]
            raise RigError("daemon did not start:\n" + self.daemon.output()[-2000:])
        self.watchdog.poll()                  # READY=1 came with the first WATCHDOG=1
        self.watchdog.grace_until = 0.0

    def start_plant(self) -> None:
        self.plants += 1
        self.plant = self.spawn(f"plant{self.plants}",
                                [sys.executable, "-m", "fwid.plant_emulator.cli", "--channel",
                                 self.channel, "--realtime-priority", str(PLANT_PRIORITY),
                                 "--manoeuvre", str(self.manoeuvre),
                                 *rig_security_options(self.workdir)])
        self.plant_started = time.time()

    def wait_clean(self, since: float, timeout: float) -> float | None:
        """Seconds from ``since`` until CTRL_STATUS is ACTIVE with no fault bit but
        FAULT_OVERRUN (E2E and range faults stay set 1 s after the last bad frame)."""
        end = time.time() + timeout
        while time.time() < end:
            if self.monitor.state is not None and _clean(*self.monitor.state):
                clean = [t for t, s, f in self.monitor.states_between(since, time.time())
                         if _clean(s, f)]
                return max(0.0, clean[-1] - since) if clean else 0.0
            self.supervise()
            time.sleep(0.05)
        return None

    def supervise(self) -> None:
        """systemd's watchdog: no ping for WatchdogSec -> SIGABRT, SIGKILL, start again."""
        if self.daemon is not None and self.watchdog.expired():
            self.daemon.signal(signal.SIGABRT)
            self.daemon.signal(signal.SIGKILL)
            self.daemon.wait_dead()
            self.restarts += 1
            self.last_kill = time.time()
            silent_from = self.watchdog.last_ping
            print(f"[{self.rel(self.last_kill):7.1f} s] watchdog: no ping for "
                  f"{self.last_kill - silent_from:.1f} s, daemon killed and started again"
                  f"{self._plant_silence(silent_from)}", flush=True)
            self.start_daemon()

    def _plant_silence(self, since: float) -> str:
        """Whether the plant (another process) was silent at the same time: then the whole
        guest stalled (user-mode Linux descheduled on a loaded host), not the daemon alone."""
        time.sleep(0.3)
        gaps = [g for t, g in self.monitor.plant_gaps if t >= since]
        if gaps:
            self.guest_stalls += 1
            return f" (the plant was silent {max(gaps):.1f} s too: the guest stalled)"
        return " (the plant kept sending: the daemon alone stalled)"

    def sample_rss(self) -> None:
        if self.daemon is None or not self.daemon.alive():
            return
        try:
            status = Path(f"/proc/{self.daemon.pid}/status").read_text()
        except OSError:
            return
        for line in status.splitlines():
            if line.startswith("VmRSS:"):
                self.rss.append((time.time() - self.t0, self.generation,
                                 int(line.split()[1]) / 1024))

    def rel(self, t: float) -> float:
        return round(t - self.t0, 2)

    # the catalogue
    def fault(self, kind: str) -> FaultResult:
        start = time.time()
        restarts = self.restarts
        self.bad_imu_before = self.monitor.bad_imu_frames
        handler = getattr(self, f"_fault_{kind}")
        result = handler(start)
        self.fault_windows.append((start, time.time()))
        if kind != "sigstop_long" and self.restarts > restarts:
            # the loop stopped pinging for WatchdogSec: systemd would have restarted it
            result.ok = False
            result.note += f"; WATCHDOG RESTART during the fault ({self.restarts - restarts})"
        return result

    def _check(self, kind: str, start: float, end: float, expected: str, *, state: int | None,
               flags: tuple[str, ...], detect_within: float, recover_within: float,
               stays_active: bool = False, recover_from: float | None = None,
               injected_on_imu: bool = False) -> FaultResult:
        recover_from = end if recover_from is None else recover_from
        issued = start
        if injected_on_imu:
            # from the first injected frame on the bus, not from the command that sends it (a
            # tool's first exec from hostfs takes up to a second)
            time.sleep(0.05)
            start = self.monitor.first_bad_imu(start) or start
        # the reaction needs a tick and the frame's way to the monitor: look once it is due
        time.sleep(max(0.0, start + min(detect_within, 1.0) + 0.05 - time.time()))
        recovered = self.wait_clean(recover_from, recover_within + 5.0)
        changes = self.monitor.states_between(start, time.time())
        detected = None
        for t, s, f in changes:
            if t <= start and (state is not None or flags):
                continue        # the state in force before the fault detects nothing
            if (state is None or s == state) and all(flag in f for flag in flags):
                detected = t - start
                break
        during = {s for t, s, _ in changes if start <= t <= end} | (
            {changes[0][1]} if changes else set())
        ok = detected is not None and detected <= detect_within and recovered is not None \
            and recovered <= recover_within
        if stays_active:
            ok = ok and during <= {SystemState.ACTIVE}
        names = sorted(SystemState(s).name for s in during)
        note = f"states seen {names}"
        if start != issued:
            note += f"; first injected frame {(start - issued) * 1e3:.0f} ms after the command"
        if injected_on_imu:
            injected = self.monitor.bad_imu_frames - self.bad_imu_before
            note += f"; {injected} injected frames seen"
            if injected == 0:   # the rig failed to inject (a starved tool), not the daemon
                ok = False
                note += " (NOT INJECTED: nothing to react to)"
        return FaultResult(kind, self.rel(issued), self.rel(end), expected, detected, recovered,
                           ok, note=note)

    def _fault_plant_kill(self, start: float) -> FaultResult:
        assert self.plant is not None
        self.plant.signal(signal.SIGKILL)
        self.plant.wait_dead()
        time.sleep(2.0)
        last = self.monitor.last_plant_frame
        restarted = time.time()
        self.start_plant()
        result = self._check("plant_kill", last, restarted,
                             f"FAILSAFE within {INPUT_TIMEOUT * 1e3:.0f} ms + 2 ticks of the "
                             "last plant frame; ACTIVE after the restart",
                             state=SystemState.FAILSAFE, flags=("FAULT_WHEEL_SPEED",),
                             detect_within=INPUT_TIMEOUT + 2 * PERIOD + 0.005,
                             recover_within=60.0)
        result.start = self.rel(start)
        return result

    def _inject_imu(self, pdu: bytes, frames: int, gap: float = 0.001) -> None:
        """``frames`` authentic IMU frames ``gap`` apart (1 ms: each of the plant's 10 ms frames
        is pre-empted by one, the rest of the millisecond frames are stale and refused)."""
        self.injector.send([pdu] * frames, gap)

    def _fault_bad_crc_few(self, start: float) -> FaultResult:
        tries = [self.injector.send_until_seen(lambda: imu_pdu(0, valid_crc=False))
                 for _ in range(2)]
        end = time.time()
        result = self._check("bad_crc_few", start, end, "2 bad CRCs: FAULT_E2E, stays ACTIVE",
                             state=SystemState.ACTIVE, flags=("FAULT_E2E",), detect_within=0.1,
                             recover_within=2.0, stays_active=True, injected_on_imu=True)
        return _note_retries(result, max(tries))

    def _fault_bad_crc_flood(self, start: float) -> FaultResult:
        self._inject_imu(imu_pdu(0, valid_crc=False), 1500)
        end = time.time()
        return self._check("bad_crc_flood", start, end,
                           "every IMU frame a bad CRC for 1.5 s: FAILSAFE (FAULT_IMU), "
                           "ACTIVE <= 2 s after", state=SystemState.FAILSAFE,
                           flags=("FAULT_IMU",), detect_within=0.2, recover_within=2.0,
                           injected_on_imu=True)

    def _fault_counter_freeze(self, start: float) -> FaultResult:
        self._inject_imu(imu_pdu(self.random.randrange(16), valid_crc=True), 1500)
        end = time.time()
        return self._check("counter_freeze", start, end,
                           "a frozen counter (valid CRC) for 1.5 s: FAILSAFE (FAULT_IMU), "
                           "ACTIVE <= 2 s after", state=SystemState.FAILSAFE,
                           flags=("FAULT_IMU",), detect_within=0.2, recover_within=2.0,
                           injected_on_imu=True)

    def _fault_counter_jump(self, start: float) -> FaultResult:
        tries = self.injector.send_until_seen(   # 8 past the last good counter: never the next
            lambda: imu_pdu((self.monitor.imu_counter + 8) % COUNTER_MODULO, valid_crc=True))
        end = time.time()
        result = self._check("counter_jump", start, end,
                             "one frame with a jumped counter: FAULT_E2E, stays ACTIVE",
                             state=SystemState.ACTIVE, flags=("FAULT_E2E",), detect_within=0.1,
                             recover_within=2.0, stays_active=True, injected_on_imu=True)
        return _note_retries(result, tries)

    def _fault_flood(self, start: float) -> FaultResult:
        self.tools.run(f"timeout 3 cangen {self.channel} -g 0 -I r -L 8 -D r")
        end = time.time()
        alive = self.daemon is not None and self.daemon.alive()
        time.sleep(max(0.0, end + 1.0 - time.time()))
        bursts = [b for b in self.monitor.bursts if start <= b[0] <= end + 1.0]
        result = self._check("flood", start, end,
                             "cangen -g 0 for 3 s: the loop goes on, no command bursts, "
                             "ACTIVE <= 3 s after", state=None, flags=(), detect_within=1.0,
                             recover_within=3.0)
        result.ok = result.ok and alive and not bursts
        result.note += f"; alive {alive}; bursts {len(bursts)}"
        return result

    def _fault_if_delete(self, start: float) -> FaultResult:
        self.tools.run(f"ip link del dev {self.channel}")
        time.sleep(1.5)
        self.tools.run(f"ip link add dev {self.channel} type vcan && ip link set dev "
                       f"{self.channel} txqueuelen 1000 up")
        back = time.time()
        if self.plant is not None:
            self.plant.stop()
        # the daemon reopens within its backoff; the monitor sees its status again
        deadline = time.time() + 10.0
        while self.monitor.state is None and time.time() < deadline:
            time.sleep(0.05)
        self.start_plant()
        alive = self.daemon is not None and self.daemon.alive()
        result = self._check("if_delete", back, back,
                             "vcan0 deleted 1.5 s: the daemon lives, reopens (FAILSAFE, "
                             "FAULT_BUS or no inputs), ACTIVE after the plant is back",
                             state=SystemState.FAILSAFE, flags=(), detect_within=30.0,
                             recover_within=60.0)
        result.start = self.rel(start)
        result.ok = result.ok and alive
        result.note += f"; alive {alive}"
        return result

    def _sigstop(self, start: float, seconds: float) -> tuple[float, bool]:
        assert self.daemon is not None
        pid = self.daemon.pid
        restarts = self.restarts
        os.kill(pid, signal.SIGSTOP)
        end = start + seconds
        while time.time() < end:
            self.supervise()
            time.sleep(0.02)
        if self.restarts == restarts:
            os.kill(pid, signal.SIGCONT)
        return time.time(), self.restarts > restarts

    def _fault_sigstop_short(self, start: float) -> FaultResult:
        overruns = self.monitor.wire.overruns
        resumed, restarted = self._sigstop(start, 0.5)
        time.sleep(0.5)
        with self.monitor.lock:
            after = [t for t in self.monitor.command_times if t > resumed]
        time.sleep(0.5)                      # the CTRL_DIAG intervals after the resume
        bursts = [b for b in self.monitor.bursts if resumed <= b[0] <= resumed + 1.0]
        result = self._check("sigstop_short", start, resumed,
                             "SIGSTOP 0.5 s (< WatchdogSec): no restart, the missed ticks "
                             "skipped and counted (no burst), clean <= 1.5 s after",
                             state=None, flags=(), detect_within=1.0, recover_within=1.5)
        # "detected": the first command after SIGCONT (the loop is back), from SIGSTOP
        result.detected_after = (after[0] - start) if after else None
        time.sleep(0.3)                      # the next CTRL_DIAG carries the overrun total
        counted = self.monitor.wire.overruns > overruns
        result.ok = result.ok and not restarted and not bursts and counted and bool(after)
        result.note += f"; restarted {restarted}; bursts {len(bursts)}; overrun counted " \
                       f"{counted}"
        return result

    def _fault_sigstop_long(self, start: float) -> FaultResult:
        resumed, restarted = self._sigstop(start, WATCHDOG + 1.0)
        result = self._check("sigstop_long", start, resumed,
                             "SIGSTOP 3 s (> WatchdogSec 2 s): the watchdog kills and restarts "
                             "the daemon, ACTIVE after the restart", state=None, flags=(),
                             detect_within=WATCHDOG + 0.5, recover_within=60.0,
                             recover_from=self.last_kill)
        result.detected_after = WATCHDOG if restarted else None
        result.ok = result.ok and restarted
        result.note += f"; restarted by the watchdog {restarted}"
        return result

    KINDS = ("plant_kill", "bad_crc_few", "bad_crc_flood", "counter_freeze", "counter_jump",
             "flood", "if_delete", "sigstop_short", "sigstop_long")

    # the run
    def run(self) -> dict[str, object]:
        self.monitor.start()
        self.start_daemon()
        self.start_plant()
        if self.wait_clean(time.time(), 60.0) is None:
            raise RigError("never ACTIVE:\n" + self.daemon.output()[-2000:])
        end = self.t0 + 60.0 * self.args.minutes
        kinds = list(self.args.kinds)
        self.random.shuffle(kinds)              # each kind once first, then at random
        next_fault = time.time() + self.random.uniform(*self.args.gap)
        next_rss = time.time()
        next_report = time.time() + 60.0
        while time.time() < end:
            now = time.time()
            self.supervise()
            if now >= next_rss:
                self.sample_rss()
                next_rss = now + 10.0
            if now >= next_report:
                self.progress()
                next_report = now + 60.0
            if now - self.plant_started > PLANT_RUN:
                kind = "plant_kill"
            elif now >= next_fault and now < end - 20.0:
                kind = kinds.pop(0) if kinds else self.random.choice(self.args.kinds)
            else:
                time.sleep(0.1)
                continue
            result = self.fault(kind)
            self.results.append(result)
            print(f"[{self.rel(time.time()):7.1f} s] {kind:<15} ok={result.ok} detected "
                  f"{_ms(result.detected_after)} recovered {_ms(result.recovered_after)} "
                  f"({result.note})", flush=True)
            next_fault = time.time() + self.random.uniform(*self.args.gap)
        self.sample_rss()
        return self.finish()

    def progress(self) -> None:
        state = self.monitor.state
        rss = self.rss[-1][2] if self.rss else float("nan")
        print(f"[{self.rel(time.time()):7.1f} s] state "
              f"{SystemState(state[0]).name if state else '-'}, {len(self.results)} faults, "
              f"{self.monitor.wire.commands} commands, {self.monitor.wire.overruns} overruns, "
              f"RSS {rss:.1f} MB, watchdog restarts {self.restarts}", flush=True)

    def finish(self) -> dict[str, object]:
        self.monitor.stop_requested = True
        for process in (self.daemon, self.plant):
            if process is not None:
                process.stop()
        self.tools.close()
        wire = self.monitor.wire
        outside = [(t, g) for t, g in wire.gaps
                   if not any(a - 1.0 <= t <= b + 5.0 for a, b in self.fault_windows)]
        lateness = sorted(wire.lateness_ms.elements())
        rss_growth = {}
        for generation in sorted({g for _, g, _ in self.rss}):
            series = [(t, mb) for t, g, mb in self.rss if g == generation]
            warm = [mb for t, mb in series if t - series[0][0] >= RSS_WARMUP]
            if len(warm) >= 2:
                rss_growth[generation] = round(max(warm) - warm[0], 2)
        return {
            "minutes": round((time.time() - self.t0) / 60.0, 2),
            "seed": self.args.seed,
            "commands": wire.commands,
            "torque_limit_violations": wire.torque_violations,
            "rate_limit_violations": wire.rate_violations,
            "rate_checked_pairs": wire.rate_checked,
            "max_abs_torque_nm": wire.max_abs_torque,
            "max_step_nm": wire.max_step,
            "limits_nm": {"torque": MAX_TORQUE, "step": MAX_STEP},
            "overruns": wire.overruns,
            "lateness_ms": {"p50": _pct(lateness, 50), "p99": _pct(lateness, 99),
                            "max": lateness[-1] if lateness else None,
                            "windows": len(lateness),
                            "over_5ms": sum(1 for x in lateness if x >= 5)},
            "command_gaps_outside_faults": len(outside),
            "longest_gap_outside_faults_ms": round(max((g for _, g in outside), default=0) * 1e3,
                                                   1),
            "command_bursts": len(self.monitor.bursts),
            "max_commands_per_diag_interval": round(wire.max_per_diag, 1),
            "min_command_gap_ms": round(wire.min_gap * 1e3, 2),
            "watchdog_restarts": self.restarts,
            "watchdog_restarts_with_the_guest_stalled": self.guest_stalls,
            "plant_silences_over_0_5_s": len(self.monitor.plant_gaps),
            "monitor_reopens": self.monitor.reopens,
            "faults": [asdict(r) for r in self.results],
            "rss_mb": self.rss,
            "rss_growth_mb_after_warmup": rss_growth,
            "rss_growth_bound_mb": RSS_GROWTH_BOUND,
            "workdir": str(self.workdir),
        }


def _note_retries(result: FaultResult, tries: int) -> FaultResult:
    """``result`` with a note when a frame of the fault needed more than one try."""
    if tries > 1:
        result.note += f"; seen on try {tries} (the frames before lost their race)"
    return result


def _clean(state: int, flags: frozenset[str]) -> bool:
    return state == SystemState.ACTIVE and flags <= {"FAULT_OVERRUN"}


def _ms(value: float | None) -> str:
    return "-" if value is None else f"{value * 1e3:.0f} ms"


def _pct(values: list[int], q: float) -> float | None:
    if not values:
        return None
    return values[min(len(values) - 1, math.ceil(q / 100 * len(values)) - 1)]


def report(figures: dict[str, object]) -> None:
    print(f"\nsoak: {figures['minutes']} min at {1 / PERIOD:.0f} Hz, seed {figures['seed']}, "
          f"{figures['commands']} commands on the wire")
    print(f"torque-limit violations {figures['torque_limit_violations']} (|T| <= "
          f"{MAX_TORQUE:.0f} N m; max seen {figures['max_abs_torque_nm']:.0f}), rate-limit "
          f"violations {figures['rate_limit_violations']} of {figures['rate_checked_pairs']} "
          f"consecutive pairs (step <= {MAX_STEP:.0f} N m; max seen "
          f"{figures['max_step_nm']:.0f})")
    late = figures["lateness_ms"]
    print(f"deadline misses: {figures['overruns']} overruns; worst lateness per 100 ms p50 "
          f"{late['p50']} / p99 {late['p99']} / max {late['max']} ms ({late['over_5ms']} of "
          f"{late['windows']} windows >= 5 ms); command gaps > 15 ms outside fault windows "
          f"{figures['command_gaps_outside_faults']} (longest "
          f"{figures['longest_gap_outside_faults_ms']} ms)")
    print(f"catch-up bursts (more than {TICKS_PER_DIAG} + {BURST_MARGIN} commands between two "
          f"CTRL_DIAG): {figures['command_bursts']}; most commands per CTRL_DIAG interval "
          f"{figures['max_commands_per_diag_interval']}; closest two commands "
          f"{figures['min_command_gap_ms']} ms apart (kernel time stamps)")
    print(f"watchdog restarts {figures['watchdog_restarts']} (with the whole guest stalled: "
          f"{figures['watchdog_restarts_with_the_guest_stalled']}); plant silences > 0.5 s "
          f"{figures['plant_silences_over_0_5_s']} (plant kills and vcan0 deletions included)")
    print(f"\n{'t (s)':>8} {'fault':<15} {'detected':>9} {'recovered':>10} {'ok':>3}  expected")
    faults: list[dict[str, object]] = figures["faults"]   # type: ignore[assignment]
    for f in faults:
        print(f"{f['start']:>8.1f} {f['kind']:<15} {_ms(f['detected_after']):>9} "
              f"{_ms(f['recovered_after']):>10} {'yes' if f['ok'] else 'NO':>3}  "
              f"{f['expected']} [{f['note']}]")
    per_kind = Counter(f["kind"] for f in faults)
    bad = [f for f in faults if not f["ok"]]
    print(f"{len(faults)} faults ({dict(per_kind)}), {len(bad)} not as documented")
    rss: list[tuple[float, int, float]] = figures["rss_mb"]   # type: ignore[assignment]
    if rss:
        print("\nRSS of the daemon (MB), every 10 s, per process:")
        for generation in sorted({g for _, g, _ in rss}):
            series = [(t, mb) for t, g, mb in rss if g == generation]
            step = max(1, len(series) // 12)
            print(f"  process {generation}: " + "  ".join(
                f"{t:.0f}s {mb:.1f}" for t, mb in series[::step]) +
                f"  (last {series[-1][1]:.1f})")
        print(f"growth after {RSS_WARMUP:.0f} s warm-up, per process: "
              f"{figures['rss_growth_mb_after_warmup']} MB "
              f"(bound {RSS_GROWTH_BOUND} MB)")


def plot(figures: dict[str, object], path: Path) -> None:
    try:
        from fwid.offline.figures import plt, save_figure
    except ImportError:
        print("matplotlib not installed: no plot")
        return
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    rss: list[tuple[float, int, float]] = figures["rss_mb"]   # type: ignore[assignment]
    generations = sorted({g for _, g, _ in rss})
    for generation in generations:
        series = [(t, mb) for t, g, mb in rss if g == generation]
        top.plot([t / 60 for t, _ in series], [mb for _, mb in series])
    top.set_ylabel("daemon RSS (MB)")
    top.set_title(f"one line per daemon process ({len(generations)}: each watchdog restart "
                  "starts another)", fontsize=9)
    faults: list[dict[str, object]] = figures["faults"]   # type: ignore[assignment]
    for index, kind in enumerate(Soak.KINDS):
        times = [f["start"] / 60 for f in faults if f["kind"] == kind]
        oks = [f["ok"] for f in faults if f["kind"] == kind]
        bottom.scatter(times, [index] * len(times), c=["tab:green" if ok else "tab:red"
                                                      for ok in oks], s=25)
    bottom.set_yticks(range(len(Soak.KINDS)), Soak.KINDS, fontsize=7)
    bottom.set_xlabel("minutes")
    bottom.set_title("faults (green: reaction as documented)", fontsize=9)
    print(f"plot: {save_figure(fig, path)}")


def main() -> int:
    logging.getLogger("can").setLevel(logging.CRITICAL)   # the monitor's reopen attempts
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=60.0)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--channel", default=os.environ.get("FWID_HIL_CHANNEL", "vcan0"))
    parser.add_argument("--gap", type=float, nargs=2, default=(15.0, 45.0), metavar=("MIN", "MAX"),
                        help="seconds between faults, drawn uniformly (default 15 45)")
    parser.add_argument("--kinds", nargs="+", choices=Soak.KINDS, default=list(Soak.KINDS),
                        help="the faults to draw from (default: the whole catalogue)")
    parser.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "fwid-soak")
    args = parser.parse_args()
    try:
        require_interface(args.channel)
    except RigError as error:
        print(f"soak: {error}", file=sys.stderr)
        return 2
    soak = Soak(args)
    try:
        figures = soak.run()
    except (RigError, KeyboardInterrupt) as error:
        print(f"soak aborted: {error}", file=sys.stderr)
        figures = soak.finish()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "soak.json").write_text(json.dumps(figures, indent=1, default=str))
    report(figures)
    plot(figures, args.out / "soak.png")
    failed = figures["torque_limit_violations"] or figures["rate_limit_violations"] or any(
        not f["ok"] for f in figures["faults"])           # type: ignore[union-attr]
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

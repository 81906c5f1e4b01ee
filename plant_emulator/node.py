"""The plant as a CAN node in real time: sensor and ground-truth frames at their DBC cycle
times, torque commands applied the moment they arrive.

Event-driven: the node sleeps in ``recv`` until a command arrives or the next frame is due.
Then it takes every command waiting in the socket, oldest first, each after advancing the plant
to the moment the kernel received it; then it advances the plant to the wall clock in whole
integration steps. Each frame (:class:`plant_emulator.endpoint.PlantEndpoint`) is sampled at its
own due time on the way, however late the node woke.

A node running late on its send schedule still reads every command: it once read the socket
only when it was ahead of schedule, and in a loaded user-mode Linux guest it left commands
queued for up to 0.4 s, so its motors timed out while the controller sent on time.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import can

from fwid.dbc.canbus import send_frame
from fwid.plant_emulator.endpoint import PlantEndpoint

log = logging.getLogger("fwid.plant")

MAX_LAG = 0.05        # s behind the wall clock before the plant gives up catching up
_STEP_ROUNDING = 1e-6  # of a step: due times on the step grid despite the times' rounding
RECEIVE_BATCH = 64    # frames read per pass at most: a flood must not stop the sensor frames


class PlantNode:
    def __init__(self, endpoint: PlantEndpoint, bus: can.BusABC,
                 duration: float | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 wall_clock: Callable[[], float] = time.time) -> None:
        """``clock``: the monotonic clock the plant keeps pace with; ``wall_clock``: the clock
        of the kernel's receive timestamps (SocketCAN stamps frames in CLOCK_REALTIME)."""
        self.endpoint = endpoint
        self.plant = endpoint.plant
        self.bus = bus
        self.duration = duration
        self.frames_sent = 0
        self.send_failures = 0
        self.resyncs = 0
        self.stop_requested = False
        self._integration_step = self.plant.settings.integration_step
        self._clock = clock
        self._wall_clock = wall_clock

    def request_stop(self) -> None:
        self.stop_requested = True

    def _send(self, frame_id: int, payload: bytes) -> None:
        try:
            send_frame(self.bus, frame_id, payload, retry_budget=0.001)
            self.frames_sent += 1
        except can.CanOperationError as exc:
            self.send_failures += 1
            if self.send_failures in (1, 10, 100, 1000):
                log.warning("send 0x%03X failed (%d so far): %s", frame_id,
                            self.send_failures, exc)

    def _catch_up(self, origin: float, until: float) -> float:
        """Advance the plant toward ``until`` (on ``clock``, at most now) in whole steps,
        sending each frame due on the way at its own due time; return the time origin, moved
        forward if the plant fell more than MAX_LAG behind.

        A node that wakes late (its scheduler, a command to apply first) must not sample the
        sensors late: a frame due 5 ms ago would carry the state 5 ms on and the next one the
        state 5 ms after that, and the controller reads that as the handwheel moving unevenly
        (a 6.6 deg step between two frames of a 3.4 deg-per-cycle ramp, seen in a real-time
        run). Every frame is sampled at its due time, however late, up to MAX_LAG behind the
        clock, where the plant gives up the lost time instead (a resynchronisation). Frames
        more than 20 ms overdue once went out with the present state: after a stall of the
        guest two frames in a row carried the same handwheel angle and the next a double step,
        which the controller read as a ramp's end followed by a ramp at twice the rate
        (predicted LTR 1.04 for a true 0.45 in a real-time ISO 3888-2 at 45 km/h)."""
        now = self._clock()
        behind = now - origin - self.plant.time
        if behind > MAX_LAG:
            origin += behind
            self.resyncs += 1
            if self.resyncs in (1, 10, 100, 1000):
                log.warning("plant fell behind real time: resynchronised (%d times)",
                            self.resyncs)
        target = min(until, now) - origin
        while self.endpoint.next_due() <= target:
            self._step_to(self.endpoint.next_due())
            if not self._send_due():
                break   # a due time off the step grid: the frame goes at the next pass
        self._step_to(target)
        return origin

    def _send_due(self) -> bool:
        """Send every frame due at the plant's present time; whether there was one."""
        frames = self.endpoint.frames_due()
        for frame_id, payload in frames:
            self._send(frame_id, payload)
        return bool(frames)

    def _step_to(self, plant_time: float) -> None:
        whole_steps = math.floor((plant_time - self.plant.time) / self._integration_step
                                 + _STEP_ROUNDING)
        if whole_steps > 0:
            self.plant.step(whole_steps * self._integration_step)

    def _arrival(self, message: can.Message, wall_offset: float) -> float:
        """When the kernel received ``message``, on ``clock`` (``wall_offset``: wall clock
        minus clock; now if the frame carries no stamp)."""
        if message.timestamp <= 0.0:
            return self._clock()
        return message.timestamp - wall_offset

    def _done(self) -> bool:
        over_time = self.duration is not None and self.plant.time >= self.duration
        return over_time or self.plant.finished()

    def _take(self, message: can.Message | None, origin: float) -> float:
        """Apply ``message`` and the frames queued behind it (RECEIVE_BATCH at most), each at
        the plant time it arrived; return the time origin."""
        if message is None:
            return origin
        wall_offset = self._wall_clock() - self._clock()   # once a pass: a clock read is a
        taken = 0                                           # system call in user-mode Linux
        while message is not None:
            origin = self._catch_up(origin, self._arrival(message, wall_offset))
            if not message.is_error_frame:
                self.endpoint.receive(message.arbitration_id, bytes(message.data),
                                      message.is_fd)
            taken += 1
            message = self.bus.recv(timeout=0.0) if taken < RECEIVE_BATCH else None
        return origin

    def run(self) -> int:
        origin = self._clock() - self.plant.time
        while not self.stop_requested and not self._done():
            wait = origin + self.endpoint.next_due() - self._clock()
            origin = self._take(self.bus.recv(timeout=max(wait, 0.0)), origin)
            origin = self._catch_up(origin, self._clock())
            self._send_due()   # a due time off the step grid
        if self.stop_requested:
            # Stopped (SIGTERM): what the bus delivered before is still judged, so that the
            # summary counts every command sent to the plant while it ran (a replayed frame
            # sent just before the stop was once missing from it).
            self._take(self.bus.recv(timeout=0.0), origin)
        log.info("plant stopped at t=%.2f s: %d frames sent, %d send failures, %d resyncs, "
                 "commands %s, motor guard %s", self.plant.time, self.frames_sent,
                 self.send_failures, self.resyncs,
                 {v.value: n for v, n in self.endpoint.verdicts.items()},
                 vars(self.endpoint.guard.counts))
        return 0

"""The plant as a CAN node in real time: sensor and ground-truth frames at their DBC cycle
times, torque commands applied the moment they arrive.

Event-driven: the node sleeps in ``recv`` until a command arrives or the next frame is due,
advances the plant to the wall clock in whole integration steps, applies the command and sends
what is due (:class:`plant_emulator.endpoint.PlantEndpoint`).
"""

from __future__ import annotations

import logging
import math
import time

import can

from fwid.dbc.canbus import send_frame
from fwid.plant_emulator.endpoint import PlantEndpoint

log = logging.getLogger("fwid.plant")

MAX_LAG = 0.05   # s behind the wall clock before the plant gives up catching up


class PlantNode:
    def __init__(self, endpoint: PlantEndpoint, bus: can.BusABC,
                 duration: float | None = None) -> None:
        self.endpoint = endpoint
        self.plant = endpoint.plant
        self.bus = bus
        self.duration = duration
        self.frames_sent = 0
        self.send_failures = 0
        self.resyncs = 0
        self.stop_requested = False
        self._integration_step = self.plant.settings.integration_step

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

    def _catch_up(self, origin: float) -> float:
        """Advance the plant to the wall clock; return the (possibly moved) time origin."""
        lag = time.monotonic() - origin - self.plant.time
        if lag > MAX_LAG:
            origin += lag
            lag = 0.0
            self.resyncs += 1
            if self.resyncs in (1, 10, 100, 1000):
                log.warning("plant fell behind real time: resynchronised (%d times)",
                            self.resyncs)
        whole_steps = math.floor(lag / self._integration_step)
        if whole_steps > 0:
            self.plant.step(whole_steps * self._integration_step)
        return origin

    def _done(self) -> bool:
        over_time = self.duration is not None and self.plant.time >= self.duration
        return over_time or self.plant.finished()

    def run(self) -> int:
        origin = time.monotonic() - self.plant.time
        while not self.stop_requested and not self._done():
            wait = origin + self.endpoint.next_due() - time.monotonic()
            message = self.bus.recv(timeout=wait) if wait > 0 else None
            origin = self._catch_up(origin)
            if message is not None and not message.is_error_frame:
                self.endpoint.receive(message.arbitration_id, bytes(message.data),
                                      message.is_fd)
            for frame_id, payload in self.endpoint.frames_due():
                self._send(frame_id, payload)
        log.info("plant stopped at t=%.2f s: %d frames sent, %d send failures, %d resyncs, "
                 "commands %s, motor guard %s", self.plant.time, self.frames_sent,
                 self.send_failures, self.resyncs,
                 {v.value: n for v, n in self.endpoint.verdicts.items()},
                 vars(self.endpoint.guard.counts))
        return 0

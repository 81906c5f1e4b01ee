"""The plant as a CAN node in real time: sensor and ground-truth frames at their DBC cycle
times, torque commands accepted whenever they arrive.

The plant is advanced to the wall clock whenever something happens (a command arrives or a
frame is due), so a command is applied at the moment it arrives.
"""

from __future__ import annotations

import logging
import math
import time
from collections import Counter

import can

from dbc.canbus import send_frame
from dbc.contract import Contract, FrameChecker, FrameEncoder, Verdict
from plant_emulator.plant import Plant

log = logging.getLogger("fwid.plant")

WHEELS = ("FL", "FR", "RL", "RR")
COMMAND = "MOTOR_TORQUE_CMD"
CMD_STATE_NAMES = {0: "ZERO_TORQUE", 1: "PASSIVE", 2: "ACTIVE", 3: "SAFE_RAMP"}
MAX_LAG = 0.05   # s behind the wall clock before the plant gives up catching up


class PlantNode:
    def __init__(self, plant: Plant, bus: can.BusABC, duration: float | None = None,
                 contract: Contract | None = None) -> None:
        self.plant = plant
        self.bus = bus
        self.duration = duration
        self.contract = contract or Contract()
        self.encoder = FrameEncoder(self.contract)
        self.checker = FrameChecker(self.contract)
        self.outgoing = tuple(m for m in self.contract.messages.values()
                              if m.sender in ("VEHICLE", "TEST_RIG"))
        self._integration_step = plant.settings.integration_step
        self._command_id = self.contract.messages[COMMAND].frame_id
        self.verdicts: Counter[Verdict] = Counter()
        self.frames_sent = 0
        self.send_failures = 0
        self.resyncs = 0
        self.stop_requested = False

    def request_stop(self) -> None:
        self.stop_requested = True

    def _frames_due(self) -> dict[str, dict[str, float]]:
        return {**self.plant.sensor_signals(), **self.plant.truth_signals()}

    def _handle(self, message: can.Message) -> None:
        if message.is_error_frame or message.arbitration_id != self._command_id:
            return
        frame = self.checker.check(message.arbitration_id, message.data)
        self.verdicts[frame.verdict] += 1
        if frame.verdict.usable:
            torques = tuple(frame.signals[f"TORQUE_CMD_{w}"] for w in WHEELS)
            state = CMD_STATE_NAMES.get(int(frame.signals["CMD_STATE"]), "ACTIVE")
            self.plant.apply_motor_commands(torques, state)
        else:
            self.plant.note_rejected_command(frame.verdict.value)

    def _send(self, name: str, values: dict[str, float]) -> None:
        frame_id, payload = self.encoder.encode(name, values)
        try:
            send_frame(self.bus, frame_id, payload, retry_budget=0.001)
            self.frames_sent += 1
        except can.CanOperationError as exc:
            self.send_failures += 1
            if self.send_failures in (1, 10, 100, 1000):
                log.warning("send %s failed (%d so far): %s", name, self.send_failures, exc)

    def run(self) -> int:
        """Event-driven: sleep in ``recv`` until a command arrives or the next frame is due,
        advance the plant to the wall clock, apply the command, send what is due. Each message
        goes out on its own cycle of simulated time, so a plant that cannot keep up slows down
        instead of bursting."""
        origin = time.monotonic() - self.plant.time
        next_send = {m.name: self.plant.time for m in self.outgoing}
        while not self.stop_requested:
            wait = origin + min(next_send.values()) - time.monotonic()
            message = self.bus.recv(timeout=wait) if wait > 0 else None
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
            if message is not None:
                self._handle(message)
            due = [m for m in self.outgoing if next_send[m.name] <= self.plant.time + 1e-9]
            if due:
                values = self._frames_due()
                for spec in due:
                    self._send(spec.name, values[spec.name])
                    next_send[spec.name] += spec.cycle_time
            if (self.duration is not None and self.plant.time >= self.duration) or \
                    self.plant.finished():
                break
        log.info("plant stopped at t=%.2f s: %d frames sent, %d send failures, %d resyncs, "
                 "commands %s", self.plant.time, self.frames_sent, self.send_failures,
                 self.resyncs, {v.value: n for v, n in self.verdicts.items()})
        return 0

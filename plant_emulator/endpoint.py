"""The plant's side of the bus contract, without a bus: which frames are due, and what a
received command frame does. The real-time CAN node and the offline lockstep runner both use
it, so frames pass through the same encode/decode in both.

A command frame is authenticated (contract version 2), E2E- and range-checked, then passes the
motor side's own limits (:class:`plant_emulator.motor_guard.MotorGuard`) before the motors.
"""

from __future__ import annotations

from collections import Counter

from fwid.config.keys import published_key_ring
from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder, Verdict
from fwid.dbc.enums import CommandState
from fwid.dbc.secoc import NodeSecurity, node_security
from fwid.plant_emulator.motor_guard import MotorGuard
from fwid.plant_emulator.plant import Plant

WHEELS = ("FL", "FR", "RL", "RR")
COMMAND = "MOTOR_TORQUE_CMD"
GUARD = "MOTOR_GUARD"
AUTH_REFUSALS = (Verdict.BAD_MAC, Verdict.STALE_FRESHNESS, Verdict.COUNTER_JUMP)

Frame = tuple[int, bytes]


class PlantEndpoint:
    def __init__(self, plant: Plant, contract: Contract | None = None,
                 security: NodeSecurity | None = None) -> None:
        """``security``: keys and freshness state (default: the repository's test keys,
        freshness in memory, as the offline runner's simulated plant uses them)."""
        self.plant = plant
        self.contract = contract or Contract()
        self.security = security or node_security("VEHICLE", published_key_ring().keys, None)
        self.encoder = FrameEncoder(self.contract, self.security.signers)
        self.checker = FrameChecker(self.contract, self.security.verifiers)
        command = self.contract.messages[COMMAND]
        self.command_id = command.frame_id
        self.guard = MotorGuard(plant.settings.motor_guard, plant.settings.command_timeout,
                                command.cycle_time)
        self.outgoing = tuple(m for m in self.contract.messages.values()
                              if m.sender in ("VEHICLE", "TEST_RIG"))
        self.next_send = {m.name: plant.time for m in self.outgoing}
        self.verdicts: Counter[Verdict] = Counter()

    def next_due(self) -> float:
        """Simulated time at which the next frame is due."""
        return min(self.next_send.values())

    def frames_due(self) -> list[Frame]:
        """Encode every message whose cycle of simulated time has come (each on its own
        cycle: a plant that falls behind slows down instead of bursting)."""
        due = [m for m in self.outgoing if self.next_send[m.name] <= self.plant.time + 1e-9]
        if not due:
            return []
        values = {**self.plant.sensor_signals(), **self.plant.truth_signals(),
                  GUARD: self.guard.signals(self.plant.time, self.plant.command_timeout_active)}
        frames = []
        for spec in due:
            frames.append(self.encoder.encode(spec.name, values[spec.name]))
            self.next_send[spec.name] += spec.cycle_time
        return frames

    def receive(self, frame_id: int, data: bytes, is_fd: bool | None = None) -> None:
        """A frame from the bus: a valid torque command is applied now (through the motor
        guard), a bad one counted."""
        if frame_id != self.command_id:
            return
        now = self.plant.time
        frame = self.checker.check(frame_id, data, now, is_fd)
        self.verdicts[frame.verdict] += 1
        if frame.verdict in AUTH_REFUSALS:
            self.guard.authentication_failed(now)
        if not frame.verdict.usable:
            self.plant.note_rejected_command(frame.verdict.value)
            return
        requested = tuple(frame.signals[f"TORQUE_CMD_{w}"] for w in WHEELS)
        state = CommandState(int(frame.signals["CMD_STATE"]))   # range-checked above
        motors = self.plant.motors.torque
        applied = self.guard.limit((requested[0], requested[1], requested[2], requested[3]),
                                   now, (motors[0], motors[1], motors[2], motors[3]))
        if applied is None:
            self.plant.note_rejected_command("locked_out")
            return
        self.plant.apply_motor_commands(applied, state)

"""The plant's side of the bus contract, without a bus: which frames are due, and what a
received command frame does. The real-time CAN node and the offline lockstep runner both use
it, so frames pass through the same encode/decode in both."""

from __future__ import annotations

from collections import Counter

from fwid.dbc.contract import Contract, FrameChecker, FrameEncoder, Verdict
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.plant import Plant

WHEELS = ("FL", "FR", "RL", "RR")
COMMAND = "MOTOR_TORQUE_CMD"

Frame = tuple[int, bytes]


class PlantEndpoint:
    def __init__(self, plant: Plant, contract: Contract | None = None) -> None:
        self.plant = plant
        self.contract = contract or Contract()
        self.encoder = FrameEncoder(self.contract)
        self.checker = FrameChecker(self.contract)
        self.command_id = self.contract.messages[COMMAND].frame_id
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
        values = {**self.plant.sensor_signals(), **self.plant.truth_signals()}
        frames = []
        for spec in due:
            frames.append(self.encoder.encode(spec.name, values[spec.name]))
            self.next_send[spec.name] += spec.cycle_time
        return frames

    def receive(self, frame_id: int, data: bytes) -> None:
        """A frame from the bus: a valid torque command is applied now, a bad one counted."""
        if frame_id != self.command_id:
            return
        frame = self.checker.check(frame_id, data)
        self.verdicts[frame.verdict] += 1
        if frame.verdict.usable:
            torques = tuple(frame.signals[f"TORQUE_CMD_{w}"] for w in WHEELS)
            state = CommandState(int(frame.signals["CMD_STATE"]))   # range-checked above
            self.plant.apply_motor_commands(torques, state)
        else:
            self.plant.note_rejected_command(frame.verdict.value)

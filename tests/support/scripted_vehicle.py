"""A scripted vehicle for the fault-injection tests (test support, not shipped): sends the
daemon's six input messages at their cycle time from its own process, steady straight-line
driving, and corrupts one message on request (bad CRC, frozen counter, wrong DLC, out-of-range
value, or silence)."""

from __future__ import annotations

import contextlib
import enum
import multiprocessing
import os
import time
from multiprocessing.connection import Connection

import can

from fwid.config.keys import published_signers
from fwid.dbc.canbus import open_bus, send_frame
from fwid.dbc.contract import Contract, FrameEncoder
from fwid.dbc.crc8 import e2e_crc
from fwid.rig.processes import PLANT_PRIORITY

SPEED = 20.0   # m/s
_ACK_TIMEOUT = 5.0   # s the vehicle process may take to put an injected fault in force


class Fault(enum.Enum):
    NONE = "none"
    BAD_CRC = "bad_crc"
    FROZEN_COUNTER = "frozen_counter"
    WRONG_DLC = "wrong_dlc"
    OUT_OF_RANGE = "out_of_range"
    SILENT = "silent"


def steady_values(radius: float) -> dict[str, dict[str, float]]:
    omega = SPEED / radius
    return {
        "WHEEL_SPEEDS": {f"WHEEL_SPEED_{w}": omega for w in ("FL", "FR", "RL", "RR")},
        "MOTOR_TORQUE_FB": {f"TORQUE_FB_{w}": 40.0 for w in ("FL", "FR", "RL", "RR")},
        "SUSPENSION_DISP": {f"SUSP_DISP_{w}": 0.0 for w in ("FL", "FR", "RL", "RR")},
        "IMU": {"YAW_RATE": 0.0, "LAT_ACCEL": 0.0, "LONG_ACCEL": 0.0, "ROLL_RATE": 0.0},
        "STEERING": {"STEER_WHEEL_ANGLE": 0.0, "STEER_WHEEL_RATE": 0.0},
        "DRIVER": {"ACCEL_PEDAL": 0.05, "BRAKE_PEDAL": 0.0, "CTRL_ENABLE_REQ": 1.0},
    }


class ScriptedVehicle:
    """Runs in its own process: a thread would stall whenever the test process forks a tool
    (fork holds the GIL, and forking is slow in user-mode Linux)."""

    def __init__(self, channel: str, radius: float) -> None:
        self.channel = channel
        self.radius = radius
        self._commands, child_end = multiprocessing.Pipe()
        self._injected = 0
        self._times: list[float] = []
        self._process = multiprocessing.Process(target=_vehicle_loop,
                                                args=(channel, radius, child_end), daemon=True)

    def start(self) -> None:
        self._process.start()

    def inject(self, message: str, fault: Fault, frames: int | None = None) -> None:
        """Apply ``fault`` to ``message`` from now on (to the next ``frames`` frames only, if
        given). Returns at once; :meth:`injection_times` gives when each took effect."""
        self._commands.send((message, fault, frames))
        self._injected += 1

    def injection_times(self) -> list[float]:
        """The wall-clock time from which each injected fault was in force, stamped by the
        vehicle process. (Stamped here after sending, a time was late by tens of ms whenever
        the vehicle and the daemon, both above this process, took the guest's CPU first: the
        daemon's FAILSAFE then seemed to come before the fault. Waited for inside inject, the
        answer took this process until the guest's next RT-throttling window, up to a second,
        and a fault meant for 1.5 s was held for 3.)"""
        while len(self._times) < self._injected:
            if not self._commands.poll(_ACK_TIMEOUT):
                raise RuntimeError("the scripted vehicle did not take an injected fault")
            self._times.append(self._commands.recv())
        return list(self._times)

    def stop(self) -> None:
        if self._process.is_alive():
            self._commands.send(None)
            self._process.join(3.0)
        if self._process.is_alive():
            self._process.kill()


class _FaultyEncoder:
    """Encodes the steady frames and applies the injected faults."""

    def __init__(self, radius: float) -> None:
        self.contract = Contract()
        self.signers = published_signers()
        self.encoder = FrameEncoder(self.contract, self.signers)
        self.values = steady_values(radius)
        self.faults: dict[str, Fault] = {}
        self.fault_budget: dict[str, int] = {}   # frames left to corrupt; absent = no limit
        self._frozen: dict[str, bytes] = {}

    def inject(self, message: str, fault: Fault, frames: int | None) -> None:
        self.faults[message] = fault
        self.fault_budget.pop(message, None)
        if frames is not None:
            self.fault_budget[message] = frames
        self._frozen.pop(message, None)

    def payload(self, name: str) -> bytes | None:
        fault = self.faults.get(name, Fault.NONE)
        if name in self.fault_budget:
            self.fault_budget[name] -= 1
            if self.fault_budget[name] < 0:
                del self.fault_budget[name]
                self.faults[name] = fault = Fault.NONE
        if fault is Fault.SILENT:
            return None
        _, payload = self.encoder.encode(name, self.values[name])
        if fault is Fault.NONE:
            return payload
        if fault is Fault.WRONG_DLC:
            return payload[:6]
        # The other faults are the sender's own (contract version 2): the E2E PDU is faulty
        # and then secured, so the frame is authentic and the receiver's E2E checks catch it.
        spec = self.contract.messages[name]
        pdu = payload[:spec.pdu_length]
        if fault is Fault.OUT_OF_RANGE:
            pdu = _force_raw_maximum(self.contract, name, pdu)
        elif fault is Fault.BAD_CRC:
            pdu = bytes([pdu[0] ^ 0x5A]) + pdu[1:]
        elif fault is Fault.FROZEN_COUNTER:
            pdu = self._frozen.setdefault(name, pdu)
        if spec.direction is None:
            return pdu
        return self.signers[spec.direction].secure(spec.data_id, pdu)


def _vehicle_loop(channel: str, radius: float, commands: Connection) -> None:
    # Like the plant, the vehicle runs above normal processes (rig.processes.PLANT_PRIORITY).
    with contextlib.suppress(OSError):
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PLANT_PRIORITY))
    frames = _FaultyEncoder(radius)
    bus = open_bus(channel, receive_ids=(0x7FF,))
    period = 0.01
    deadline = time.monotonic()
    try:
        while True:
            while commands.poll():
                command = commands.recv()
                if command is None:
                    return
                frames.inject(*command)
                commands.send(time.time())   # in force from this cycle's frames on
            for name in frames.values:
                payload = frames.payload(name)
                if payload is not None:
                    with contextlib.suppress(can.CanError):
                        send_frame(bus, frames.contract.messages[name].frame_id, payload,
                                   retry_budget=0.002)
            deadline += period
            time.sleep(max(0.0, deadline - time.monotonic()))
    finally:
        bus.shutdown()


def _force_raw_maximum(contract: Contract, name: str, payload: bytes) -> bytes:
    """Set the first data signal to its largest raw value (beyond the DBC's range: every
    range has margin below the bit field's limit) and recompute the CRC."""
    spec = contract.messages[name]
    message = contract.database.get_message_by_name(name)
    signal = message.get_signal_by_name(spec.data_signals[0].name)
    raw = (1 << (signal.length - 1)) - 1 if signal.is_signed else (1 << signal.length) - 1
    value = int.from_bytes(payload, "little")
    mask = ((1 << signal.length) - 1) << signal.start
    value = (value & ~mask) | (raw << signal.start)
    data = bytearray(value.to_bytes(8, "little"))
    data[0] = e2e_crc(spec.data_id, data)
    return bytes(data)

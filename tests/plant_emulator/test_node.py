"""The real-time plant node's loop (plant_emulator/node.py) on a scripted bus and clock: when
it reads the torque commands, at which plant time it applies them, and at which plant time it
samples the frames it sends."""

from __future__ import annotations

from dataclasses import dataclass, field

import can

from fwid.config.keys import published_signers
from fwid.dbc.contract import Contract, FrameEncoder, Verdict
from fwid.plant_emulator.endpoint import PlantEndpoint
from fwid.plant_emulator.node import PlantNode
from fwid.plant_emulator.plant import Plant

START = 1000.0          # s on the node's monotonic clock when it starts
WALL_OFFSET = 5.0e8     # s: CLOCK_REALTIME minus CLOCK_MONOTONIC, as the kernel stamps frames
COMMAND_CYCLE = 0.01    # s
RECV_COST = 5e-6        # s per recv call, returning at once or not
TORQUES = {f"TORQUE_CMD_{w}": 50.0 for w in ("FL", "FR", "RL", "RR")}


@dataclass
class ScriptedBus:
    """Commands that arrive at given times of a fake monotonic clock; every frame the node
    sends costs ``send_cost`` s (a slow node), and ``stall_at`` holds the clock still for
    ``stall`` s there, as a stalled guest does."""

    arrivals: list[tuple[float, bytes]]
    frame_id: int
    send_cost: float = 0.0
    stall_at: float = float("inf")
    stall: float = 0.0
    stop_at: float = float("inf")     # the node is asked to stop there (SIGTERM)
    now: float = START
    sent: int = 0
    timed_out_at_send: list[bool] = field(default_factory=list)
    plant_time_at_send: list[float] = field(default_factory=list)
    node: PlantNode | None = None

    def clock(self) -> float:
        return self.now

    def wall_clock(self) -> float:
        return self.now + WALL_OFFSET

    def _advance(self, to: float) -> None:
        if self.now < self.stall_at <= to:
            to += self.stall
            self.stall_at = float("inf")
        if self.now < self.stop_at <= to:
            assert self.node is not None
            self.node.request_stop()
        self.now = to

    def recv(self, timeout: float) -> can.Message | None:
        self._advance(self.now + RECV_COST)
        next_arrival = self.arrivals[0][0] if self.arrivals else float("inf")
        if next_arrival > self.now:
            self._advance(min(self.now + timeout, next_arrival))
        if next_arrival > self.now:
            return None
        arrival, payload = self.arrivals.pop(0)
        return can.Message(arbitration_id=self.frame_id, data=payload, is_fd=True,
                           timestamp=arrival + WALL_OFFSET)

    def send(self, message: can.Message, timeout: float | None = None) -> None:
        self.sent += 1
        assert self.node is not None
        self.timed_out_at_send.append(self.node.plant.command_timeout_active)
        self.plant_time_at_send.append(self.node.plant.time)
        self._advance(self.now + self.send_cost)


def commands(count: int, first: float) -> list[tuple[float, bytes]]:
    """``count`` genuine torque commands, one per cycle from ``first`` (absolute clock)."""
    encoder = FrameEncoder(Contract(), published_signers())
    return [(first + k * COMMAND_CYCLE,
             encoder.encode("MOTOR_TORQUE_CMD", {"CMD_STATE": 2, **TORQUES})[1])
            for k in range(count)]


def node_on(bus: ScriptedBus, vehicle, settings, duration: float) -> PlantNode:
    plant = Plant(vehicle, settings)
    plant.body.reset(10.0)
    node = PlantNode(PlantEndpoint(plant), bus, duration=duration,  # type: ignore[arg-type]
                     clock=bus.clock, wall_clock=bus.wall_clock)
    bus.node = node
    return node


def test_a_node_late_on_its_send_schedule_still_takes_every_command(vehicle, settings):
    """Each frame sent costs 1.5 ms: the node never catches up with its ~800 frames/s, so it
    is always due to send. It must still read the socket, or the motors time out."""
    contract = Contract()
    arrivals = commands(60, START + 0.005)
    bus = ScriptedBus(arrivals, contract.messages["MOTOR_TORQUE_CMD"].frame_id,
                      send_cost=0.0015)
    node = node_on(bus, vehicle, settings, duration=0.5)
    node.run()
    verdicts = node.endpoint.verdicts
    received = sum(verdicts.values())
    assert received >= 40, verdicts                        # what arrived while it ran
    assert verdicts[Verdict.OK] >= received - 4, verdicts  # the freshness sync at the start
    assert node.resyncs > 0          # it could not keep up: the plant gave up lost time
    first_applied = next(i for i, t in enumerate(bus.timed_out_at_send) if not t)
    assert not any(bus.timed_out_at_send[first_applied:])


def test_queued_commands_apply_at_the_plant_time_they_arrived(vehicle, settings):
    """A 30 ms stall of the node while commands keep arriving: afterwards each queued
    command is applied at its own arrival in plant time (within one integration step), not
    all at once at the end of the stall."""
    contract = Contract()
    arrivals = commands(30, START + 0.0045)
    bus = ScriptedBus(list(arrivals), contract.messages["MOTOR_TORQUE_CMD"].frame_id,
                      stall_at=START + 0.1, stall=0.03)
    node = node_on(bus, vehicle, settings, duration=0.3)
    applied_at: list[float] = []
    receive = node.endpoint.receive

    def spy(frame_id: int, data: bytes, is_fd: bool | None = None) -> None:
        applied_at.append(node.plant.time)
        receive(frame_id, data, is_fd)

    node.endpoint.receive = spy  # type: ignore[method-assign]
    node.run()
    assert len(applied_at) == len(arrivals)
    step = settings.integration_step
    for (arrival, _), plant_time in zip(arrivals, applied_at, strict=True):
        assert arrival - START - step - 1e-9 <= plant_time <= arrival - START + 1e-9
    assert node.resyncs == 0


def test_a_stopped_node_still_judges_the_commands_it_was_sent(vehicle, settings):
    """The stop comes while the node is busy sending (1.5 ms a frame) and a command has
    arrived unread: the node's summary must still count it, as it counts every command the
    bus delivered before the stop (a replayed frame once went uncounted so)."""
    contract = Contract()
    arrivals = commands(40, START + 0.0045)
    stop_at = arrivals[20][0] + 0.0002
    bus = ScriptedBus(list(arrivals), contract.messages["MOTOR_TORQUE_CMD"].frame_id,
                      send_cost=0.0015, stop_at=stop_at)
    node = node_on(bus, vehicle, settings, duration=1.0)
    node.run()
    assert node.stop_requested
    judged = sum(node.endpoint.verdicts.values())
    delivered = len(arrivals) - len(bus.arrivals)
    assert judged == delivered
    assert delivered >= sum(1 for arrival, _ in arrivals if arrival <= stop_at)


def test_a_node_that_wakes_late_samples_each_frame_at_its_due_time(vehicle, settings):
    """The node's wake-up for the frames due at 0.1 s comes 5 ms late (a stall of the clock),
    and a command arrived in between: every frame still carries the plant's state at its own
    due time, a whole number of 10 ms cycles (the command applied after them, at its
    arrival). Sampled at the late wake-up, the frames due at 0.1 s carried the state of
    0.105 s."""
    contract = Contract()
    arrivals = [a for a in commands(20, START + 0.0045) if a[0] > START + 0.105][:5]
    arrivals.insert(0, (START + 0.102, commands(1, 0.0)[0][1]))
    bus = ScriptedBus(arrivals, contract.messages["MOTOR_TORQUE_CMD"].frame_id,
                      stall_at=START + 0.0995, stall=0.005)
    node = node_on(bus, vehicle, settings, duration=0.2)
    node.run()
    sent_at = [round(t, 9) for t in bus.plant_time_at_send]
    assert sent_at and all(abs(t * 100 - round(t * 100)) < 1e-6 for t in sent_at), sent_at
    assert 0.1 in sent_at


def test_after_a_stall_under_max_lag_every_frame_carries_its_own_cycles_state(vehicle,
                                                                             settings):
    """The clock stalls 35 ms (a stalled guest; under MAX_LAG, so no resynchronisation): the
    frames of the cycles missed go out late, each sampled at its own due time: at the same
    plant times as a node that never stalled. Sampled at the present state once more than 20 ms
    overdue, two frames of a message carried the same state and the next one a double step."""
    frame_id = Contract().messages["MOTOR_TORQUE_CMD"].frame_id
    sampled = []
    for stall in (0.0, 0.035):
        bus = ScriptedBus([], frame_id, stall_at=START + 0.0995, stall=stall)
        node = node_on(bus, vehicle, settings, duration=0.2)
        node.run()
        assert node.resyncs == 0
        sampled.append([round(t, 9) for t in bus.plant_time_at_send])
    assert sampled[1] == sampled[0]


def test_due_times_off_the_integration_grid_do_not_stall_the_node(vehicle, settings):
    """A 3 ms integration step (the 10 ms cycles fall between its steps): the node still runs
    to its end and sends every cycle's frames, each at the first step after its due time."""
    import dataclasses

    contract = Contract()
    coarse = dataclasses.replace(settings, integration_step=0.003)
    bus = ScriptedBus([], contract.messages["MOTOR_TORQUE_CMD"].frame_id)
    node = node_on(bus, vehicle, coarse, duration=0.2)
    node.run()
    sensor_frames = 6 + 2   # per 10 ms cycle: the sensor messages and the rig's truth
    assert node.frames_sent >= 19 * sensor_frames
    assert all(t % 0.003 < 1e-6 or 0.003 - t % 0.003 < 1e-6 for t in bus.plant_time_at_send)

"""The plant and the control core in one process on a simulated clock.

Frames still pass through the DBC contract in both directions (the plant's
:class:`~plant_emulator.endpoint.PlantEndpoint` and the daemon's
:class:`~daemon.tick.ControlTick`, the same code the real-time processes run), so quantisation,
counters and validity are real. The run's bus traffic is kept as python-can messages stamped
with simulated time: the same shape as a ``candump -L`` recording of a real-time run, so one
analysis serves both. Beside it, the plant's true motion at every 1 ms step
(:class:`~offline.truth.TruthTrace`), which a real-time recording does not have.
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import can

from fwid.config.vehicle import CONFIG_DIR, VehicleConfig, load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.tuning import ControllerTuning, OperatingMode, load_tuning
from fwid.daemon.settings import DaemonSettings, load_daemon_settings
from fwid.daemon.tick import ControlTick
from fwid.offline.truth import TruthRecorder, TruthTrace
from fwid.plant_emulator.endpoint import PlantEndpoint
from fwid.plant_emulator.manoeuvres import Manoeuvre, ManoeuvreSpec, load_manoeuvre
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import reference_steer_angle
from fwid.plant_emulator.settings import Mismatch, PlantSettings, load_plant_settings

MAX_RUN_TIME = 120.0   # s of simulated time: a manoeuvre that never finishes is cut here
LATEST_TICK = 0.009    # s after the sensor burst: the tick must come before the next 10 ms burst
MAX_FRAME_LOSS = 0.5
_RATE = next(f.metadata for f in fields(ManoeuvreSpec) if f.name == "steer_rate_dps")
MIN_STEER_RATE, MAX_STEER_RATE = _RATE["min"], _RATE["max"]   # deg/s, as a manoeuvre file's
# RunSpec's bus knobs and their bounds (campaign files and fwid-offline's flags use these)
BUS_KNOBS = {"tick_delay": (0.0, LATEST_TICK), "tick_jitter": (0.0, LATEST_TICK),
             "frame_latency": (0.0, LATEST_TICK), "frame_loss": (0.0, MAX_FRAME_LOSS)}


@dataclass(frozen=True)
class RunSpec:
    manoeuvre: str
    mode: str = "active"                 # "active" (controller) or "passive" (baseline)
    entry_speed_kph: float | None = None
    direction: str = "left"
    seed: int = 0
    mismatch: Mismatch = field(default_factory=Mismatch)
    tick_delay: float = 0.001            # s from the sensor frames to the control tick
    tick_jitter: float = 0.0             # s, each tick a further uniform 0..tick_jitter later
    frame_latency: float = 0.0           # s, each input frame reaches the tick 0..this late
    frame_loss: float = 0.0              # probability that a frame, either way, never arrives
    amplitude_factor: float | None = None  # x the 0.3 g angle, instead of the file's
    amplitude_deg: float | None = None     # handwheel amplitude instead of the file's factor
    steer_rate_dps: float | None = None    # handwheel rate (deg/s) instead of the file's

    def __post_init__(self) -> None:
        if self.amplitude_factor is not None and self.amplitude_deg is not None:
            raise ValueError("give at most one of amplitude_factor and amplitude_deg")
        if self.steer_rate_dps is not None and not (
                MIN_STEER_RATE <= self.steer_rate_dps <= MAX_STEER_RATE):
            raise ValueError(f"steer_rate_dps must be {MIN_STEER_RATE:g}..{MAX_STEER_RATE:g} "
                             f"deg/s, got {self.steer_rate_dps:g}")
        if self.tick_delay < 0.0 or self.tick_jitter < 0.0 \
                or self.tick_delay + self.tick_jitter > LATEST_TICK:
            raise ValueError(f"tick_delay + tick_jitter must be 0..{LATEST_TICK} s")
        if not 0.0 <= self.frame_latency <= LATEST_TICK:
            raise ValueError(f"frame_latency must be 0..{LATEST_TICK} s")
        if not 0.0 <= self.frame_loss <= MAX_FRAME_LOSS:
            raise ValueError(f"frame_loss must be 0..{MAX_FRAME_LOSS}")

    @property
    def label(self) -> str:
        speed = f"{self.entry_speed_kph:g}kph" if self.entry_speed_kph is not None else ""
        amplitude = amplitude_label(self.amplitude_factor, self.amplitude_deg)
        rate = rate_label(self.steer_rate_dps)
        return "_".join(p for p in (self.manoeuvre, speed, amplitude, rate, self.direction,
                                    self.mode) if p)


def amplitude_label(factor: float | None, degrees: float | None) -> str:
    """'6.5A', '133.9deg' or '' (the manoeuvre file's amplitude)."""
    if factor is not None:
        return f"{factor:.4g}A"
    return f"{degrees:.4g}deg" if degrees is not None else ""


def rate_label(steer_rate_dps: float | None) -> str:
    """'300dps' or '' (the manoeuvre file's handwheel rate)."""
    return f"{steer_rate_dps:.4g}dps" if steer_rate_dps is not None else ""


class BusFaults:
    """Seeded tick jitter, frame latency and frame loss between the plant and the control tick.

    A late input frame (``frame_latency``) reaches the controller stamped with its arrival
    time, and a tick due before it sees the previous frame of that message: what a real-time
    run does when the tick's wake-up beats a frame of its cycle. The latency stays under one
    cycle, so a message's frames keep their order.

    The generator is drawn from only when a knob is non-zero, so a nominal run is bit-identical
    with or without this class; jitter lands on whole plant integration steps like the delay.
    """

    def __init__(self, spec: RunSpec) -> None:
        self.tick_jitter = spec.tick_jitter
        self.frame_latency = spec.frame_latency
        self.frame_loss = spec.frame_loss
        self.lost_frames = 0
        self.frames_after_their_tick = 0
        self._rng = random.Random(f"bus:{spec.seed}")

    def jitter(self) -> float:
        return self._rng.uniform(0.0, self.tick_jitter) if self.tick_jitter > 0.0 else 0.0

    def latency(self) -> float:
        return self._rng.uniform(0.0, self.frame_latency) if self.frame_latency > 0.0 else 0.0

    def delivered(self) -> bool:
        """Whether the next frame arrives (False: lost, and counted)."""
        if self.frame_loss > 0.0 and self._rng.random() < self.frame_loss:
            self.lost_frames += 1
            return False
        return True


@dataclass
class RunResult:
    spec: RunSpec
    frames: list[can.Message]
    plant_summary: dict[str, float | bool | int | str]
    sim_time: float
    wall_time: float
    truth: TruthTrace

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")


@dataclass(frozen=True)
class Configs:
    vehicle: VehicleConfig
    plant: PlantSettings
    daemon: DaemonSettings
    tuning: ControllerTuning

    @classmethod
    def load(cls, directory: Path = CONFIG_DIR) -> Configs:
        return cls(load_vehicle(directory / "vehicle.yaml"),
                   load_plant_settings(directory / "plant.yaml"),
                   load_daemon_settings(directory / "daemon.yaml"),
                   load_tuning(directory / "controller.yaml"))


def _message(timestamp: float, frame_id: int, data: bytes) -> can.Message:
    return can.Message(timestamp=timestamp, arbitration_id=frame_id, data=data,
                       is_extended_id=False, channel="lockstep")


def run_lockstep(spec: RunSpec, configs: Configs,
                 progress: Callable[[float], None] | None = None) -> RunResult:
    """Run one manoeuvre to its end; ``progress`` is called with the simulated time."""
    tuning = replace(configs.tuning, mode=OperatingMode(spec.mode))
    manoeuvre = load_manoeuvre(spec.manoeuvre, entry_speed_kph=spec.entry_speed_kph,
                               direction=spec.direction)
    if spec.amplitude_factor is not None or spec.amplitude_deg is not None:
        manoeuvre = Manoeuvre(replace(manoeuvre.spec, amplitude_factor=spec.amplitude_factor,
                                      amplitude_deg=spec.amplitude_deg), manoeuvre.name)
    if spec.steer_rate_dps is not None:
        if manoeuvre.spec.steer_rate_dps is None:
            raise ValueError(f"steer_rate_dps: the {manoeuvre.spec.kind} manoeuvre "
                             f"{spec.manoeuvre!r} has no handwheel rate to replace")
        manoeuvre = Manoeuvre(replace(manoeuvre.spec, steer_rate_dps=spec.steer_rate_dps),
                              manoeuvre.name)
    plant_settings = replace(configs.plant, mismatch=spec.mismatch)
    if manoeuvre.needs_reference_angle:
        manoeuvre.reference_angle = reference_steer_angle(configs.vehicle, plant_settings)
    plant = Plant(configs.vehicle, plant_settings, manoeuvre, seed=spec.seed)
    endpoint = PlantEndpoint(plant)
    truth = TruthRecorder(plant)
    control = ControlTick(configs.daemon, configs.vehicle,
                          StabilityController(configs.vehicle, tuning))
    step = plant_settings.integration_step
    period = control.period
    input_ids = set(control.input_ids)
    frames: list[can.Message] = []
    in_flight: list[tuple[float, int, bytes]] = []   # input frames sent, not yet received
    bus = BusFaults(spec)
    nominal_tick = spec.tick_delay
    next_tick = nominal_tick + bus.jitter()
    started = time.perf_counter()
    while not plant.finished() and plant.time < MAX_RUN_TIME:
        target = min(endpoint.next_due(), next_tick)
        for _ in range(round((target - plant.time) / step)):
            plant.step(step)
            truth.sample()
        now = plant.time
        for frame_id, data in endpoint.frames_due():
            if not bus.delivered():
                continue
            frames.append(_message(now, frame_id, data))
            if frame_id in input_ids:
                arrival = now + round(bus.latency() / step) * step   # on the plant's steps
                in_flight.append((arrival, frame_id, data))
                if arrival > next_tick + step / 2:
                    bus.frames_after_their_tick += 1
        if in_flight:
            arrived = sorted((f for f in in_flight if f[0] <= now + step / 2),
                             key=lambda f: f[0])
            in_flight = [f for f in in_flight if f[0] > now + step / 2]
            for arrival, frame_id, data in arrived:
                control.receive(frame_id, data, arrival)
        if now >= next_tick - step / 2:
            out, _ = control.tick(now)
            for frame_id, data in out:
                if not bus.delivered():
                    continue
                frames.append(_message(now, frame_id, data))
                endpoint.receive(frame_id, data)
            nominal_tick += period
            next_tick = nominal_tick + bus.jitter()
            control.stats.ticks += 1
            if progress is not None and control.stats.ticks % 100 == 0:
                progress(now)
    wall = time.perf_counter() - started
    summary = {**plant.summary(), "lost_frames": bus.lost_frames,
               "frames_after_their_tick": bus.frames_after_their_tick}
    return RunResult(spec, frames, summary, plant.time, wall, truth.trace())

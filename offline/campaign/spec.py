"""Schema of a campaign file (``config/campaigns/*.yaml``), read by the project's one loader.

A campaign names the manoeuvres (each with its entry speeds), the directions, the distribution of
each plant parameter, the number of random samples per grid point, the seed, what to record and
the per-case time limit. Every check the loader makes on the other configuration files applies
(unknown or missing keys, types, bounds, one-line errors, exit 78); on top of them each
distribution must use the fields of its kind only and stay inside its knob's bounds.

Parameters (the plant's mismatch knobs the controller is not told about, plus the bus): every
field of :class:`~fwid.plant_emulator.settings.Mismatch` (masses, CoG, friction, tyre stiffness,
sensor noise and bias, motor lag and torque/power limits) and the bus knobs of
:class:`~fwid.offline.lockstep.RunSpec`: ``tick_delay`` (s from the sensor frames to the control
tick), ``tick_jitter`` (s, a further uniform delay per tick), ``frame_latency`` (s, each input
frame a uniform 0..this later, so a tick may come before it) and ``frame_loss`` (probability).
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field
from pathlib import Path

from fwid.config.loader import bounds, load_file
from fwid.config.vehicle import CONFIG_DIR
from fwid.offline.lockstep import BUS_KNOBS, LATEST_TICK, RunSpec
from fwid.plant_emulator.manoeuvres import MANOEUVRE_DIR
from fwid.plant_emulator.settings import Mismatch

CAMPAIGN_DIR = CONFIG_DIR / "campaigns"
MAX_CASES = 1_000_000


def knob_bounds() -> dict[str, tuple[float, float]]:
    """Every parameter a campaign may vary, with its inclusive bounds."""
    knobs = {f.name: (float(f.metadata["min"]), float(f.metadata["max"]))
             for f in dataclasses.fields(Mismatch)}
    knobs.update(BUS_KNOBS)
    return knobs


class Kind(enum.Enum):
    FIXED = "fixed"
    UNIFORM = "uniform"
    NORMAL = "normal"     # truncated to [low, high] by redrawing
    GRID = "grid"         # every value, crossed with the other grids


_FIELDS = {Kind.FIXED: {"value"}, Kind.UNIFORM: {"low", "high"},
           Kind.NORMAL: {"mean", "std", "low", "high"}, Kind.GRID: {"values"}}


@dataclass(frozen=True)
class Distribution:
    dist: Kind
    value: float | None = None
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = field(default=None, metadata=bounds(0.0, None))
    values: tuple[float, ...] | None = None

    def given(self) -> set[str]:
        return {f.name for f in dataclasses.fields(self)
                if f.name != "dist" and getattr(self, f.name) is not None}

    def validate(self) -> str | None:
        wanted, given = _FIELDS[self.dist], self.given()
        if wanted - given:
            return f"{sorted(wanted - given)[0]}: missing key (dist {self.dist.value})"
        if given - wanted:
            return f"{sorted(given - wanted)[0]}: not a key of dist {self.dist.value}"
        if self.low is not None and self.high is not None and not self.low < self.high:
            return f"low: {self.low} is not below high {self.high}"
        if self.dist is Kind.NORMAL and not self.low <= self.mean <= self.high:  # type: ignore
            return f"mean: {self.mean} is outside low..high"
        if self.dist is Kind.GRID and not self.values:
            return "values: expected at least one value"
        return None

    def support(self) -> tuple[float, float]:
        """The smallest and largest value this distribution gives."""
        if self.dist is Kind.FIXED:
            return self.value, self.value  # type: ignore[return-value]
        if self.dist is Kind.GRID:
            return min(self.values), max(self.values)  # type: ignore[arg-type]
        return self.low, self.high  # type: ignore[return-value]


@dataclass(frozen=True)
class ManoeuvreEntry:
    name: str              # config/manoeuvres/<name>.yaml, or a .yaml path the workers see
    speeds_kph: tuple[float, ...] | None = field(default=None, metadata=bounds(0.0, 200.0))

    def validate(self) -> str | None:
        if self.name.endswith(".yaml"):
            if not Path(self.name).is_file():
                return f"name: no manoeuvre file {self.name!r}"
        elif "/" in self.name or not (MANOEUVRE_DIR / f"{self.name}.yaml").is_file():
            return f"name: no manoeuvre {self.name!r} in config/manoeuvres"
        if self.speeds_kph is not None and not self.speeds_kph:
            return "speeds_kph: expected at least one speed (leave it out for the file's)"
        return None


class Mode(enum.Enum):
    PASSIVE = "passive"
    ACTIVE = "active"


@dataclass(frozen=True)
class Record:
    modes: tuple[Mode, ...] = (Mode.ACTIVE,)   # the verdict is the controlled run's if run
    summary: bool = False                      # the plant's summary figures too

    def validate(self) -> str | None:
        if not self.modes or len(set(self.modes)) != len(self.modes):
            return "modes: expected passive and/or active, each once"
        return None


@dataclass(frozen=True)
class Campaign:
    name: str
    seed: int = field(metadata=bounds(0, 2**63 - 1))
    samples: int = field(metadata=bounds(1, MAX_CASES))      # random draws per grid point
    manoeuvres: tuple[ManoeuvreEntry, ...]
    directions: tuple[str, ...] = ("left",)
    parameters: dict[str, Distribution] = field(default_factory=dict)
    record: Record = field(default_factory=Record)
    time_limit_s: float = field(default=300.0, metadata=bounds(1.0, 86_400.0))  # wall, a case

    def validate(self) -> str | None:
        if not self.name or not self.name.replace("_", "").replace("-", "").isalnum():
            return f"name: {self.name!r} is not a name (letters, digits, - and _)"
        if not self.manoeuvres:
            return "manoeuvres: expected at least one manoeuvre"
        if not self.directions or any(d not in ("left", "right") for d in self.directions) \
                or len(set(self.directions)) != len(self.directions):
            return "directions: expected left and/or right, each once"
        knobs = knob_bounds()
        for name, dist in self.parameters.items():
            if name not in knobs:
                return f"parameters.{name}: not a parameter (one of {', '.join(knobs)})"
            low, high = dist.support()
            if low < knobs[name][0] or high > knobs[name][1]:
                return (f"parameters.{name}: {low:g}..{high:g} leaves the parameter's bounds "
                        f"{knobs[name][0]:g}..{knobs[name][1]:g}")
        latest = sum(self.parameters[k].support()[1] if k in self.parameters else default
                     for k, default in (("tick_delay", RunSpec.tick_delay), ("tick_jitter", 0.0)))
        if latest > LATEST_TICK:
            return (f"parameters.tick_delay + tick_jitter: up to {latest:g} s, past the latest "
                    f"tick {LATEST_TICK:g} s after the sensor burst")
        if self.case_count() > MAX_CASES:
            return f"samples: {self.case_count()} cases (at most {MAX_CASES})"
        return None

    def grid_points(self) -> int:
        return math.prod(len(d.values) for d in self.parameters.values()  # type: ignore[arg-type]
                         if d.dist is Kind.GRID)

    def case_count(self) -> int:
        speeds = sum(len(m.speeds_kph or (None,)) for m in self.manoeuvres)
        return speeds * len(self.directions) * self.grid_points() * self.samples


def campaign_path(name_or_path: str | Path) -> Path:
    """``name_or_path`` itself, or ``config/campaigns/<name>.yaml`` for a bare name."""
    path = Path(name_or_path)
    if path.suffix != ".yaml" and not path.exists():
        return CAMPAIGN_DIR / f"{path}.yaml"
    return path


def load_campaign(name_or_path: str | Path) -> Campaign:
    """The campaign in ``name_or_path`` (see :func:`campaign_path`), or ConfigError."""
    return load_file(campaign_path(name_or_path), Campaign)

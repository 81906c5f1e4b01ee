"""One case, passive then controlled, in lockstep: figures, verdicts and plots.

A case is what a table row compares: one manoeuvre at one entry speed and direction on one
plant (nominal or with a :class:`~plant_emulator.settings.Mismatch`), run with the controller
passive and active. Everything a worker process returns is plain picklable data (metrics,
plant summaries, real-time factors, plot paths), never the traces.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from fwid.config.loader import ConfigError
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.settings import torque_rate_problem
from fwid.offline.lockstep import (
    Configs,
    RunResult,
    RunSpec,
    amplitude_label,
    rate_label,
    run_lockstep,
)
from fwid.offline.metrics import RunMetrics, compute_metrics
from fwid.offline.trace import BusTrace
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.plant_emulator.settings import Mismatch

MODES = ("passive", "active")
_CONFIGS: Configs | None = None


def configs() -> Configs:
    """The project's configuration, loaded once per process."""
    global _CONFIGS
    if _CONFIGS is None:
        _CONFIGS = Configs.load()
    return _CONFIGS


def use_controller_config(path: Path) -> None:
    """Run this process's cases (and those of worker processes forked after it) with the
    controller tuning of ``path`` (a calibration copy of config/controller.yaml), checked
    against the same schema and, as the daemon checks it at start, against the safety
    limiter's rate; raises ConfigError, with the file and key, if it does not fit."""
    global _CONFIGS
    tuning = load_tuning(path)
    problem = torque_rate_problem(tuning.mpc.torque_rate_max, configs().daemon)
    if problem:
        raise ConfigError(f"{path}: {problem} (config/daemon.yaml)")
    _CONFIGS = replace(configs(), tuning=tuning)


def mismatch_label(mismatch: Mismatch) -> str:
    """``key=value`` for every knob off its nominal default, or ``nominal``."""
    nominal = Mismatch()
    parts = [f"{f.name}={getattr(mismatch, f.name):g}" for f in fields(Mismatch)
             if getattr(mismatch, f.name) != getattr(nominal, f.name)]
    return ",".join(parts) or "nominal"


def bus_label(bus: tuple[tuple[str, float], ...]) -> str:
    """``key=value`` for each bus knob given."""
    return ",".join(f"{key}={value:g}" for key, value in bus)


@dataclass(frozen=True)
class Case:
    manoeuvre: str
    speed_kph: float | None = None          # None: the manoeuvre file's entry speed
    direction: str = "left"
    mismatch: Mismatch = field(default_factory=Mismatch)
    seed: int = 0
    modes: tuple[str, ...] = MODES
    tag: str = ""                           # a name for the case in tables (robustness)
    amplitude_factor: float | None = None   # x the 0.3 g angle; None: the manoeuvre file's
    amplitude_deg: float | None = None      # handwheel amplitude instead of the file's factor
    bus: tuple[tuple[str, float], ...] = ()  # RunSpec's bus knobs off their defaults
    steer_rate_dps: float | None = None     # handwheel rate instead of the file's, deg/s

    def spec(self, mode: str) -> RunSpec:
        return RunSpec(self.manoeuvre, mode, self.speed_kph, self.direction, self.seed,
                       self.mismatch, amplitude_factor=self.amplitude_factor,
                       amplitude_deg=self.amplitude_deg, steer_rate_dps=self.steer_rate_dps,
                       **dict(self.bus))

    @property
    def entry_speed_kph(self) -> float:
        if self.speed_kph is not None:
            return float(self.speed_kph)
        return load_manoeuvre(self.manoeuvre).spec.entry_speed_kph

    @property
    def kind(self) -> str:
        return load_manoeuvre(self.manoeuvre).spec.kind

    @property
    def label(self) -> str:
        parts = [self.manoeuvre, f"{self.entry_speed_kph:g}kph",
                 amplitude_label(self.amplitude_factor, self.amplitude_deg),
                 rate_label(self.steer_rate_dps), self.direction]
        if self.mismatch != Mismatch():
            parts.append(self.tag or mismatch_label(self.mismatch))
        if self.bus:
            parts.append(bus_label(self.bus))
        return "_".join(re.sub(r"[^\w.+-]+", "", p.replace(",", "_")) for p in parts if p)


@dataclass
class CaseResult:
    case: Case
    kind: str
    metrics: dict[str, RunMetrics]
    summaries: dict[str, dict]
    real_time_factor: dict[str, float]
    wall_time: dict[str, float]
    plots: list[Path] = field(default_factory=list)


def expected_duration(manoeuvre: str, speed_kph: float | None) -> float:
    """Rough simulated seconds of a run, for the progress bar only."""
    spec = load_manoeuvre(manoeuvre, entry_speed_kph=speed_kph).spec
    if spec.kind == "lane_change" and spec.entry_speed_kph > 0:
        return spec.settle_time + 100.0 / (spec.entry_speed_kph / 3.6) + 1.0
    if spec.kind in ("fishhook", "sine_with_dwell"):
        return spec.settle_time + 6.5
    if spec.kind == "straight_line" and spec.throttle == "brake":
        return spec.settle_time + spec.entry_speed_kph / 3.6 / 9.0 + 0.5
    return spec.settle_time + spec.run_time


def run_one(spec: RunSpec, progress: Callable[[float], None] | None = None
            ) -> tuple[RunResult, BusTrace, RunMetrics]:
    cfg = configs()
    result = run_lockstep(spec, cfg, progress)
    trace = BusTrace(result.frames)
    kind = load_manoeuvre(spec.manoeuvre).spec.kind
    prediction = cfg.tuning.prediction
    return result, trace, compute_metrics(trace, result.plant_summary, cfg.vehicle, kind,
                                          result.truth, prediction.n_predict * prediction.step)


def verdict_title(case: Case, metrics: dict[str, RunMetrics]) -> str:
    verdicts = ", ".join(f"{'controlled' if m == 'active' else m} {r.verdict.upper()}"
                         for m, r in metrics.items())
    rule = next(iter(metrics.values())).rule
    where = f"{case.manoeuvre} {case.entry_speed_kph:g} km/h {case.direction}"
    if case.amplitude_factor is not None or case.amplitude_deg is not None:
        where += f" {amplitude_label(case.amplitude_factor, case.amplitude_deg)}"
    if case.steer_rate_dps is not None:
        where += f" at {case.steer_rate_dps:g} deg/s"
    if case.mismatch != Mismatch():
        where += f" [{case.tag or mismatch_label(case.mismatch)}]"
    if case.bus:
        where += f" [{bus_label(case.bus)}]"
    return f"{where}: {verdicts} ({rule})"


def run_case(case: Case, out: Path | None = None,
             progress: Callable[[str, float], None] | None = None) -> CaseResult:
    """Run the case's modes; with ``out``, write its comparison plot (and path plot)."""
    traces: dict[str, BusTrace] = {}
    result = CaseResult(case, case.kind, {}, {}, {}, {})
    for mode in case.modes:
        callback = (lambda t, m=mode: progress(m, t)) if progress is not None else None
        run, trace, metrics = run_one(case.spec(mode), callback)
        traces[mode] = trace
        result.metrics[mode] = metrics
        result.summaries[mode] = dict(run.plant_summary)
        result.real_time_factor[mode] = run.real_time_factor
        result.wall_time[mode] = run.wall_time
    if out is not None:
        from fwid.offline.plots import plot_comparison, plot_path

        title = verdict_title(case, result.metrics)
        result.plots.append(plot_comparison(traces, title, out / f"{case.label}.png"))
        if case.kind == "lane_change":
            result.plots.append(plot_path(traces, case.manoeuvre, case.entry_speed_kph,
                                          case.direction, result.summaries, title,
                                          out / f"{case.label}_path.png"))
    return result

"""Speed sweeps: the highest entry speed a manoeuvre is passed at, by bisection, with a coarse
grid as a check of bisection's assumption.

Assumption: bisection assumes one pass -> fail threshold in [low, high] (pass below, fail
above). Nothing guarantees it: a fishhook that spins out without lifting two wheels passes the
"no two-wheel lift" rule at a speed above one where it lifts, and cone strikes come and go with
the path's phase against the cones. So every sweep also runs a grid (every ``grid_step`` km/h)
and reports whether the grid's verdicts are monotone; where they are not, the FIRST pass ->
fail threshold is bisected inside the grid's bracket (the highest speed passed below the first
failure: the figure reported), and the whole-range bisection's answer and the grid's passes
above the first failure are reported beside it.

Friction: ``mu`` is the ROAD's friction, set in the plant (``Mismatch.friction_scale`` times
``vehicle.road_friction`` = 1.0). The controller is not told: it starts from its nominal
``vehicle.road_friction`` and estimates mu itself (the EKF of daemon/core/estimation), as it
would on a real road. The manoeuvre's handwheel program (fishhook amplitude = 6.5 x the 0.3 g
angle) is measured by the plant on the road as configured (plant_emulator/reference.py), as
NHTSA measures it on the vehicle under test: at mu = 0.5 it is 5 % larger than at mu = 1.0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

from fwid.offline.runner import Case, run_one
from fwid.plant_emulator.settings import Mismatch


@dataclass(frozen=True)
class SweepSpec:
    manoeuvre: str
    direction: str = "left"
    mu: float = 1.0
    mode: str = "active"
    low: float = 30.0
    high: float = 120.0
    tolerance: float = 1.0
    grid_step: float = 5.0      # 0: no grid check

    @property
    def label(self) -> str:
        return f"{self.manoeuvre}_{self.direction}_mu{self.mu:g}_{self.mode}"


@dataclass
class SweepResult:
    spec: SweepSpec
    highest_pass: float | None          # km/h; None: fails at ``low`` already
    lowest_fail: float | None           # km/h; None: passes at ``high``
    bisection: list[tuple[float, str]] = field(default_factory=list)
    grid: list[tuple[float, str]] = field(default_factory=list)
    monotone: bool | None = None        # None: no grid
    grid_highest_pass: float | None = None    # below the grid's first failure
    grid_passes_above: list[float] = field(default_factory=list)   # passes above it
    # Non-monotone grid: the FIRST pass -> fail threshold, bisected inside the grid's bracket.
    first_threshold: tuple[float, float] | None = None     # (highest pass, lowest fail)
    real_time_factors: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def text(self) -> str:
        """The highest speed passed below the first failure; bisection's answer when the grid
        agrees, else the grid bracket's own bisection (and bisection's answer beside it)."""
        if self.first_threshold is not None:
            lo, hi = self.first_threshold
            return (f"{lo:.1f} (fails at {hi:.1f}; whole-range bisection said "
                    f"{self._bisection_text()})")
        return self._bisection_text()

    def _bisection_text(self) -> str:
        s = self.spec
        if self.highest_pass is None:
            return f"< {s.low:g} (fails at {s.low:g})"
        if self.lowest_fail is None:
            return f">= {s.high:g} (passes at {s.high:g})"
        return f"{self.highest_pass:.1f} (fails at {self.lowest_fail:.1f})"


def verdict_at(spec: SweepSpec, speed: float) -> tuple[str, float]:
    case = Case(spec.manoeuvre, speed, spec.direction, Mismatch(friction_scale=spec.mu))
    result, _, metrics = run_one(case.spec(spec.mode))
    return metrics.verdict, result.real_time_factor


def bisect(passed: Callable[[float], bool], lo: float, hi: float, tolerance: float
           ) -> tuple[float, float]:
    """Narrow a pass (``lo``) / fail (``hi``) bracket to ``tolerance``; returns it."""
    while hi - lo > tolerance:
        mid = 0.5 * (lo + hi)
        if passed(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def run_sweep(spec: SweepSpec) -> SweepResult:
    out = SweepResult(spec, None, None)

    def passed(speed: float) -> bool:
        verdict, rtf = verdict_at(spec, speed)
        out.bisection.append((speed, verdict))
        out.real_time_factors.append(rtf)
        return verdict == "pass"

    lo, hi = spec.low, spec.high
    if not passed(lo):
        out.lowest_fail = lo
    elif passed(hi):
        out.highest_pass = hi
    else:
        out.highest_pass, out.lowest_fail = bisect(passed, lo, hi, spec.tolerance)
    if spec.grid_step > 0:
        known = dict(out.bisection)
        n = math.floor((spec.high - spec.low) / spec.grid_step + 1e-9)
        for k in range(n + 1):
            speed = spec.low + k * spec.grid_step
            if speed in known:
                out.grid.append((speed, known[speed]))
                continue
            verdict, rtf = verdict_at(spec, speed)
            out.grid.append((speed, verdict))
            out.real_time_factors.append(rtf)
        check_monotone(out)
        if not out.monotone and out.grid_highest_pass is not None:
            lo = out.grid_highest_pass
            hi = next(v for v, verdict in out.grid if v > lo and verdict != "pass")
            out.first_threshold = bisect(passed, lo, hi, spec.tolerance)
    return out


def check_monotone(result: SweepResult) -> None:
    verdicts = [v == "pass" for _, v in result.grid]
    first_fail = next((i for i, ok in enumerate(verdicts) if not ok), len(verdicts))
    result.grid_highest_pass = result.grid[first_fail - 1][0] if first_fail > 0 else None
    result.grid_passes_above = [s for s, v in result.grid[first_fail:] if v == "pass"]
    result.monotone = not result.grid_passes_above


def issue_sweeps(low: float = 30.0, high: float = 120.0, tolerance: float = 1.0,
                 grid_step: float = 5.0) -> list[SweepSpec]:
    """The issue's eight: fishhook left/right and ISO 3888-2, mu 1.0 and 0.5, each passive and
    controlled (16 bisections)."""
    return [SweepSpec(m, d, mu, mode, low, high, tolerance, grid_step)
            for m, d in (("fishhook", "left"), ("fishhook", "right"), ("iso3888_2", "left"))
            for mu in (1.0, 0.5) for mode in ("passive", "active")]


def sweep_table(results: list[SweepResult]) -> str:
    """Markdown: one row per manoeuvre/direction/mu, passive beside controlled."""
    rows: dict[tuple, dict[str, SweepResult]] = {}
    for r in results:
        s = r.spec
        rows.setdefault((s.manoeuvre, s.direction, s.mu), {})[s.mode] = r
    header = ["manoeuvre", "direction", "road mu", "passive: highest pass km/h",
              "controlled: highest pass km/h", "grid check (passive; controlled)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (man, direction, mu), modes in rows.items():
        cells = [modes[m].text if m in modes else "-" for m in ("passive", "active")]
        checks = "; ".join(grid_note(modes[m]) for m in ("passive", "active") if m in modes)
        lines.append(f"| {man} | {direction} | {mu:g} | {cells[0]} | {cells[1]} | {checks} |")
    return "\n".join(lines)


def grid_note(r: SweepResult) -> str:
    if r.monotone is None:
        return "no grid"
    if r.monotone:
        return f"monotone (every {r.spec.grid_step:g})"
    passes = ", ".join(f"{s:g}" for s in r.grid_passes_above)
    first = r.grid_highest_pass
    return (f"NOT monotone: grid passes to {first:g}" if first is not None
            else "NOT monotone: fails at low") + f", passes again at {passes}"


def grid_text(r: SweepResult) -> str:
    return " ".join(f"{s:g}:{'P' if v == 'pass' else 'F'}" for s, v in r.grid)

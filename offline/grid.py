"""The regression grid: passive and controlled at every point, over a pool of processes,
resumable.

Points (issue 11): fishhook left and right x road mu {1.0, 0.8, 0.5, 0.3} x entry 30 to 100 km/h
every 2.5 km/h; ISO 3888-2 x mu {1.0, 0.5} x 30 to 80 km/h every 2.5 km/h; the FMVSS 126 series
(``offline/fmvss126.py``) both directions at mu 1.0, 80 km/h. Road mu is the plant's
(``Mismatch.friction_scale``); the controller is not told (as in ``offline/sweep.py``).

The handwheel program is the vehicle's, measured once on the dry road (mu 1.0) as NHTSA
characterises a vehicle: the fishhook's amplitude is 6.5 x the 0.3 g angle of the slowly
increasing steer on mu 1.0 at every friction (on mu 0.3 the vehicle cannot reach 0.3 g at all,
so the angle cannot be measured there). ``offline/sweep.py`` measures it on the road under test
instead (5 % larger at mu 0.5), so its mu 0.5 figures are not this grid's.

Each finished point is one JSON line appended to the results file at once (both modes, the
figures the envelope and the regression lists need, the commit it ran on); a rerun reads the
file and runs only the points not in it, so an interrupted grid resumes where it stopped.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import subprocess
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from fwid.offline import fmvss126
from fwid.offline.lockstep import amplitude_label, rate_label
from fwid.offline.progress import ProgressBar
from fwid.offline.runner import Case, configs, run_case
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.plant_emulator.settings import Mismatch

FISHHOOK_MU = (1.0, 0.8, 0.5, 0.3)
ISO_MU = (1.0, 0.5)
DIRECTIONS = ("left", "right")
SPEED_STEP = 2.5                       # km/h
FISHHOOK_SPEEDS = (30.0, 100.0)
ISO_SPEEDS = (30.0, 80.0)
FMVSS_SPEED = 80.0
FMVSS_MU = 1.0
SOURCE = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class GridPoint:
    manoeuvre: str
    direction: str
    mu: float
    speed_kph: float
    amplitude_factor: float | None = None      # FMVSS 126 series runs (x A)
    amplitude_deg: float | None = None         # fishhook: 6.5 x the dry road's A
    steer_rate_dps: float | None = None        # step steers (offline/step_steers.py)

    @property
    def key(self) -> str:
        key = (f"{self.manoeuvre}|{self.direction}|mu{self.mu:g}|{self.speed_kph:g}|"
               f"{amplitude_label(self.amplitude_factor, self.amplitude_deg)}")
        if self.steer_rate_dps is not None:
            key += f"|{rate_label(self.steer_rate_dps)}"
        return key

    @property
    def case(self) -> Case:
        return Case(self.manoeuvre, self.speed_kph, self.direction,
                    Mismatch(friction_scale=self.mu), amplitude_factor=self.amplitude_factor,
                    amplitude_deg=self.amplitude_deg, steer_rate_dps=self.steer_rate_dps)

    @property
    def command(self) -> str:
        """The command that reproduces the point, both modes."""
        text = (f"fwid-offline run {self.manoeuvre} --speed-kph {self.speed_kph:g} "
                f"--direction {self.direction} --mu-scale {self.mu:g}")
        if self.amplitude_factor is not None:
            text += f" --amplitude-factor {self.amplitude_factor!r}"
        if self.amplitude_deg is not None:
            text += f" --amplitude-deg {self.amplitude_deg!r}"
        if self.steer_rate_dps is not None:
            text += f" --steer-rate-dps {self.steer_rate_dps:g}"
        return text + " --mode both"


def speeds(low: float, high: float, step: float = SPEED_STEP) -> list[float]:
    return [low + k * step for k in range(math.floor((high - low) / step + 1e-9) + 1)]


def reference_angle(mu: float = FMVSS_MU) -> float:
    """The 0.3 g handwheel angle A (rad) of the slowly increasing steer on road ``mu``."""
    from fwid.plant_emulator.reference import reference_steer_angle

    cfg = configs()
    return reference_steer_angle(cfg.vehicle,
                                 replace(cfg.plant, mismatch=Mismatch(friction_scale=mu)))


def fmvss126_points(mu: float = FMVSS_MU) -> list[GridPoint]:
    """The whole series, both initial directions, A measured on the plant at road ``mu``."""
    return [GridPoint("sine_with_dwell", d, mu, FMVSS_SPEED, f)
            for d in DIRECTIONS for f in fmvss126.series_factors(reference_angle(mu))]


def grid_points() -> list[GridPoint]:
    """Whole lines in turn, so a partial grid has whole lines: the FMVSS 126 series, ISO 3888-2,
    then the fishhook from the highest friction down, left and right together."""
    factor = load_manoeuvre("fishhook").spec.amplitude_factor
    amplitude = round(math.degrees(factor * reference_angle()), 3)
    points = fmvss126_points()
    points += [GridPoint("iso3888_2", "left", mu, v) for mu in ISO_MU
               for v in speeds(*ISO_SPEEDS)]
    return points + [GridPoint("fishhook", d, mu, v, amplitude_deg=amplitude)
                     for mu in FISHHOOK_MU for d in DIRECTIONS for v in speeds(*FISHHOOK_SPEEDS)]


def source_commit() -> str:
    """The commit the code runs from, '+dirty' when its files differ from it."""
    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(SOURCE), *args], capture_output=True, text=True)

    head = git("rev-parse", "--short", "HEAD")
    if head.returncode != 0:
        return "unknown"
    dirty = git("diff", "--quiet", "HEAD", "--", "config", "daemon", "dbc", "offline",
                "plant_emulator").returncode != 0
    return head.stdout.strip() + ("+dirty" if dirty else "")


def run_point(point: GridPoint) -> dict:
    """Both modes at one point: the figures a grid line keeps."""
    result = run_case(point.case)
    modes = {}
    for mode, m in result.metrics.items():
        modes[mode] = {
            "verdict": m.verdict, "outcome": m.outcome, "max_true_ltr": m.max_true_ltr,
            "two_wheel_lift_time": m.two_wheel_lift_time, "tip_up": m.tip_up,
            "max_lift_height_mm": m.max_lift_height_mm, "max_sideslip_deg": m.max_sideslip_deg,
            "cones_struck": m.cones_struck, "speed_loss_kph": m.speed_loss_kph,
            "rollover_time": m.mode_time["ROLLOVER_PREVENTION"],
            "rollover_false_alarm": m.rollover_false_alarm,
            "max_predicted_ltr": m.max_predicted_ltr,
            "ltr_prediction_rms_error": m.ltr_prediction_rms_error,
            "ltr_prediction_max_error": m.ltr_prediction_max_error,
            "hold_torque_step_rms": m.hold_torque_step_rms,
            "hold_torque_rms_above_2hz": m.hold_torque_rms_above_2hz,
            "hold_torque_step_rms_worst": m.hold_torque_step_rms_worst,
            "fmvss126": m.fmvss126.as_dict() if m.fmvss126 is not None else None,
            "wall_time": result.wall_time[mode],
            "real_time_factor": result.real_time_factor[mode],
        }
    return {"key": point.key, "point": asdict(point), "modes": modes}


def load_results(path: Path) -> dict[str, dict]:
    """Key -> line of every finished point (a torn last line of a killed run is skipped)."""
    if not path.exists():
        return {}
    done = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        done[record["key"]] = record
    return done


def run_grid(points: Iterable[GridPoint], results: Path, processes: int, label: str = "grid"
             ) -> tuple[dict[str, dict], dict]:
    """Run the points not yet in ``results``; returns every point's line and this invocation's
    figures (points run, wall time, commit)."""
    points = list(points)
    done = load_results(results)
    todo = [p for p in points if p.key not in done]
    commit = source_commit()
    finished = len(points) - len(todo)
    bar = ProgressBar(len(points), label, unit="points")
    bar(finished, f"{finished} done before, resuming" if finished else "")
    results.parent.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    torn = results.exists() and not results.read_bytes().endswith(b"\n")
    with results.open("a", encoding="utf-8") as out, contextlib.ExitStack() as stack:
        if torn and results.stat().st_size:
            out.write("\n")         # a killed run's partial line stays on a line of its own
        if processes > 1:
            pool = stack.enter_context(multiprocessing.get_context("fork").Pool(processes))
            finishing = pool.imap_unordered(run_point, todo)
        else:
            finishing = map(run_point, todo)
        for record in finishing:
            record["commit"] = commit
            out.write(json.dumps(record) + "\n")
            out.flush()
            done[record["key"]] = record
            finished += 1
            verdicts = " ".join(f"{m}:{r['verdict']}" for m, r in record["modes"].items())
            bar(finished, f"{record['key']} {verdicts}")
    bar.finish()
    wall = time.perf_counter() - started
    return ({p.key: done[p.key] for p in points},
            {"points_run": len(todo), "wall_time_s": wall, "processes": processes,
             "commit": commit})


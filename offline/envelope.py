"""What a grid's results say: regressions, non-monotone points, the safety envelope (highest
entry speed passed against road friction, passive against controlled) and the FMVSS 126 series
verdicts, as markdown tables. Input: the grid's lines (``offline/grid.py``), key -> line.

- A *regression* is a point where the controlled car fails and the passive one passes.
- Along each line (one manoeuvre, direction, friction and mode, over entry speed) a point that
  passes above the first failure is *non-monotone*. The FMVSS 126 series is one speed; its
  runs over amplitude are reported run by run instead.
- The envelope's figure is the highest speed passed below the first failure (as
  ``offline/sweep.py`` reports it); passes above it are listed beside it.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from fwid.offline import fmvss126
from fwid.offline.grid import GridPoint
from fwid.offline.grid import __doc__ as grid_doc
from fwid.offline.metrics import FALSE_ALARM_LTR

MODES = ("passive", "active")
MODE_LABEL = {"passive": "passive", "active": "controlled"}
SERIES = "sine_with_dwell"

Line = tuple[str, str, float]          # manoeuvre, direction, mu


def point(record: dict) -> GridPoint:
    return GridPoint(**record["point"])


def _axis(p: GridPoint) -> float:
    return p.amplitude_factor if p.manoeuvre == SERIES else p.speed_kph


def lines(records: dict[str, dict]) -> dict[Line, list[dict]]:
    """The lines' records in axis order (speed; amplitude for the FMVSS 126 series)."""
    out: dict[Line, list[dict]] = defaultdict(list)
    for record in records.values():
        p = point(record)
        out[(p.manoeuvre, p.direction, p.mu)].append(record)
    return {k: sorted(v, key=lambda r: _axis(point(r))) for k, v in sorted(out.items())}


def verdict(record: dict, mode: str) -> str:
    return record["modes"][mode]["verdict"]


def regressions(records: dict[str, dict]) -> list[dict]:
    return [r for line in lines(records).values() for r in line
            if verdict(r, "passive") == "pass" and verdict(r, "active") == "fail"]


def non_monotone(records: dict[str, dict]) -> list[tuple[dict, str]]:
    """(record, mode) of every pass above its speed line's first failure."""
    out = []
    for key, line in lines(records).items():
        if key[0] == SERIES:
            continue
        for mode in MODES:
            first_fail = next((i for i, r in enumerate(line) if verdict(r, mode) != "pass"),
                              len(line))
            out += [(r, mode) for r in line[first_fail:] if verdict(r, mode) == "pass"]
    return out


@dataclass
class Reach:
    """One mode on one line: the highest speed passed below the first failure."""
    highest_pass: float | None          # None: fails at the lowest speed
    lowest: float
    highest: float
    passes_above: list[float] = field(default_factory=list)

    @property
    def text(self) -> str:
        if self.highest_pass is None:
            head = f"< {self.lowest:g}"
        elif self.highest_pass >= self.highest and not self.passes_above:
            head = f">= {self.highest:g}"
        else:
            head = f"{self.highest_pass:g}"
        if self.passes_above:
            head += " (passes again at " + ", ".join(f"{v:g}" for v in self.passes_above) + ")"
        return head


def reach(line: list[dict], mode: str) -> Reach:
    speeds = [point(r).speed_kph for r in line]
    passed = [verdict(r, mode) == "pass" for r in line]
    first_fail = next((i for i, ok in enumerate(passed) if not ok), len(line))
    return Reach(speeds[first_fail - 1] if first_fail > 0 else None, speeds[0], speeds[-1],
                 [v for v, ok in zip(speeds[first_fail:], passed[first_fail:], strict=True)
                  if ok])


def envelope(records: dict[str, dict]) -> dict[Line, dict[str, Reach]]:
    return {key: {mode: reach(line, mode) for mode in MODES}
            for key, line in lines(records).items() if key[0] != SERIES}


def envelope_table(records: dict[str, dict]) -> str:
    regressed = defaultdict(list)
    for r in regressions(records):
        p = point(r)
        regressed[(p.manoeuvre, p.direction, p.mu)].append(p.speed_kph)
    header = ["manoeuvre", "direction", "road mu", "passive: highest pass km/h",
              "controlled: highest pass km/h", "regressions at km/h"]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (man, direction, mu), modes in envelope(records).items():
        where = ", ".join(f"{v:g}" for v in regressed[(man, direction, mu)]) or "none"
        rows.append(f"| {man} | {direction} | {mu:g} | {modes['passive'].text} | "
                    f"{modes['active'].text} | {where} |")
    return "\n".join(rows)


@dataclass(frozen=True)
class SeriesVerdict:
    direction: str
    mode: str
    runs: int
    failed: int
    first_failure: dict | None          # the lowest-amplitude failing run's line

    @property
    def verdict(self) -> str:
        return "pass" if self.failed == 0 else "fail"


def series_verdicts(records: dict[str, dict]) -> list[SeriesVerdict]:
    out = []
    for (man, direction, _), line in lines(records).items():
        if man != SERIES:
            continue
        for mode in MODES:
            failing = [r for r in line if verdict(r, mode) != "pass"]
            out.append(SeriesVerdict(direction, mode, len(line), len(failing),
                                     failing[0] if failing else None))
    return out


def series_verdict_table(records: dict[str, dict]) -> str:
    header = ["initial direction", "vehicle", "series verdict", "runs failed",
              "first failing run", "why"]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for s in series_verdicts(records):
        first, why = "-", "-"
        if s.first_failure is not None:
            score = s.first_failure["modes"][s.mode]["fmvss126"]
            first = f"{score['amplitude_deg']:.1f} deg ({score['factor']:.2f}A)"
            why = score["failures"]
        rows.append(f"| {s.direction} | {MODE_LABEL[s.mode]} | {s.verdict.upper()} | "
                    f"{s.failed} of {s.runs} | {first} | {why} |")
    return "\n".join(rows)


def series_run_table(records: dict[str, dict]) -> str:
    """Every run of the series: amplitude, direction, both vehicles' ratios, displacement (where
    the regulation requires it), two-wheel lift and verdict."""
    header = ["amplitude deg", "x A", "direction", "vehicle", "yaw ratio 1.0 s %",
              "yaw ratio 1.75 s %", "displacement m", "2-wheel lift s", "verdict"]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (man, direction, _), line in lines(records).items():
        if man != SERIES:
            continue
        for r in line:
            for mode in MODES:
                m = r["modes"][mode]
                s = m["fmvss126"]
                shown = f"{s['displacement']:.2f}" + ("" if s["displacement_required"]
                                                      else " (not required)")
                rows.append(f"| {s['amplitude_deg']:.1f} | {s['factor']:.2f} | {direction} | "
                            f"{MODE_LABEL[mode]} | {100 * s['ratio_1s']:.1f} | "
                            f"{100 * s['ratio_175s']:.1f} | {shown} | "
                            f"{m['two_wheel_lift_time']:.2f} | {m['verdict'].upper()} |")
    return "\n".join(rows)


def point_list(items: list[tuple[dict, str]]) -> str:
    """Markdown bullets: the point, which vehicle, its outcome, the reproducing command."""
    out = []
    for record, mode in items:
        p, m = point(record), record["modes"][mode]
        what = m["outcome"]
        if m.get("fmvss126"):
            what = m["fmvss126"]["failures"] or "passes"
        out.append(f"- {p.key} ({MODE_LABEL[mode]}: {m['verdict']}, {what}): `{p.command}`")
    return "\n".join(out) or "none"


def counts(records: dict[str, dict]) -> dict[str, int]:
    return {"points": len(records), "runs": sum(len(r["modes"]) for r in records.values()),
            "regressions": len(regressions(records)),
            "non_monotone": len(non_monotone(records)),
            "false_alarms": len(false_alarms(records))}


def commits(records: dict[str, dict]) -> dict[str, int]:
    """Commit -> points run on it (a grid resumed across commits shows each)."""
    out: dict[str, int] = defaultdict(int)
    for record in records.values():
        out[record.get("commit", "unknown")] += 1
    return dict(out)


def false_alarms(records: dict[str, dict]) -> list[dict]:
    """Controlled runs that entered ROLLOVER_PREVENTION with the true |LTR| never above 0.6."""
    return [r for r in records.values() if r["modes"]["active"].get("rollover_false_alarm")]


def needless(record: dict) -> bool:
    """Rollover mode entered where the passive car's true |LTR| never exceeds 0.6 (the false
    alarm judged against what would have happened without the controller: a controlled run kept
    below 0.6 by a warranted intervention is a false alarm by the run's own LTR)."""
    return record["modes"]["active"].get("rollover_time", 0.0) > 0.0 and \
        record["modes"]["passive"]["max_true_ltr"] <= FALSE_ALARM_LTR


def _where(items: list[dict]) -> str:
    points = [point(r) for r in items]
    where = ", ".join(f"{p.amplitude_factor:.4g}A" if p.amplitude_factor is not None
                      else f"{p.speed_kph:g}" for p in points)
    return f"{len(points)}{f' ({where})' if where else ''}"


def prediction_table(records: dict[str, dict]) -> str:
    """Per line: rollover mode entered, false alarms (by the controlled run's own LTR and by the
    passive car's), and the LTR prediction's error against the LTR that happened one look-ahead
    later (RMS over each run; the passive runs show the prediction alone, the controlled ones
    with the intervention changing what happens)."""
    header = ["manoeuvre", "direction", "road mu", "controlled runs in rollover mode",
              "false alarms: own true max abs LTR <= 0.6", "passive car's <= 0.6",
              "prediction RMS error passive: median / max", "controlled: median / max"]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (man, direction, mu), line in lines(records).items():
        active = [r["modes"]["active"] for r in line]
        entered = sum(1 for m in active if m.get("rollover_time", 0.0) > 0.0)
        alarms = [r for r in line if r["modes"]["active"].get("rollover_false_alarm")]
        cells = []
        for mode in MODES:
            errors = [r["modes"][mode].get("ltr_prediction_rms_error", math.nan) for r in line]
            errors = [e for e in errors if e is not None and math.isfinite(e)]
            cells.append(f"{float(np.median(errors)):.3f} / {max(errors):.3f}" if errors
                         else "-")
        rows.append(f"| {man} | {direction} | {mu:g} | {entered} of {len(line)} | "
                    f"{_where(alarms)} | {_where([r for r in line if needless(r)])} | "
                    f"{cells[0]} | {cells[1]} |")
    return "\n".join(rows)


def _median_max(values: list[float | None]) -> str:
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return f"{float(np.median(finite)):.1f} / {max(finite):.1f}" if finite else "-"


def smoothness_table(records: dict[str, dict]) -> str:
    """Per line, the controlled runs' torque smoothness in the handwheel holds
    (``offline.metrics.torque_smoothness``): median and worst over the line's points."""
    header = ["manoeuvre", "direction", "road mu",
              "RMS tick-to-tick change N m: median / max",
              "the same in the busiest single hold: median / max",
              "RMS above 2 Hz N m: median / max"]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for (man, direction, mu), line in lines(records).items():
        if man == "iso3888_2":
            continue   # no handwheel hold
        active = [r["modes"]["active"] for r in line]
        rows.append(f"| {man} | {direction} | {mu:g} | "
                    f"{_median_max([m.get('hold_torque_step_rms') for m in active])} | "
                    f"{_median_max([m.get('hold_torque_step_rms_worst') for m in active])} | "
                    f"{_median_max([m.get('hold_torque_rms_above_2hz') for m in active])} |")
    return "\n".join(rows)


def series_report(records: dict[str, dict], plot_name: str) -> str:
    series = {k: r for k, r in records.items() if point(r).manoeuvre == SERIES}
    return "\n\n".join([
        "## FMVSS 126 series (sine with dwell, 80 km/h, coasting)",
        f"Rule: {fmvss126.RULE}. Scored from the plant's 1 ms truth (the bus yaw rate clips at "
        "+/-100 deg/s). A vehicle passes only if every run of the series passes.",
        series_verdict_table(series), f"![FMVSS 126 series]({plot_name})",
        "Every run:", series_run_table(series)])


def grid_report(records: dict[str, dict], invocations: list[dict], plots: dict[str, str]
                ) -> str:
    c = counts(records)
    wall = sum(i["wall_time_s"] for i in invocations)
    ran = ", ".join(f"{n} points on {commit}" for commit, n in commits(records).items())
    regress = [(r, "active") for r in regressions(records)]
    return "\n\n".join([
        "# Regression grid: passive against controlled (offline lockstep)",
        f"**{c['points']} points** ({c['runs']} runs), **{c['regressions']} regressions**, "
        f"**{c['non_monotone']} non-monotone points**, **{c['false_alarms']} rollover false "
        f"alarms**. Ran on: {ran}. Wall time "
        f"{wall:.0f} s over {len(invocations)} invocation(s) "
        f"({', '.join(str(i['processes']) for i in invocations)} processes).",
        "## Safety envelope", envelope_table(records),
        f"![safety envelope]({plots['envelope']})",
        series_report(records, plots["series"]),
        "## Regressions (controlled fails, passive passes)", point_list(regress),
        "## LTR prediction: false alarms and error", prediction_table(records),
        "## Torque smoothness in the handwheel holds (controlled)", smoothness_table(records),
        "## Non-monotone points (a pass above the line's first failure)",
        point_list(non_monotone(records)),
        "## How the grid is made", (grid_doc or "").strip(), (__doc__ or "").strip()])

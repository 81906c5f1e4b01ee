"""Write runs as CSV, JSON and a markdown report (tables, plot links with verdict titles)."""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable
from pathlib import Path

from fwid.offline.fmvss126 import Fmvss126Score
from fwid.offline.metrics import MODE_NAMES
from fwid.offline.runner import CaseResult, mismatch_label
from fwid.offline.table import markdown_cell, markdown_table
from fwid.plant_emulator.settings import Mismatch

MODE_LABEL = {"passive": "passive", "active": "controlled"}


def flat_rows(results: Iterable[CaseResult]) -> list[dict[str, object]]:
    """One flat record per run (case x mode): identification, every metric, the speed of the
    closed loop and the plant's own summary figures that the metrics do not carry."""
    out = []
    for r in results:
        c = r.case
        for mode, m in r.metrics.items():
            row: dict[str, object] = {
                "case": c.label, "manoeuvre": c.manoeuvre, "kind": r.kind,
                "entry_speed_kph_set": c.entry_speed_kph, "direction": c.direction,
                "mismatch": c.tag or mismatch_label(c.mismatch), "seed": c.seed, "mode": mode,
            }
            for key, value in m.as_dict().items():
                if key == "mode_time":
                    row.update({f"mode_time_{name}": value.get(name, 0.0)
                                for name in MODE_NAMES})
                elif key == "fmvss126":             # sine with dwell runs only
                    row.update({f"{key}_{name}": v for name, v in (value or {}).items()})
                else:
                    row[key] = value
            s = r.summaries[mode]
            for key in ("max_abs_roll_deg", "max_abs_lat_accel", "wheel_lift_time",
                        "rolled_over", "aborted", "rejected_commands", "time"):
                row[f"plant_{key}"] = s.get(key)
            row["real_time_factor"] = r.real_time_factor[mode]
            row["wall_time_s"] = r.wall_time[mode]
            out.append(row)
    return out


def write_csv(rows: list[dict[str, object]], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    names: list[str] = []
    for row in rows:
        names += [k for k in row if k not in names]
    with path.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=names)
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_json(data: object, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, default=str), encoding="utf-8")
    return path


def case_table(result: CaseResult) -> dict:
    """label -> metrics for offline.table, labels 'passive' / 'controlled'."""
    return {MODE_LABEL.get(mode, mode): m for mode, m in result.metrics.items()}


def rtf_line(result: CaseResult) -> str:
    return "offline closed-loop real-time factor: " + ", ".join(
        f"{MODE_LABEL.get(mode, mode)} {rtf:.1f}x ({result.wall_time[mode]:.1f} s wall)"
        for mode, rtf in result.real_time_factor.items())


def fmvss126_line(mode: str, s: Fmvss126Score) -> str:
    required = "required" if s.displacement_required else "not required below 5A"
    return (f"FMVSS 126 {MODE_LABEL.get(mode, mode)} ({s.amplitude_deg:.1f} deg = "
            f"{s.factor:.2f}A): yaw ratio {100 * s.ratio_1s:.1f} % at COS + 1.0 s, "
            f"{100 * s.ratio_175s:.1f} % at 1.75 s (peak {s.peak_yaw_rate_dps:.1f} deg/s); "
            f"displacement {s.displacement:.2f} m ({required}): {s.verdict.upper()}"
            + (f" ({s.failures})" if s.failures else ""))


def summary_table(results: list[CaseResult]) -> str:
    """One row per case: the verdicts and the key figures side by side."""
    header = ["case", "rule", "passive", "controlled", "max abs LTR p / c", "2-wheel lift s p / c",
              "max abs beta deg p / c", "cones p / c", "speed loss km/h p / c", "RTF p / c"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in results:
        p, a = r.metrics.get("passive"), r.metrics.get("active")

        def pair(attr: str, fmt: str, p=p, a=a) -> str:
            return " / ".join(fmt.format(getattr(m, attr)) if m else "-" for m in (p, a))

        rtf = " / ".join(f"{r.real_time_factor[m]:.1f}" if m in r.real_time_factor else "-"
                         for m in ("passive", "active"))
        rule = markdown_cell((p or a).rule)
        lines.append("| " + " | ".join([
            r.case.label, rule, p.verdict.upper() if p else "-", a.verdict.upper() if a else "-",
            pair("max_true_ltr", "{:.3f}"), pair("two_wheel_lift_time", "{:.2f}"),
            pair("max_sideslip_deg", "{:.1f}"), pair("cones_struck", "{}"),
            pair("speed_loss_kph", "{:.1f}"), rtf]) + " |")
    return "\n".join(lines)


def write_report(results: list[CaseResult], out: Path, title: str,
                 preamble: str = "") -> dict[str, Path]:
    """``report.md``, ``runs.csv`` and ``runs.json`` under ``out`` (plots already there)."""
    out.mkdir(parents=True, exist_ok=True)
    rows = flat_rows(results)
    paths = {"csv": write_csv(rows, out / "runs.csv"), "json": write_json(rows, out / "runs.json")}
    lines = [f"# {title}", ""]
    if preamble:
        lines += [preamble.strip(), ""]
    lines += ["p = passive (the driver's request split equally on the four wheels), c = controlled"
              " (supervisor + MPC torque vectoring). Max |LTR| and two-wheel lift are the plant's"
              " ground truth; RTF is the offline closed-loop real-time factor (simulated s per"
              " wall s, one process).", "", "## Summary", "", summary_table(results), ""]
    for r in results:
        lines += [f"## {r.case.label}", ""]
        if r.case.mismatch != Mismatch():
            lines += [f"Plant mismatch (the controller is not told): "
                      f"`{mismatch_label(r.case.mismatch)}`", ""]
        lines += [markdown_table(case_table(r)), "", rtf_line(r), ""]
        for plot in r.plots:
            rel = os.path.relpath(plot, out)
            lines += [f"![{plot.stem}]({rel})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines), encoding="utf-8")
    paths["report"] = report
    return paths

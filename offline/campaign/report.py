"""A campaign's report: ``OUT/report.md`` and ``OUT/report.png`` from its rows (see stats.py)."""

from __future__ import annotations

import math
from pathlib import Path

from fwid.offline.campaign import stats
from fwid.offline.campaign.case import Row
from fwid.offline.campaign.spec import Campaign
from fwid.offline.table import markdown_cell

WORST = 10


def markdown_table(header: list[str], lines: list[list[str]]) -> str:
    return "\n".join("| " + " | ".join(map(markdown_cell, cells)) + " |"
                     for cells in [header, ["---"] * len(header), *lines])


def _f(value: float | None, digits: int = 3) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else f"{value:.{digits}f}"


def rate_table(rows: list[Row]) -> str:
    lines = [[r.manoeuvre, str(r.judged), str(r.failures), _f(r.rate),
              f"{_f(r.low)} .. {_f(r.high)}", str(r.unjudged), str(r.errors)]
             for r in stats.failure_rates(rows)]
    return markdown_table(["manoeuvre", "judged", "failed", "failure rate",
                           "95 % Wilson interval", "no rule", "errors"], lines)


def worst_table(rows: list[Row], parameters: list[str]) -> str:
    """The worst cases with the parameters that vary in the campaign (fixed ones left out)."""
    shown = [p for p in stats.varied(rows, parameters) if p != "speed_kph"]
    lines = []
    for r in stats.worst(rows, WORST):
        inputs = ", ".join(f"{p}={float(r[p]):.4g}" for p in shown)  # type: ignore[arg-type]
        speed = "file" if r["speed_kph"] is None else f"{r['speed_kph']:g}"
        lines.append([str(r["case_id"]), f"{r['manoeuvre']} {speed} km/h {r['direction']}",
                      str(r["verdict"]), str(r[f"{stats.mode_of(r)}_outcome"]),
                      _f(stats.metric(r, "max_true_ltr")),
                      _f(stats.metric(r, "max_sideslip_deg"), 1),
                      str(r.get(f"{stats.mode_of(r)}_cones_struck", "-")), inputs,
                      f"`{r['command']}`"])
    return markdown_table(["case", "run", "verdict", "outcome", "max abs LTR",
                           "max abs beta deg", "cones", "parameters", "reproduce"], lines)


def sensitivity_table(rows: list[Row], parameters: list[str]) -> str:
    lines = [[manoeuvre, p, *(_f(rho[r], 2) for r in stats.RESPONSES)]
             for manoeuvre, by in stats.sensitivities(rows, parameters).items()
             for p, rho in sorted(by.items(), key=lambda kv: -abs(kv[1]["max_true_ltr"])
                                  if not math.isnan(kv[1]["max_true_ltr"]) else 0.0)]
    return markdown_table(["manoeuvre", "parameter", "rho: max abs LTR", "rho: max abs beta"],
                          lines)


def envelope_table(rows: list[Row]) -> str:
    lines = [[e.manoeuvre, f"{e.friction:g}", str(e.cases), _f(e.all_pass_up_to, 1),
              _f(e.any_pass_up_to, 1)] for e in stats.envelope(rows)]
    return markdown_table(["manoeuvre", "road mu", "cases", "every case passes up to km/h",
                           "some case passes up to km/h"], lines)


def write_report(campaign: Campaign, rows: list[Row], out: Path) -> Path:
    parameters = list(campaign.parameters)
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "error", "timeout")}
    png = plot(rows, parameters, out / "report.png")
    text = "\n\n".join([
        f"# Campaign {campaign.name}",
        f"{len(rows)} of {campaign.case_count()} cases in `results.parquet`: {counts['ok']} ran, "
        f"{counts['error']} raised, {counts['timeout']} timed out "
        f"(limit {campaign.time_limit_s:g} s). Seed {campaign.seed}; modes "
        f"{', '.join(m.value for m in campaign.record.modes)} (the verdict is the controlled "
        "run's where it ran).",
        (stats.__doc__ or "").strip(),
        "## Failure rate per manoeuvre", rate_table(rows),
        f"## The {WORST} worst cases", worst_table(rows, parameters),
        "## Sensitivities (Spearman's rho)", sensitivity_table(rows, parameters),
        "## Envelope: highest passing entry speed against road friction", envelope_table(rows),
        f"![envelope and sensitivities]({png.name})"])
    path = out / "report.md"
    path.write_text(text + "\n", encoding="utf-8")
    return path


def verdict_map(ax, group: list[Row], manoeuvre: str) -> None:
    """One marker per (entry speed, road mu) cell, coloured by its failure share: many cases
    share a cell, so one dot per case would hide all but the last one drawn."""
    cells: dict[tuple[float, float], list[str]] = {}
    for r in group:
        if r["verdict"] in ("pass", "fail"):
            key = (stats.nominal_speed(r), stats.friction_of(r))
            cells.setdefault(key, []).append(str(r["verdict"]))   # type: ignore[arg-type]
    keys = sorted(cells)
    shares = [cells[k].count("fail") / len(cells[k]) for k in keys]
    marks = ax.scatter([k[0] for k in keys], [k[1] for k in keys], c=shares, cmap="RdYlGn_r",
                       vmin=0.0, vmax=1.0, s=260, marker="s", edgecolors="black",
                       linewidths=0.4)
    if len(keys) <= 60:
        for (speed, mu), verdicts in zip(keys, (cells[k] for k in keys), strict=True):
            ax.annotate(f"{verdicts.count('fail')}/{len(verdicts)}", (speed, mu), fontsize=7,
                        ha="center", va="center")
    ax.figure.colorbar(marks, ax=ax, label="failed share of the cell's cases")
    ax.margins(0.12)
    ax.set(title=f"{manoeuvre}: failed / judged by entry speed and road mu",
           xlabel="entry speed km/h", ylabel="road mu (plant friction_scale)")


def plot(rows: list[Row], parameters: list[str], path: Path) -> Path:
    from fwid.offline.figures import plt, save_figure

    sens = stats.sensitivities(rows, parameters)
    manoeuvres = sorted(sens) or ["(no case ran)"]
    fig, axes = plt.subplots(len(manoeuvres), 2, figsize=(12, 3.6 * len(manoeuvres)),
                             squeeze=False)
    for (scatter, bars), manoeuvre in zip(axes, manoeuvres, strict=True):
        group = [r for r in stats.ok_rows(rows) if r["manoeuvre"] == manoeuvre]
        verdict_map(scatter, group, manoeuvre)
        names = list(sens.get(manoeuvre, {}))
        for k, response in enumerate(stats.RESPONSES):
            bars.barh([i + 0.4 * k for i in range(len(names))],
                      [sens[manoeuvre][n][response] for n in names], height=0.4,
                      label=f"rho with {response}")
        bars.set_yticks([i + 0.2 for i in range(len(names))], names, fontsize=8)
        bars.set(xlim=(-1, 1), title=f"{manoeuvre}: Spearman's rho")
        bars.axvline(0.0, color="black", lw=0.5)
        bars.legend(fontsize=8)
    return save_figure(fig, path)

"""Step steers over their amplitude and handwheel rate: the rollover alarm's false alarms, and
how far the controlled car rolls against the passive car (issue 13).

Points: the step steer of ``config/manoeuvres/step_steer.yaml`` (ISO 7401 style, speed held)
at one entry speed and direction on the dry road, handwheel amplitudes x handwheel rates, both
modes; run as a grid (``offline/grid.py``: parallel, resumable, one JSON line a point). Per
point: max |LTR| true, passive and controlled; the controlled run's largest predicted LTR and
its time in ROLLOVER_PREVENTION; a false alarm as the grid counts them, by the run's own LTR
(``metrics.false_alarm``: the mode entered in a run whose own true |LTR| never exceeds 0.6) and
by the passive car's (``envelope.needless``: the mode entered where the car without the
controller stays within 0.6); and whether the controlled car rolled further than the passive
car by more than ``ROLL_TOLERANCE``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from fwid.offline.envelope import needless
from fwid.offline.grid import GridPoint
from fwid.offline.metrics import FALSE_ALARM_LTR

MANOEUVRE = "step_steer"
SPEED_KPH = 80.0
AMPLITUDES_DEG = tuple(float(a) for a in range(10, 65, 5))
RATES_DPS = (50.0, 100.0, 300.0, 500.0)
ROLL_TOLERANCE = 0.02   # max |LTR|: "rolled further" beyond this (chosen: several times its
                        # spread over plant seeds, 0.003 at the 75 km/h fishhook)


def step_steer_points(speed_kph: float = SPEED_KPH, direction: str = "left",
                      amplitudes_deg: tuple[float, ...] = AMPLITUDES_DEG,
                      rates_dps: tuple[float, ...] = RATES_DPS) -> list[GridPoint]:
    """Every amplitude at every rate, the slowest rate first."""
    return [GridPoint(MANOEUVRE, direction, 1.0, speed_kph, amplitude_deg=a, steer_rate_dps=r)
            for r in rates_dps for a in amplitudes_deg]


@dataclass(frozen=True)
class StepSteerRow:
    amplitude_deg: float
    rate_dps: float
    passive_ltr: float          # max |LTR| true
    controlled_ltr: float
    predicted_ltr: float        # the controlled run's largest predicted |LTR| (nan: not kept)
    rollover_time: float        # s in ROLLOVER_PREVENTION, controlled
    false_alarm: bool           # by the run's own true |LTR|
    needless: bool              # by the passive car's

    @property
    def roll_excess(self) -> float:
        """Controlled less passive max |LTR|."""
        return self.controlled_ltr - self.passive_ltr

    @property
    def rolls_further(self) -> bool:
        return self.roll_excess > ROLL_TOLERANCE


def step_steer_rows(records: dict[str, dict]) -> list[StepSteerRow]:
    """The step-steer points among grid ``records``, by rate, then amplitude."""
    rows = []
    for record in records.values():
        point = record["point"]
        if point["manoeuvre"] != MANOEUVRE or point.get("steer_rate_dps") is None:
            continue
        passive, active = record["modes"]["passive"], record["modes"]["active"]
        rows.append(StepSteerRow(
            point["amplitude_deg"], point["steer_rate_dps"], passive["max_true_ltr"],
            active["max_true_ltr"], active.get("max_predicted_ltr", math.nan),
            active["rollover_time"], bool(active["rollover_false_alarm"]), needless(record)))
    return sorted(rows, key=lambda r: (r.rate_dps, r.amplitude_deg))


def step_steer_table(rows: list[StepSteerRow]) -> str:
    """Markdown: one line a point."""
    lines = ["| rate deg/s | handwheel deg | max LTR passive | controlled | difference | "
             "predicted (controlled) | rollover mode s | false alarm: own LTR | passive's |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |"]
    for r in rows:
        excess = f"**{r.roll_excess:+.3f}**" if r.rolls_further else f"{r.roll_excess:+.3f}"
        lines.append(f"| {r.rate_dps:g} | {r.amplitude_deg:g} | {r.passive_ltr:.3f} | "
                     f"{r.controlled_ltr:.3f} | {excess} | {r.predicted_ltr:.3f} | "
                     f"{r.rollover_time:.2f} | {_yes(r.false_alarm)} | {_yes(r.needless)} |")
    return "\n".join(lines)


def _yes(flag: bool) -> str:
    return "**yes**" if flag else "no"


def step_steer_summary(rows: list[StepSteerRow]) -> str:
    """The two counts, with where they are."""
    def where(selected: list[StepSteerRow]) -> str:
        by_rate: dict[float, list[str]] = {}
        for r in selected:
            by_rate.setdefault(r.rate_dps, []).append(f"{r.amplitude_deg:g}")
        return "; ".join(f"{rate:g} deg/s: {', '.join(a)} deg" for rate, a in by_rate.items())

    alarms = [r for r in rows if r.false_alarm]
    unneeded = [r for r in rows if r.needless]
    further = [r for r in rows if r.rolls_further]
    text = (f"{len(rows)} step steers: {len(alarms)} rollover false alarms by the run's own "
            f"true |LTR| (the mode entered, at most {FALSE_ALARM_LTR:g})")
    text += f" at {where(alarms)}" if alarms else ""
    text += f"; {len(unneeded)} by the passive car's"
    text += f" at {where(unneeded)}" if unneeded else ""
    text += (f"; {len(further)} where the controlled car rolls further than the passive one "
             f"(max |LTR| more than {ROLL_TOLERANCE:g} over it)")
    if further:
        worst = max(further, key=lambda r: r.roll_excess)
        text += (f" at {where(further)}; the most {worst.roll_excess:+.3f} at "
                 f"{worst.amplitude_deg:g} deg, {worst.rate_dps:g} deg/s")
    return text + "."


def plot_step_steers(rows: list[StepSteerRow], speed_kph: float, ltr_max: float,
                     path: Path) -> Path:
    """Left: max |LTR| against the handwheel amplitude, passive (dashed) and controlled
    (solid), one colour a rate; false alarms by the run's own LTR circled red, by the passive
    car's crossed. Right: time in rollover mode."""
    from fwid.offline.figures import plt, save_figure

    rates = sorted({r.rate_dps for r in rows})
    colours = plt.get_cmap("viridis")([k / max(len(rates) - 1, 1) for k in range(len(rates))])
    fig, (ltr_ax, mode_ax) = plt.subplots(1, 2, figsize=(11.0, 4.6))
    for rate, colour in zip(rates, colours, strict=True):
        line = [r for r in rows if r.rate_dps == rate]
        amplitudes = [r.amplitude_deg for r in line]
        ltr_ax.plot(amplitudes, [r.passive_ltr for r in line], "--", color=colour, lw=1.0)
        ltr_ax.plot(amplitudes, [r.controlled_ltr for r in line], "-o", color=colour, ms=4,
                    label=f"{rate:g} deg/s")
        for marked, marker in (([r for r in line if r.false_alarm], "o"),
                               ([r for r in line if r.needless], "x")):
            if marked:
                ltr_ax.plot([r.amplitude_deg for r in marked],
                            [r.controlled_ltr for r in marked], marker, mfc="none",
                            mec="tab:red", ms=10, mew=1.5, ls="none")
        mode_ax.plot(amplitudes, [r.rollover_time for r in line], "-o", color=colour, ms=4,
                     label=f"{rate:g} deg/s")
    ltr_ax.plot([], [], "--", color="0.4", lw=1.0, label="passive (dashed)")
    ltr_ax.plot([], [], "o", mfc="none", mec="tab:red", mew=1.5,
                label="false alarm (own LTR)")
    ltr_ax.plot([], [], "x", mec="tab:red", mew=1.5, label="false alarm (passive car's LTR)")
    ltr_ax.axhline(FALSE_ALARM_LTR, color="tab:red", lw=0.7, ls=":")
    ltr_ax.axhline(ltr_max, color="0.3", lw=0.7, ls=":")
    ltr_ax.set_xlabel("handwheel amplitude (deg)")
    ltr_ax.set_ylabel("max |LTR| true")
    ltr_ax.set_title(f"controlled (solid) and passive; dotted: {FALSE_ALARM_LTR:g} (false "
                     f"alarm bound), LTR_max {ltr_max:g}", fontsize=9)
    mode_ax.set_xlabel("handwheel amplitude (deg)")
    mode_ax.set_ylabel("time in ROLLOVER_PREVENTION (s)")
    for ax in (ltr_ax, mode_ax):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"Step steers at {speed_kph:g} km/h, dry road: the controlled car's roll and "
                 "its rollover alarms", fontsize=10)
    return save_figure(fig, path)

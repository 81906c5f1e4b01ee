"""The grid's pictures (PNG): the safety envelope with its regressions, and the FMVSS 126
series' yaw-rate ratios and displacement against amplitude."""

from __future__ import annotations

from pathlib import Path

from fwid.offline import envelope as env
from fwid.offline import fmvss126
from fwid.offline.figures import plt, save_figure
from fwid.offline.plots import STYLES

OFFSET = {"passive": -0.006, "active": 0.006}    # mu, so coinciding markers stay visible


def plot_envelope(records: dict[str, dict], path: Path) -> Path:
    """One panel per manoeuvre and direction: highest entry speed passed against road mu,
    passive and controlled; regressions as red crosses, passes above the first failure as open
    circles, a line that fails at its lowest speed drawn below the range."""
    reach = env.envelope(records)
    panels = sorted({(man, direction) for man, direction, _ in reach})
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.8), squeeze=False)
    regressed = [env.point(r) for r in env.regressions(records)]
    above = [(env.point(r), mode) for r, mode in env.non_monotone(records)]
    for ax, (man, direction) in zip(axes[0], panels, strict=True):
        keys = sorted(k for k in reach if k[:2] == (man, direction))
        low = min(reach[k]["passive"].lowest for k in keys)
        high = max(reach[k]["passive"].highest for k in keys)
        for mode in env.MODES:
            mus = [k[2] + OFFSET[mode] for k in keys]
            values = [reach[k][mode].highest_pass for k in keys]
            shown = [v if v is not None else low - 2.5 for v in values]
            ax.plot(mus, shown, "-o", label=env.MODE_LABEL[mode], **STYLES[mode])
            for mu, v in zip(mus, values, strict=True):
                if v is None:
                    ax.plot(mu, low - 2.5, "v", ms=9, **STYLES[mode])
            extra = [(p.mu + OFFSET[mode], p.speed_kph) for p, m in above
                     if m == mode and (p.manoeuvre, p.direction) == (man, direction)]
            if extra:
                ax.plot(*zip(*extra, strict=True), "o", mfc="none", ms=7, ls="none",
                        label=f"{env.MODE_LABEL[mode]}: passes above its first failure",
                        **STYLES[mode])
        crosses = [(p.mu, p.speed_kph) for p in regressed
                   if (p.manoeuvre, p.direction) == (man, direction)]
        if crosses:
            ax.plot(*zip(*crosses, strict=True), "x", color="tab:red", ms=8, mew=2, ls="none",
                    label="regression (controlled fails, passive passes)")
        ax.axhline(low, color="0.6", lw=0.6, ls=":")
        ax.axhline(high, color="0.6", lw=0.6, ls=":")
        ax.set_ylim(low - 5.0, high + 5.0)
        ax.set_title(f"{man} {direction}")
        ax.set_xlabel("road friction mu")
        ax.set_ylabel("highest entry speed passed (km/h)")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("Safety envelope: highest entry speed passed below the first failure\n"
                 "(v: fails at the lowest speed; dotted: the grid's speed range)", fontsize=10)
    return save_figure(fig, path)


def plot_series(records: dict[str, dict], path: Path) -> Path:
    """FMVSS 126: yaw-rate ratios at COS + 1.0 / 1.75 s and the displacement at BOS + 1.07 s
    against handwheel amplitude, each vehicle and initial direction; failing runs crossed."""
    fig, (top, mid, bottom) = plt.subplots(3, 1, figsize=(11, 11), sharex=True)
    a_deg, top_amp = None, 0.0
    for (man, direction, _), line in env.lines(records).items():
        if man != env.SERIES:
            continue
        for mode in env.MODES:
            scores = [r["modes"][mode]["fmvss126"] for r in line]
            amp = [s["amplitude_deg"] for s in scores]
            a_deg = scores[0]["amplitude_deg"] / scores[0]["factor"]
            top_amp = max(top_amp, *amp)
            style = {**STYLES[mode], "ls": "-" if direction == "left" else "--"}
            label = f"{env.MODE_LABEL[mode]} {direction}-first"
            for ax, name in ((top, "ratio_1s"), (mid, "ratio_175s"), (bottom, "displacement")):
                scale = 100.0 if name.startswith("ratio") else 1.0
                ax.plot(amp, [scale * s[name] for s in scores], marker=".", label=label,
                        **style)
                bad = [(a, scale * s[name]) for a, s in zip(amp, scores, strict=True)
                       if s["verdict"] != "pass"]
                if bad:
                    ax.plot(*zip(*bad, strict=True), "x", color="tab:red", ms=6, ls="none")
    for ax, (dt, limit) in zip((top, mid), fmvss126.YAW_RATIO_LIMITS, strict=True):
        ax.axhline(100 * limit, color="tab:red", lw=0.8)
        ax.set_ylabel(f"yaw rate at COS + {dt:g} s\n(% of the reversal peak)")
    bottom.set_ylabel("lateral displacement at\nBOS + 1.07 s (m)")
    if a_deg is not None:
        start = fmvss126.DISPLACEMENT_FROM_FACTOR * a_deg
        bottom.hlines(fmvss126.DISPLACEMENT_MIN, start, max(top_amp, start), color="tab:red",
                      lw=0.8, label=f"1.83 m required from 5A = {start:.0f} deg")
        bottom.axvline(start, color="tab:red", lw=0.5, ls=":")
    bottom.set_xlabel("handwheel amplitude (deg); red crosses: the run fails")
    for ax in (top, mid, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(f"FMVSS 126 sine with dwell series, 80 km/h (A = {a_deg or 0:.1f} deg)")
    return save_figure(fig, path)

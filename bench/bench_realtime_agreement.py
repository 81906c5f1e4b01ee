"""Benchmark (not a test): real time over vcan0 against the offline lockstep run (ISO 3888-2,
or ``--manoeuvre``).

Issue 13's agreement figure: at each entry speed, the lockstep run (deterministic, run once)
and ``--repeats`` real-time runs (daemon and plant as processes on vcan0, a wall clock, the
bus's sensor-to-tick phase). Run it on a quiet host: a real-time run on a loaded one goes to
FAILSAFE on late inputs (shown beside the run) and measures the host, not the controller. A
row agrees when the verdict is the same and the speed loss is
within ``--tolerance-kph`` (1.5 km/h) of the lockstep one. Prints one line per run, a table per
speed and the share of agreeing runs; writes speed loss against entry speed to
``--out``/realtime_agreement.png, every run to ``--out``/realtime_agreement.json and the
candump log of each disagreeing run to ``--out``/disagreeing/.

    scripts/with-vcan -- .venv/bin/python bench/bench_realtime_agreement.py \
        [--manoeuvre iso3888_2] [--speeds 45 47.5 50 52.5 55] [--repeats 3] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

from fwid.offline.lockstep import Configs, RunSpec, run_lockstep
from fwid.offline.metrics import RunMetrics, compute_metrics
from fwid.offline.trace import BusTrace
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.rig.demo import run_over_bus


def figures(metrics: RunMetrics) -> dict[str, object]:
    return {"verdict": metrics.verdict, "speed_loss_kph": round(metrics.speed_loss_kph, 2),
            "cones": metrics.cones_struck, "max_ltr": round(metrics.max_true_ltr, 3),
            "max_predicted_ltr": round(metrics.max_predicted_ltr, 3),
            "rollover_s": round(metrics.mode_time.get("ROLLOVER_PREVENTION", 0.0), 2),
            "failsafe_s": metrics.failsafe_time}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--manoeuvre", default="iso3888_2",
                        help="name in config/manoeuvres/ (issue 13's figure: iso3888_2)")
    parser.add_argument("--speeds", type=float, nargs="+", default=[45, 47.5, 50, 52.5, 55])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--tolerance-kph", type=float, default=1.5)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--out", type=Path, default=Path("reports/realtime_agreement"))
    args = parser.parse_args()
    configs = Configs.load()
    kind = load_manoeuvre(args.manoeuvre).spec.kind
    rows: list[dict[str, object]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for speed in args.speeds:
            run = run_lockstep(RunSpec(args.manoeuvre, "active", speed), configs)
            lockstep = figures(compute_metrics(BusTrace(run.frames), run.plant_summary,
                                               configs.vehicle, kind))
            for repeat in range(args.repeats):
                workdir = Path(tmp) / f"{speed:g}-{repeat}"
                trace, summary, _ = run_over_bus(args.channel, workdir, args.manoeuvre, speed,
                                                 "left", "active")
                real_time = figures(compute_metrics(trace, summary, configs.vehicle, kind))
                agrees = (real_time["verdict"] == lockstep["verdict"]
                          and abs(float(real_time["speed_loss_kph"])  # type: ignore[arg-type]
                                  - float(lockstep["speed_loss_kph"]))  # type: ignore[arg-type]
                          <= args.tolerance_kph)
                rows.append({"speed_kph": speed, "repeat": repeat, "lockstep": lockstep,
                             "real_time": real_time, "agrees": agrees})
                if not agrees:   # keep the candump log of a disagreeing run for diagnosis
                    kept = args.out / "disagreeing" / f"{speed:g}-{repeat}.log"
                    kept.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy(workdir / "active" / "bus.log", kept)
                    real_time["bus_log"] = str(kept)
                print(json.dumps(rows[-1]), flush=True)
    print(f"\n{'km/h':>5} {'lockstep':<22} {'real time (each run)':<60} agree")
    for speed in args.speeds:
        mine = [r for r in rows if r["speed_kph"] == speed]
        lock = mine[0]["lockstep"]
        each = ", ".join(f"{r['real_time']['verdict']} {r['real_time']['speed_loss_kph']:.1f}"
                         + (f" (FAILSAFE {r['real_time']['failsafe_s']:.2f} s)"
                            if r["real_time"]["failsafe_s"] else "") for r in mine)
        print(f"{speed:>5g} {lock['verdict']} {lock['speed_loss_kph']:.1f} km/h, "
              f"{lock['cones']} cones{'':<4} {each:<60} "
              f"{sum(bool(r['agrees']) for r in mine)}/{len(mine)}")
    agreeing = sum(bool(r["agrees"]) for r in rows)
    print(f"agreeing runs: {agreeing} of {len(rows)} (same verdict, speed loss within "
          f"{args.tolerance_kph:g} km/h)")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "realtime_agreement.json").write_text(json.dumps(rows, indent=1))
    figure = plot(rows, args.tolerance_kph, args.manoeuvre, args.out / "realtime_agreement.png")
    print(f"plot: {figure}")
    return 0


def plot(rows: list[dict[str, object]], tolerance: float, manoeuvre: str, path: Path) -> Path:
    from fwid.offline.figures import plt, save_figure

    figure, axes = plt.subplots(figsize=(8, 4.5))
    speeds = sorted({float(r["speed_kph"]) for r in rows})  # type: ignore[arg-type]
    lock = [next(r["lockstep"]["speed_loss_kph"] for r in rows if r["speed_kph"] == s)
            for s in speeds]
    axes.fill_between(speeds, [v - tolerance for v in lock], [v + tolerance for v in lock],
                      color="grey", alpha=0.25, label=f"lockstep +/- {tolerance:g} km/h")
    axes.plot(speeds, lock, "k-o", label="lockstep")
    for verdict, marker in (("pass", "o"), ("fail", "x")):
        mine = [r for r in rows if r["real_time"]["verdict"] == verdict]
        axes.scatter([r["speed_kph"] for r in mine],
                     [r["real_time"]["speed_loss_kph"] for r in mine], marker=marker,
                     color="tab:blue" if verdict == "pass" else "tab:red",
                     label=f"real time over vcan0: {verdict}", zorder=3)
    axes.set(xlabel="entry speed [km/h]", ylabel="speed loss [km/h]",
             title=f"{manoeuvre}, controlled: real time over vcan0 against lockstep")
    axes.legend()
    return save_figure(figure, path)


if __name__ == "__main__":
    raise SystemExit(main())

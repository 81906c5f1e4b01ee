"""``fwid-offline``: run manoeuvres with plant and controller in one process, lockstep.

  run MANOEUVRE     one manoeuvre, passive and/or controlled: table, CSV/JSON, plots
  trace MANOEUVRE   one run tick by tick: handwheel, predicted / true LTR, mode, torques
  suite             the standard suite passive vs controlled: report.md, runs.csv, runs.json
  sweep MANOEUVRE   highest entry speed passed, by bisection (plus a grid check)
  sweeps            the issue's sweeps: fishhook left/right and ISO 3888-2 at mu 1.0 and 0.5
  robustness        fishhook 65 km/h and ISO 3888-2 with plant mismatch the controller is not told
  fmvss126          the FMVSS 126 series, both directions, passive and controlled (resumable)
  step-steers       step steers over amplitude x handwheel rate: false alarms, roll (resumable)
  grid              the regression grid and the safety envelope (parallel, resumable)
  campaign FILE     a robustness campaign on Dask: sampled cases, Parquet, report (resumable)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from fwid.config.loader import ConfigError
from fwid.plant_emulator.settings import Mismatch

if TYPE_CHECKING:
    from fwid.offline.runner import Case

MISMATCH_KEYS = [f.name for f in dataclasses.fields(Mismatch)]


def _mismatch(pairs: list[str], mu_scale: float | None) -> Mismatch:
    values: dict[str, float] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or key not in MISMATCH_KEYS:
            raise ValueError(f"--mismatch {pair!r}: expected KEY=VALUE with KEY one of "
                             f"{', '.join(MISMATCH_KEYS)}")
        try:
            values[key] = float(value)
        except ValueError:
            raise ValueError(f"--mismatch {pair!r}: {value!r} is not a number") from None
    if mu_scale is not None:
        values["friction_scale"] = mu_scale
    mismatch = Mismatch(**values)
    for f in dataclasses.fields(Mismatch):
        low, high = f.metadata.get("min"), f.metadata.get("max")
        value = getattr(mismatch, f.name)
        if low is not None and high is not None and not low <= value <= high:
            raise ValueError(f"--mismatch {f.name}={value:g}: out of {low:g}..{high:g}")
    return mismatch


def _case(args: argparse.Namespace, modes: tuple[str, ...]) -> Case:
    """The run the case arguments describe; loads the --controller tuning first."""
    from fwid.offline.lockstep import BUS_KNOBS
    from fwid.offline.runner import Case, use_controller_config

    if args.controller is not None:
        use_controller_config(args.controller)
        print(f"controller tuning: {args.controller}")
    bus = tuple((key, getattr(args, key)) for key in BUS_KNOBS
                if getattr(args, key) is not None)
    case = Case(args.manoeuvre, args.speed_kph, args.direction,
                _mismatch(args.mismatch, args.mu_scale), args.seed, modes,
                amplitude_factor=args.amplitude_factor, amplitude_deg=args.amplitude_deg,
                bus=bus, steer_rate_dps=args.steer_rate_dps)
    case.spec(modes[0])   # an impossible bus fault is refused before any run
    return case


def cmd_trace(args: argparse.Namespace) -> int:
    from fwid.offline.runner import configs, run_one
    from fwid.offline.tick_trace import format_rows, tick_rows, write_rows

    case = _case(args, (args.mode,))
    _, trace, _ = run_one(case.spec(args.mode))
    prediction = configs().tuning.prediction
    rows = tick_rows(trace, args.start, args.end, prediction.n_predict * prediction.step)
    print(f"{case.label} {args.mode}: {len(rows)} ticks")
    print(format_rows(rows))
    if args.csv is not None:
        write_rows(rows, args.csv)
        print(f"rows: {args.csv}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from fwid.offline.progress import ProgressBar
    from fwid.offline.report import (
        case_table,
        flat_rows,
        fmvss126_line,
        rtf_line,
        write_csv,
        write_json,
    )
    from fwid.offline.runner import expected_duration, run_case
    from fwid.offline.table import text_table

    modes = ("passive", "active") if args.mode == "both" else (args.mode,)
    case = _case(args, modes)
    total = expected_duration(args.manoeuvre, args.speed_kph)
    bars: dict[str, ProgressBar] = {}

    def progress(mode: str, t: float) -> None:
        if mode not in bars:
            for done in bars.values():
                done.finish()
            bars[mode] = ProgressBar(total, f"{case.label} {mode}")
        bars[mode](t)

    result = run_case(case, args.out, progress)
    for bar in bars.values():
        if bar.done < bar.total:
            bar.finish()
    print(f"{case.label}: {next(iter(result.metrics.values())).rule}")
    print(text_table(case_table(result)))
    for mode, m in result.metrics.items():
        if m.fmvss126 is not None:
            print(fmvss126_line(mode, m.fmvss126))
    print(rtf_line(result))
    rows = flat_rows([result])
    write_csv(rows, args.out / f"{case.label}.csv")
    write_json(rows, args.out / f"{case.label}.json")
    for plot in result.plots:
        print(f"plot: {plot}")
    print(f"figures: {args.out / case.label}.csv, .json")
    return 0


def cmd_suite(args: argparse.Namespace) -> int:
    from fwid.offline.report import summary_table
    from fwid.offline.suite import run_suite

    results, paths = run_suite(args.out, args.processes)
    print(summary_table(results))
    print(f"\nreport: {paths['report']}\ntables: {paths['csv']}, {paths['json']}")
    return 0


def _run_sweeps(specs, processes: int, out: Path, name: str) -> int:
    import multiprocessing

    from fwid.offline.progress import ProgressBar
    from fwid.offline.report import write_json
    from fwid.offline.sweep import grid_text, sweep_table

    bar = ProgressBar(len(specs), name, unit="bisections")
    bar(0)
    results = [None] * len(specs)
    with multiprocessing.get_context("fork").Pool(processes) as pool:
        for done, (index, result) in enumerate(
                pool.imap_unordered(_indexed_sweep, list(enumerate(specs))), start=1):
            results[index] = result
            bar(done, f"{result.spec.label}: {result.text}")
    bar.finish()
    table = sweep_table(results)
    print(table)
    grids = "\n".join(f"- {r.spec.label}: {grid_text(r)}" for r in results)
    rtfs = [f for r in results for f in r.real_time_factors]
    out.mkdir(parents=True, exist_ok=True)
    from fwid.offline.sweep import __doc__ as assumptions
    (out / f"{name}.md").write_text(
        f"# Speed sweeps (offline lockstep)\n\n{assumptions.strip()}\n\n{table}\n\n"
        f"Grid verdicts (P pass, F fail):\n\n{grids}\n\n"
        f"Offline closed-loop real-time factor over {len(rtfs)} runs: "
        f"min {min(rtfs):.1f}x, mean {sum(rtfs) / len(rtfs):.1f}x.\n", encoding="utf-8")
    write_json([r.as_dict() for r in results], out / f"{name}.json")
    print(f"\nreal-time factor over {len(rtfs)} runs: min {min(rtfs):.1f}x, "
          f"mean {sum(rtfs) / len(rtfs):.1f}x\nwritten: {out / name}.md, .json")
    return 0


def _indexed_sweep(item):
    from fwid.offline.sweep import run_sweep

    index, spec = item
    return index, run_sweep(spec)


def cmd_sweep(args: argparse.Namespace) -> int:
    from fwid.offline.sweep import SweepSpec

    specs = [SweepSpec(args.manoeuvre, args.direction, args.mu, mode, args.low, args.high,
                       args.tolerance, args.grid_step) for mode in ("passive", "active")]
    name = f"sweep_{args.manoeuvre}_{args.direction}_mu{args.mu:g}"
    return _run_sweeps(specs, args.processes, args.out, name)


def cmd_sweeps(args: argparse.Namespace) -> int:
    from fwid.offline.sweep import issue_sweeps

    specs = issue_sweeps(args.low, args.high, args.tolerance, args.grid_step)
    return _run_sweeps(specs, args.processes, args.out, "sweeps")


def cmd_robustness(args: argparse.Namespace) -> int:
    from fwid.offline import robustness
    from fwid.offline.report import write_report
    from fwid.offline.suite import run_cases

    cases = robustness.robustness_cases(args.fishhook_kph, tuple(args.iso_kph))
    results = run_cases(cases, args.out / "plots", args.processes, label="robustness")
    table = robustness.robustness_table(results)
    paths = write_report(results, args.out, "Robustness: plant mismatch the controller is not "
                         "told about", preamble=(robustness.__doc__ or "") + "\n\n" + table)
    print(table)
    print(f"\nreport: {paths['report']}")
    return 0


def _grid(points, out: Path, processes: int, name: str):
    """Run (or resume) ``points`` into ``out/results.jsonl``; log this invocation."""
    import json

    from fwid.offline.grid import load_results, run_grid

    records, info = run_grid(points, out / "results.jsonl", processes, name)
    log = out / "invocations.jsonl"
    with log.open("a", encoding="utf-8") as f:
        f.write(json.dumps(info) + "\n")
    invocations = [json.loads(line) for line in log.read_text(encoding="utf-8").splitlines()]
    print(f"{name}: {info['points_run']} points run now in {info['wall_time_s']:.0f} s on "
          f"{info['processes']} processes (commit {info['commit']}); "
          f"{len(load_results(out / 'results.jsonl'))} points in {out / 'results.jsonl'}")
    return records, invocations


def cmd_fmvss126(args: argparse.Namespace) -> int:
    from fwid.offline import envelope
    from fwid.offline.grid import fmvss126_points
    from fwid.offline.grid_plots import plot_series

    records, _ = _grid(fmvss126_points(args.mu), args.out, args.processes, "fmvss126")
    plot = plot_series(records, args.out / "fmvss126.png")
    report = envelope.series_report(records, plot.name)
    (args.out / "fmvss126.md").write_text(report + "\n", encoding="utf-8")
    print(envelope.series_verdict_table(records))
    print(f"\nreport: {args.out / 'fmvss126.md'}\nplot: {plot}")
    return 0


def cmd_step_steers(args: argparse.Namespace) -> int:
    from fwid.offline import step_steers as ss
    from fwid.offline.runner import configs

    speed = args.speed_kph if args.speed_kph is not None else ss.SPEED_KPH
    points = ss.step_steer_points(speed, args.direction,
                                  tuple(args.amplitudes or ss.AMPLITUDES_DEG),
                                  tuple(args.rates or ss.RATES_DPS))
    records, _ = _grid(points, args.out, args.processes, "step-steers")
    rows = ss.step_steer_rows(records)
    plot = ss.plot_step_steers(rows, speed, configs().tuning.supervisor.ltr_max,
                               args.out / "step_steers.png")
    table, summary = ss.step_steer_table(rows), ss.step_steer_summary(rows)
    (args.out / "step_steers.md").write_text(
        f"# Step steers\n\n{(ss.__doc__ or '').strip()}\n\n{summary}\n\n{table}\n\n"
        f"![step steers]({plot.name})\n", encoding="utf-8")
    print(table)
    print(f"\n{summary}\n\nreport: {args.out / 'step_steers.md'}\nplot: {plot}")
    return 0


def cmd_grid(args: argparse.Namespace) -> int:
    import json

    from fwid.offline import envelope
    from fwid.offline.grid import grid_points, load_results
    from fwid.offline.grid_plots import plot_envelope, plot_series

    if args.report_only:
        records = load_results(args.out / "results.jsonl")
        invocations = [json.loads(line) for line in
                       (args.out / "invocations.jsonl").read_text(encoding="utf-8").splitlines()]
    else:
        records, invocations = _grid(grid_points(), args.out, args.processes, "grid")
    plots = {"envelope": plot_envelope(records, args.out / "envelope.png"),
             "series": plot_series(records, args.out / "fmvss126.png")}
    report = envelope.grid_report(records, invocations, {k: p.name for k, p in plots.items()})
    (args.out / "grid.md").write_text(report + "\n", encoding="utf-8")
    c = envelope.counts(records)
    print(f"\n{c['points']} points ({c['runs']} runs), {c['regressions']} regressions, "
          f"{c['non_monotone']} non-monotone points, {c['false_alarms']} rollover false alarms"
          "\n")
    print(envelope.envelope_table(records))
    print()
    print(envelope.prediction_table(records))
    print()
    print(envelope.series_verdict_table(records))
    print(f"\nreport: {args.out / 'grid.md'}\nplots: {plots['envelope']}, {plots['series']}")
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    from fwid.offline.campaign.cli import run

    return run(args.file, args.scheduler, args.workers, args.out, args.case)


def _add_case_arguments(parser: argparse.ArgumentParser) -> None:
    """What one run is: the manoeuvre, its speed, direction, road, mismatch and tuning."""
    parser.add_argument("manoeuvre", help="name in config/manoeuvres/ (or a .yaml path)")
    parser.add_argument("--speed-kph", type=float, default=None,
                        help="entry speed (default: the manoeuvre file's)")
    parser.add_argument("--direction", choices=["left", "right"], default="left")
    parser.add_argument("--mu-scale", type=float, default=None,
                        help="plant road friction scale (Mismatch.friction_scale); the "
                             "controller is not told")
    parser.add_argument("--mismatch", nargs="*", default=[], metavar="KEY=VALUE",
                        help=f"plant mismatch, KEY one of {', '.join(MISMATCH_KEYS)}")
    parser.add_argument("--seed", type=int, default=0)
    amplitude = parser.add_mutually_exclusive_group()
    amplitude.add_argument("--amplitude-factor", type=float, default=None,
                           help="handwheel amplitude x the 0.3 g angle (default: the file's)")
    amplitude.add_argument("--amplitude-deg", type=float, default=None,
                           help="handwheel amplitude in deg (default: the file's factor x A)")
    parser.add_argument("--steer-rate-dps", type=float, default=None, metavar="DEG_S",
                        help="handwheel rate in deg/s (step steer, fishhook, slowly "
                             "increasing steer; default: the file's)")
    parser.add_argument("--controller", type=Path, default=None, metavar="YAML",
                        help="controller tuning instead of config/controller.yaml (a "
                             "calibration copy; checked against the same schema)")
    bus = parser.add_argument_group("bus faults between the plant and the tick (lockstep)")
    bus.add_argument("--tick-delay", type=float, default=None, metavar="S",
                     help="s from the sensor burst to the tick (default 0.001)")
    bus.add_argument("--tick-jitter", type=float, default=None, metavar="S",
                     help="each tick a further uniform 0..S later")
    bus.add_argument("--frame-latency", type=float, default=None, metavar="S",
                     help="each input frame a uniform 0..S late (a tick may come before it)")
    bus.add_argument("--frame-loss", type=float, default=None, metavar="P",
                     help="probability that a frame, either way, never arrives")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="fwid-offline", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Offline lockstep runner: plant emulator and controller core on a simulated "
                    "clock, frames through the DBC codec, deterministic.\n\n" + (__doc__ or ""))
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="one manoeuvre, passive and/or controlled")
    _add_case_arguments(run)
    run.add_argument("--mode", choices=["passive", "active", "both"], default="both")
    run.add_argument("--out", type=Path, default=Path("reports/run"))
    run.set_defaults(func=cmd_run)

    trace = sub.add_parser("trace", help="one run tick by tick: handwheel, predicted and true "
                                         "LTR, mode, commanded torques")
    _add_case_arguments(trace)
    trace.add_argument("--mode", choices=["passive", "active"], default="active")
    trace.add_argument("--from", dest="start", type=float, default=0.0, metavar="T0",
                       help="first tick printed, s since the run's first frame")
    trace.add_argument("--to", dest="end", type=float, default=math.inf, metavar="T1",
                       help="last tick printed (default: the end)")
    trace.add_argument("--csv", type=Path, default=None,
                       help="also write the rows there")
    trace.set_defaults(func=cmd_trace)

    suite = sub.add_parser("suite", help="the whole suite, passive vs controlled, with a report")
    suite.add_argument("--out", type=Path, default=Path("reports/suite"))
    suite.add_argument("--processes", type=int, default=2)
    suite.set_defaults(func=cmd_suite)

    for name, func, helptext in (("sweep", cmd_sweep, "bisection on entry speed"),
                                 ("sweeps", cmd_sweeps, "the issue's 8 sweeps x 2 modes")):
        p = sub.add_parser(name, help=helptext)
        if name == "sweep":
            p.add_argument("manoeuvre")
            p.add_argument("--direction", choices=["left", "right"], default="left")
            p.add_argument("--mu", type=float, default=1.0,
                           help="road friction (plant friction_scale); controller not told")
        p.add_argument("--low", type=float, default=30.0)
        p.add_argument("--high", type=float, default=120.0)
        p.add_argument("--tolerance", type=float, default=1.0)
        p.add_argument("--grid-step", type=float, default=5.0,
                       help="km/h of the monotonicity check grid (0: none)")
        p.add_argument("--processes", type=int, default=2)
        p.add_argument("--out", type=Path, default=Path("reports/sweeps"))
        p.set_defaults(func=func)

    rob = sub.add_parser("robustness", help="plant mismatch, one at a time and all together")
    rob.add_argument("--fishhook-kph", type=float, default=65.0)
    rob.add_argument("--iso-kph", type=float, nargs="+", default=[45.0, 55.0])
    rob.add_argument("--processes", type=int, default=2)
    rob.add_argument("--out", type=Path, default=Path("reports/robustness"))
    rob.set_defaults(func=cmd_robustness)

    for name, func, helptext, out in (
            ("fmvss126", cmd_fmvss126, "the FMVSS 126 series: per-run table, verdicts, plot",
             "reports/fmvss126"),
            ("grid", cmd_grid, "regression grid + safety envelope (table and PNG)",
             "reports/grid")):
        p = sub.add_parser(name, help=helptext)
        if name == "fmvss126":
            p.add_argument("--mu", type=float, default=1.0,
                           help="road friction (plant friction_scale); controller not told")
        else:
            p.add_argument("--report-only", action="store_true",
                           help="rebuild grid.md and the plots from OUT/results.jsonl as it is "
                                "(every line in it), running nothing")
        p.add_argument("--processes", type=int, default=os.cpu_count() or 1)
        p.add_argument("--out", type=Path, default=Path(out),
                       help="results.jsonl there is resumed: done points are not rerun")
        p.set_defaults(func=func)

    steps = sub.add_parser("step-steers", help="step steers over amplitude x handwheel rate: "
                           "false alarms and the controlled car's roll against passive")
    # (defaults None: offline/step_steers.py's, not imported to build the parser)
    steps.add_argument("--speed-kph", type=float, default=None, help="default 80")
    steps.add_argument("--direction", choices=["left", "right"], default="left")
    steps.add_argument("--amplitudes", type=float, nargs="+", default=None, metavar="DEG",
                       help="handwheel amplitudes (default 10 to 60 every 5)")
    steps.add_argument("--rates", type=float, nargs="+", default=None, metavar="DEG_S",
                       help="handwheel rates, deg/s (default 50 100 300 500)")
    steps.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    steps.add_argument("--out", type=Path, default=Path("reports/step_steers"),
                       help="results.jsonl there is resumed: done points are not rerun")
    steps.set_defaults(func=cmd_step_steers)

    camp = sub.add_parser("campaign", help="a robustness campaign on Dask (local cluster or "
                                           "--scheduler), Parquet results and a report")
    camp.add_argument("file", help="campaign YAML (or a name in config/campaigns/)")
    camp.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                      help="an existing Dask scheduler (default: a local cluster)")
    camp.add_argument("--workers", type=int, default=None,
                      help="local cluster worker processes, one thread each (default: cores)")
    camp.add_argument("--out", type=Path, default=None,
                      help="results directory, resumed if it holds this campaign's "
                           "(default: reports/campaigns/NAME)")
    camp.add_argument("--case", type=int, default=None, metavar="ID",
                      help="run this one case here, in this process, and print its row")
    camp.set_defaults(func=cmd_campaign)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, ConfigError) as error:
        print(f"fwid-offline: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

"""The HIL demo: the 65 km/h fishhook (the paper's case), passive then controlled, with the
daemon and the plant as separate processes on a real CAN interface, recorded by candump.

Prints what crossed the bus and the comparison table, writes the plot and the recordings.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from fwid.config.vehicle import load_vehicle
from fwid.offline.metrics import RunMetrics, compute_metrics
from fwid.offline.plots import plot_comparison
from fwid.offline.table import text_table
from fwid.offline.trace import BusTrace
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.rig.bus_summary import format_table, summarise
from fwid.rig.processes import Rig, RigError, read_candump_log, require_interface, wait_for_line

READY_TIMEOUT = 60.0     # s for the daemon to see valid inputs (imports are slow in UML)
RUN_TIMEOUT = 60.0       # s for the manoeuvre to finish


def run_over_bus(channel: str, workdir: Path, manoeuvre: str, speed_kph: float, direction: str,
                 mode: str) -> tuple[BusTrace, dict, str]:
    """One manoeuvre with real processes; returns the recorded trace, the plant's summary
    and the bus summary table."""
    run_dir = workdir / mode
    run_dir.mkdir(parents=True, exist_ok=True)
    rig = Rig(channel, run_dir)
    log_path, summary_path = run_dir / "bus.log", run_dir / "plant_summary.json"
    try:
        rig.candump(log_path)
        daemon = rig.daemon("--mode", mode)
        if not wait_for_line(daemon, f"bus {channel} open", READY_TIMEOUT):
            raise RigError(f"daemon did not start:\n{daemon.output()}")
        plant = rig.plant("--manoeuvre", manoeuvre, "--speed-kph", str(speed_kph),
                          "--direction", direction, "--summary", str(summary_path))
        plant.popen.wait(RUN_TIMEOUT)
        time.sleep(0.1)
        code, _ = daemon.stop()
        if code != 0:
            raise RigError(f"daemon exited {code}:\n{daemon.output()}")
    finally:
        rig.stop_all()
    frames = read_candump_log(log_path)
    return BusTrace(frames), json.loads(summary_path.read_text()), format_table(summarise(frames))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="fwid-demo", description=__doc__)
    parser.add_argument("--channel", default="vcan0")
    parser.add_argument("--manoeuvre", default="fishhook")
    parser.add_argument("--speed-kph", type=float, default=65.0)
    parser.add_argument("--direction", choices=["left", "right"], default="left")
    parser.add_argument("--out", type=Path, default=Path("reports/demo"))
    args = parser.parse_args(argv)
    try:
        require_interface(args.channel)
    except RigError as error:
        print(f"demo: {error}", file=sys.stderr)
        return 2
    vehicle = load_vehicle()
    kind = load_manoeuvre(args.manoeuvre).spec.kind
    traces: dict[str, BusTrace] = {}
    metrics: dict[str, RunMetrics] = {}
    for mode in ("passive", "active"):
        print(f"demo: {args.manoeuvre} at {args.speed_kph:g} km/h ({args.direction}), "
              f"{mode}, daemon and plant on {args.channel} ...", file=sys.stderr, flush=True)
        trace, summary, bus_table = run_over_bus(args.channel, args.out, args.manoeuvre,
                                                 args.speed_kph, args.direction, mode)
        traces[mode] = trace
        metrics[mode] = compute_metrics(trace, summary, vehicle, kind)
        print(f"\nWhat crossed {args.channel} ({mode} run):\n{bus_table}")
    print(f"\n{args.manoeuvre} {args.speed_kph:g} km/h {args.direction}, over {args.channel}:")
    print(text_table(metrics))
    verdicts = ", ".join(f"{mode} {m.verdict.upper()}" for mode, m in metrics.items())
    plot = plot_comparison(traces, f"{args.manoeuvre} {args.speed_kph:g} km/h {args.direction}"
                           f" over {args.channel}: {verdicts} ({metrics['active'].rule})",
                           args.out / f"{args.manoeuvre}_{args.speed_kph:g}kph.png")
    (args.out / "metrics.json").write_text(json.dumps(
        {mode: m.as_dict() for mode, m in metrics.items()}, indent=1))
    print(f"\nplot: {plot}\nrecordings and figures: {args.out}/")
    return 0


if __name__ == "__main__":
    sys.exit(main())

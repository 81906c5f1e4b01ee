"""Benchmark (not a test): the 65 km/h fishhook with spoofers on the bus, against the same run
without them and with the same attacker processes sending nothing (their CPU load alone).

Each run: daemon (active), plant, candump on vcan0; the attackers forge MOTOR_TORQUE_CMD after
every 10th genuine one (+-1000 N m, valid CRC and counter, wrong MAC) and DRIVER after every
genuine one (full throttle, controller off). Prints verdict, max |LTR| (true), max sideslip,
time in FAILSAFE and the refusals per run; writes the true LTR of each run against time to
``--out``/spoofer_fishhook.png.

    scripts/with-vcan -- .venv/bin/python bench/bench_spoofer_fishhook.py [--runs 1] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from fwid.config.vehicle import load_vehicle
from fwid.dbc.contract import Contract, FrameChecker
from fwid.offline.metrics import compute_metrics
from fwid.offline.trace import BusTrace
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.rig.processes import Rig, read_candump_log, wait_for_line

TORQUES = ["--set=TORQUE_CMD_FL=1000", "--set=TORQUE_CMD_FR=-1000",
           "--set=TORQUE_CMD_RL=1000", "--set=TORQUE_CMD_RR=-1000"]


def run(workdir: Path, attackers: str) -> dict[str, object]:
    rig = Rig("vcan0", workdir)
    log, summary_path = workdir / "bus.log", workdir / "plant_summary.json"
    try:
        recorder = rig.candump(log)
        daemon = rig.daemon()
        assert wait_for_line(daemon, "bus vcan0 open", 90), daemon.output()
        spies = []
        if attackers != "none":
            dry = ["--dry-run"] if attackers == "dry" else []
            spies = [rig.attacker("spoof", "--message", "MOTOR_TORQUE_CMD", "--every", "10",
                                  "--duration", "60", *TORQUES, *dry),
                     rig.attacker("spoof", "--message", "DRIVER", "--duration", "60",
                                  "--set=ACCEL_PEDAL=100", "--set=CTRL_ENABLE_REQ=0", *dry)]
            for spy in spies:
                assert wait_for_line(spy, "attacker: spoof", 90), spy.output()
        plant = rig.plant("--manoeuvre", "fishhook", "--speed-kph", "65", "--direction",
                          "left", "--summary", str(summary_path))
        plant.popen.wait(120)
        for spy in spies:
            spy.stop()
        daemon.stop()
        time.sleep(0.2)
        recorder.stop()
    finally:
        rig.stop_all()
    contract = Contract()
    frames = read_candump_log(log)
    summary = json.loads(summary_path.read_text())
    trace = BusTrace(frames, contract)
    metrics = compute_metrics(trace, summary, load_vehicle(),
                              load_manoeuvre("fishhook").spec.kind)
    checker = FrameChecker(contract)
    security = [checker.check(f.arbitration_id, bytes(f.data)).signals for f in frames
                if f.arbitration_id == contract.messages["CTRL_SECURITY"].frame_id]
    return {"attackers": attackers, "verdict": metrics.verdict,
            "max_ltr": metrics.max_true_ltr, "max_sideslip_deg": metrics.max_sideslip_deg,
            "failsafe_s": metrics.failsafe_time,
            "forged_commands_refused": summary["command_verdicts"].get("bad_mac", 0),
            "forged_inputs_refused": security[-1]["BAD_MAC_COUNT"] if security else 0,
            "lockouts": summary["motor_guard"]["lockouts"],
            "ltr": (trace.time("RIG_TRUTH_EVENTS").tolist(),
                    trace.signal("RIG_TRUTH_EVENTS", "TRUE_LTR").tolist())}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("reports/spoofer_fishhook"))
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.runs):
            for attackers in ("none", "dry", "spoofing"):
                workdir = Path(tmp) / f"{attackers}{k}"
                workdir.mkdir()
                rows.append(run(workdir, attackers))
                print(json.dumps({k: v for k, v in rows[-1].items() if k != "ltr"}),
                      flush=True)
    print(f"\n{'attackers':<10} {'verdict':<8} {'max LTR':>8} {'sideslip':>9} {'FAILSAFE':>9} "
          f"{'cmd refused':>12} {'inputs refused':>15} {'lockouts':>9}")
    for r in rows:
        print(f"{r['attackers']:<10} {r['verdict']:<8} {r['max_ltr']:>8.3f} "
              f"{r['max_sideslip_deg']:>8.1f}° {r['failsafe_s']:>8.2f}s "
              f"{r['forged_commands_refused']:>12} {r['forged_inputs_refused']:>15.0f} "
              f"{r['lockouts']:>9}")
    print(f"plot: {plot(rows, args.out / 'spoofer_fishhook.png')}")
    return 0


def plot(rows: list[dict[str, object]], path: Path) -> Path:
    from fwid.offline.figures import plt, save_figure

    figure, axes = plt.subplots(figsize=(9, 4.5))
    for r in rows:
        times, ltr = r["ltr"]  # type: ignore[misc]
        axes.plot(times, ltr, label=f"{r['attackers']}: {r['verdict']}, "
                                    f"max |LTR| {r['max_ltr']:.3f}")
    axes.axhline(0.75, color="grey", linestyle=":", label="LTR_max 0.75")
    axes.set(xlabel="time [s]", ylabel="true LTR",
             title="65 km/h fishhook (left), controlled, with and without spoofers on vcan0")
    axes.legend(loc="lower left")
    return save_figure(figure, path)


if __name__ == "__main__":
    raise SystemExit(main())

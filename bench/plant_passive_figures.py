"""Figures for the closing note: the passive (uncontrolled) plant in the fishhook and ISO 3888-2.

Passive = every 10 ms the motors are commanded the driver's pedal request split equally
(``Plant.driver_request_torques``). Prints, per fishhook entry speed and direction, max |LTR|,
two-wheel lift (time, inner-wheel height, NHTSA tip-up at 2 in) and max roll; then the highest
ISO 3888-2 entry speed (1 km/h steps) passed with no cone struck, both directions. Writes
``passive_fishhook.png`` to ``--out`` (default reports/passive): max |LTR|, max roll and lift
height against entry speed, and the 65 km/h fishhook's LTR, roll and lift-height traces.

    python bench/plant_passive_figures.py [--out DIR]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from fwid.config.vehicle import load_vehicle
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre, reference_steer_angle
from fwid.plant_emulator.settings import load_plant_settings


def run_passive(plant: Plant, limit: float = 60.0, trace: list | None = None) -> dict:
    """Run to the end; ``trace`` collects (t, LTR, roll deg, four lift heights mm) per 10 ms."""
    while not plant.finished() and plant.time < limit:
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
        if trace is not None:
            body = plant.body
            trace.append((plant.time, body.load_transfer_ratio, math.degrees(body.body_roll),
                          *(1000 * z for z in body.suspension.lift_heights)))
    return plant.summary()


def plot(rows: list[tuple], traces: dict[str, list], path: Path) -> None:
    from fwid.offline.figures import plt, save_figure

    fig, axes = plt.subplots(2, 3, figsize=(14, 7))
    for direction, marker in (("left", "o"), ("right", "s")):
        sel = [r for r in rows if r[1] == direction]
        speeds = [r[0] for r in sel]
        for ax, column, label in ((axes[0, 0], 2, "max |LTR|"), (axes[0, 1], 4, "max roll deg"),
                                  (axes[0, 2], 3, "two-wheel lift height mm")):
            ax.plot(speeds, [r[column] for r in sel], marker=marker, label=direction)
            ax.set_xlabel("fishhook entry speed km/h")
            ax.set_ylabel(label)
            ax.grid(True)
    axes[0, 2].axhline(50.8, color="k", linestyle="--", label="NHTSA tip-up 2 in")
    for direction, trace in traces.items():
        t = [r[0] for r in trace]
        axes[1, 0].plot(t, [r[1] for r in trace], label=direction)
        axes[1, 1].plot(t, [r[2] for r in trace], label=direction)
        for wheel, column in (("FL", 3), ("FR", 4), ("RL", 5), ("RR", 6)):
            axes[1, 2].plot(t, [r[column] for r in trace], label=f"{direction} {wheel}")
    for ax, label in ((axes[1, 0], "LTR"), (axes[1, 1], "body roll deg"),
                      (axes[1, 2], "tyre lift height mm")):
        ax.set_xlabel("time s (65 km/h fishhook)")
        ax.set_ylabel(label)
        ax.grid(True)
    for ax in axes.flat:
        ax.legend(fontsize=7)
    fig.suptitle("Passive plant: fishhook (issue 12: corner suspensions, compliant tyres)")
    print(f"wrote {save_figure(fig, path)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path("reports/passive"))
    out = parser.parse_args().out
    vehicle, settings = load_vehicle(), load_plant_settings()
    angle = reference_steer_angle(vehicle, settings)
    print(f"0.3 g handwheel angle (SIS, 80 km/h, 13.5 deg/s): {math.degrees(angle):.1f} deg; "
          f"fishhook amplitude 6.5x = {math.degrees(6.5 * angle):.1f} deg")
    print("\nPassive fishhook")
    print(f"{'km/h':>5} {'dir':>5} {'max|LTR|':>9} {'2-wheel lift':>12} {'lift s':>7} "
          f"{'height mm':>9} {'tip-up':>6} {'max roll deg':>12}")
    rows, traces = [], {}
    for speed in (50, 55, 60, 65, 70):
        for direction in ("left", "right"):
            man = load_scaled_manoeuvre("fishhook", vehicle, settings, entry_speed_kph=speed,
                                        direction=direction)
            trace = traces.setdefault(direction, []) if speed == 65 else None
            s = run_passive(Plant(vehicle, settings, man), trace=trace)
            rows.append((speed, direction, s["max_abs_ltr"], 1000 * s["max_lift_height"],
                         s["max_abs_roll_deg"]))
            print(f"{speed:>5} {direction:>5} {s['max_abs_ltr']:>9.3f} "
                  f"{'yes' if s['two_wheel_lift'] else 'no':>12} {s['two_wheel_lift_time']:>7.2f} "
                  f"{1000 * s['max_lift_height']:>9.1f} {'yes' if s['tip_up'] else 'no':>6} "
                  f"{s['max_abs_roll_deg']:>12.2f}")
    plot(rows, traces, out / "passive_fishhook.png")
    print("\nPassive ISO 3888-2 (throttle released at the gate)")
    for direction in ("left", "right"):
        best = None
        for speed in range(40, 101):
            man = load_manoeuvre("iso3888_2", entry_speed_kph=speed, direction=direction)
            s = run_passive(Plant(vehicle, settings, man))
            if s["cones_struck"] == 0 and not s["aborted"]:
                best = speed
            print(
                f"  {direction:>5} {speed:>3} km/h: cones {s['cones_struck']:>2}, "
                f"max |LTR| {s['max_abs_ltr']:.2f}, max dev {s['max_path_deviation']:.2f} m"
            )
            if s["cones_struck"] > 0 and best is not None and speed > best + 3:
                break
        print(f"ISO 3888-2 {direction}: highest entry speed without a cone strike: {best} km/h")


if __name__ == "__main__":
    main()

"""Figures for the closing note: the passive (uncontrolled) plant in the fishhook and ISO 3888-2.

Passive = every 10 ms the motors are commanded the driver's pedal request split equally
(``Plant.driver_request_torques``). Prints, per fishhook entry speed and direction, max |LTR|,
two-wheel lift (time, inner-wheel height, NHTSA tip-up at 2 in) and max roll; then the highest
ISO 3888-2 entry speed (1 km/h steps) passed with no cone struck, both directions.

    python bench/plant_passive_figures.py
"""

from __future__ import annotations

import math

from fwid.config.vehicle import load_vehicle
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre, reference_steer_angle
from fwid.plant_emulator.settings import load_plant_settings


def run_passive(plant: Plant, limit: float = 60.0) -> dict:
    while not plant.finished() and plant.time < limit:
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
    return plant.summary()


def main() -> None:
    vehicle, settings = load_vehicle(), load_plant_settings()
    angle = reference_steer_angle(vehicle, settings)
    print(f"0.3 g handwheel angle (SIS, 80 km/h, 13.5 deg/s): {math.degrees(angle):.1f} deg; "
          f"fishhook amplitude 6.5x = {math.degrees(6.5 * angle):.1f} deg")  # fmt: skip
    print("\nPassive fishhook")
    print(f"{'km/h':>5} {'dir':>5} {'max|LTR|':>9} {'2-wheel lift':>12} {'lift s':>7} "
          f"{'height mm':>9} {'tip-up':>6} {'max roll deg':>12}")  # fmt: skip
    for speed in (50, 55, 60, 65, 70):
        for direction in ("left", "right"):
            man = load_scaled_manoeuvre("fishhook", vehicle, settings, entry_speed_kph=speed,
                                        direction=direction)
            s = run_passive(Plant(vehicle, settings, man))
            print(f"{speed:>5} {direction:>5} {s['max_abs_ltr']:>9.3f} "
                  f"{'yes' if s['two_wheel_lift'] else 'no':>12} {s['two_wheel_lift_time']:>7.2f} "
                  f"{1000 * s['max_lift_height']:>9.1f} {'yes' if s['tip_up'] else 'no':>6} "
                  f"{s['max_abs_roll_deg']:>12.2f}")  # fmt: skip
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

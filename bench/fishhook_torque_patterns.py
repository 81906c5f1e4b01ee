"""What the in-wheel motors can buy in a fishhook: fixed torque patterns against the controller.

The plant emulator runs the NHTSA fishhook with the controller in the loop until the steer
starts; from then on a pattern replaces the controller's torques or the controller goes on,
every command through the daemon's safety limiter (daemon.yaml safety:), as the daemon sends it.
Prints the true max |LTR|, two-wheel lift and max |sideslip| for each, both directions. A
pattern that beats the controller here shows what a better control law could reach with the
same motors (issue 13: true max |LTR| <= 0.75 up to 75 km/h); it is not a control law (it
knows the manoeuvre, and spins the car where its sideslip says so).

    python bench/fishhook_torque_patterns.py [--speed-kph 75]
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from bench_controller import to_measurements

from fwid.config.vehicle import load_vehicle
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.measurements import Measurements, Quad
from fwid.daemon.core.tuning import load_tuning
from fwid.daemon.safety import SafetyLimiter
from fwid.daemon.settings import load_daemon_settings
from fwid.dbc.enums import CommandState
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.reference import load_scaled_manoeuvre
from fwid.plant_emulator.settings import load_plant_settings

Pattern = Callable[[Measurements], Quad]
TICK = 0.01            # s
STEER_START = 0.02     # rad of handwheel: the steer has started
MAX_TORQUE = load_vehicle().motor.peak_torque     # N m per wheel


def counter_yaw(lead: float) -> Pattern:
    """Every motor at its limit against the yaw the driver asks for: left wheels driven and
    right ones braked while the handwheel, extrapolated ``lead`` s at its present rate, points
    left; the mirror image when it points right."""
    def pattern(m: Measurements) -> Quad:
        ahead = m.steering_wheel_angle + m.steering_wheel_rate * lead
        side = MAX_TORQUE if ahead > 0.0 else -MAX_TORQUE
        return (side, -side, side, -side)
    return pattern


def constant(torque: float) -> Pattern:
    return lambda m: (torque, torque, torque, torque)


def run(speed_kph: float, direction: str, pattern: Pattern | None) -> dict:
    vehicle, settings = load_vehicle(), load_plant_settings()
    manoeuvre = load_scaled_manoeuvre("fishhook", vehicle, settings, entry_speed_kph=speed_kph,
                                      direction=direction)
    plant = Plant(vehicle, settings, manoeuvre, seed=1)
    controller = StabilityController(vehicle, load_tuning())
    safety = load_daemon_settings().safety
    limiter = SafetyLimiter(safety.max_torque, safety.max_torque_rate)
    steering = False
    while not plant.finished():
        plant.step(TICK)
        m = to_measurements(plant.time, plant.sensor_signals())
        commands, _ = controller.step(m)
        steering = steering or abs(m.steering_wheel_angle) > STEER_START
        wanted = pattern(m) if steering and pattern is not None else commands.torques
        plant.apply_motor_commands(limiter.limit(wanted, TICK), CommandState.ACTIVE)
    return plant.summary()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-kph", type=float, default=75.0)
    args = parser.parse_args()
    patterns: dict[str, Pattern | None] = {
        "the controller (config/controller.yaml)": None,
        "no torque": constant(0.0),
        "every motor braking at its limit": constant(-MAX_TORQUE),
    }
    patterns |= {f"counter-yaw at the limit, switched {lead:.2f} s ahead": counter_yaw(lead)
                 for lead in (0.0, 0.05, 0.10, 0.15)}
    print(f"fishhook {args.speed_kph:g} km/h, dry: true max |LTR| / two-wheel lift / max "
          f"|sideslip| deg, left and right")
    for label, pattern in patterns.items():
        figures = []
        for direction in ("left", "right"):
            s = run(args.speed_kph, direction, pattern)
            lift = "lift" if s["two_wheel_lift"] else "no lift"
            figures.append(f"{s['max_abs_ltr']:.3f} / {lift} / {s['max_abs_sideslip_deg']:5.1f}")
        print(f"  {label:52s} {figures[0]:24s} {figures[1]}", flush=True)


if __name__ == "__main__":
    main()

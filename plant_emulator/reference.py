"""The handwheel angle that gives 0.3 g on this vehicle, measured by running the test.

NHTSA's slowly increasing steer (``config/manoeuvres/slowly_increasing_steer.yaml``: 80 km/h,
13.5 deg/s, speed held) is run to the left and to the right on the passive plant; in each run
the handwheel angle at which the true lateral acceleration first reaches 0.3 g is found by
linear interpolation between 10 ms samples, and the two magnitudes are averaged (NHTSA averages
three runs each way; the plant is deterministic, so one each is the same average). The result
depends on the vehicle and the plant settings, so it is cached per their content, in memory and
in ``$XDG_CACHE_HOME/fwid-plant/`` (default ``~/.cache``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import replace
from pathlib import Path

from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.plant_emulator.settings import PlantSettings, Sensors

TARGET_G = 0.3
_memory: dict[str, float] = {}


def _cache_file() -> Path:
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "fwid-plant" / "reference_angles.json"


def _key(vehicle: VehicleConfig, settings: PlantSettings, manoeuvre_text: str) -> str:
    quiet = replace(settings, sensors=Sensors(noise={}, bias={}))  # noise does not matter
    text = repr(vehicle) + repr(quiet) + manoeuvre_text
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def measure_steer_angle_at(
    vehicle: VehicleConfig, settings: PlantSettings, direction: str, target_g: float = TARGET_G
) -> float:
    """Handwheel angle magnitude (rad) where |a_y| first reaches ``target_g`` in a SIS run."""
    from fwid.plant_emulator.manoeuvres import load_manoeuvre
    from fwid.plant_emulator.plant import Plant

    plant = Plant(vehicle, settings, load_manoeuvre("slowly_increasing_steer",
                                                    direction=direction))  # fmt: skip
    target = target_g * GRAVITY
    previous = None
    while not plant.finished():
        plant.apply_motor_commands(plant.driver_request_torques(), "PASSIVE")
        plant.step(0.01)
        if plant.manoeuvre.phase != 2:  # RUN
            continue
        sample = (abs(plant.driver.steer_wheel_angle), abs(plant.body.lat_accel))
        if sample[1] >= target and previous is not None:
            (a0, y0), (a1, y1) = previous, sample
            return a0 + (a1 - a0) * (target - y0) / (y1 - y0)
        previous = sample
    raise RuntimeError(f"slowly increasing steer ({direction}) never reached {target_g} g")


def reference_steer_angle(vehicle: VehicleConfig, settings: PlantSettings) -> float:
    """The 0.3 g handwheel angle (rad), mean of left and right runs; cached."""
    from fwid.plant_emulator.manoeuvres import MANOEUVRE_DIR

    text = (MANOEUVRE_DIR / "slowly_increasing_steer.yaml").read_text(encoding="utf-8")
    key = _key(vehicle, settings, text)
    if key in _memory:
        return _memory[key]
    path = _cache_file()
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        stored = {}
    if key not in stored:
        left = measure_steer_angle_at(vehicle, settings, "left")
        right = measure_steer_angle_at(vehicle, settings, "right")
        stored[key] = {"angle": 0.5 * (left + right), "left": left, "right": right}
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(stored, indent=1), encoding="utf-8")
        except OSError:
            pass  # a read-only home only costs a re-run next time
    _memory[key] = float(stored[key]["angle"])
    return _memory[key]


def describe(angle: float) -> str:
    return f"{math.degrees(angle):.1f} deg"

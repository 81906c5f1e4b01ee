"""The handwheel angle that gives 0.3 g on this vehicle, measured by running the test.

NHTSA's slowly increasing steer (``config/manoeuvres/slowly_increasing_steer.yaml``: 80 km/h,
13.5 deg/s, speed held) is run to the left and to the right on the passive plant; in each run
the handwheel angle at which the true lateral acceleration first reaches 0.3 g is found by
linear interpolation between 10 ms samples, and the two magnitudes are averaged (NHTSA averages
three runs each way; the plant is deterministic, so one each is the same average).

The result depends on the vehicle and the plant settings, so a :class:`ReferenceAngleCache`
keeps it by their content: in memory, and in a JSON file when it has a ``path``. The process's
default cache (:func:`default_cache`) writes ``$XDG_CACHE_HOME/fwid-plant/reference_angles.json``
(``FWID_REFERENCE_CACHE`` names another file; empty: memory only); the test suite swaps in a
memory-only one (:func:`set_default_cache`).

Manoeuvres take the angle as an argument (``load_manoeuvre(..., reference_angle=...)``);
:func:`load_scaled_manoeuvre` measures it where a manoeuvre needs it, so the manoeuvre module
never runs a plant.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from dataclasses import replace
from pathlib import Path

from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.dbc.enums import CommandState, ManoeuvrePhase
from fwid.plant_emulator.manoeuvres import MANOEUVRE_DIR, Manoeuvre, load_manoeuvre
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.settings import PlantSettings, Sensors

TARGET_G = 0.3
SIS = "slowly_increasing_steer"
CACHE_VARIABLE = "FWID_REFERENCE_CACHE"


class ReferenceAngleUnreachable(ValueError):
    """The slowly increasing steer never reached the target lateral acceleration (a road whose
    friction is below it): the 0.3 g angle A, and every amplitude given in A, is undefined."""


class ReferenceAngleCache:
    """Measured angles by key; persisted to ``path`` (JSON) unless it is None."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self._memory: dict[str, float] = {}

    def __repr__(self) -> str:
        return f"ReferenceAngleCache(path={self.path!r})"

    def get(self, key: str) -> float | None:
        if key not in self._memory and self.path is not None:
            stored = _read(self.path)
            if key in stored:
                self._memory[key] = float(stored[key]["angle"])
        return self._memory.get(key)

    def put(self, key: str, left: float, right: float) -> float:
        angle = 0.5 * (left + right)
        self._memory[key] = angle
        if self.path is not None:
            stored = _read(self.path)
            stored[key] = {"angle": angle, "left": left, "right": right}
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                self.path.write_text(json.dumps(stored, indent=1), encoding="utf-8")
            except OSError as exc:   # a read-only cache costs a re-run in the next process
                logging.getLogger("fwid.plant").warning(
                    "reference angle not cached in %s: %s", self.path, exc.strerror)
        return angle


def _read(path: Path) -> dict[str, dict[str, float]]:
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return stored if isinstance(stored, dict) else {}


def default_cache_path() -> Path | None:
    """``$FWID_REFERENCE_CACHE`` if set (empty: None), else the XDG cache file."""
    if CACHE_VARIABLE in os.environ:
        return Path(os.environ[CACHE_VARIABLE]) if os.environ[CACHE_VARIABLE] else None
    base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return base / "fwid-plant" / "reference_angles.json"


_default: ReferenceAngleCache | None = None


def default_cache() -> ReferenceAngleCache:
    """The process's cache, created at first use at :func:`default_cache_path`."""
    global _default
    if _default is None:
        _default = ReferenceAngleCache(default_cache_path())
    return _default


def set_default_cache(cache: ReferenceAngleCache) -> None:
    global _default
    _default = cache


def _key(vehicle: VehicleConfig, settings: PlantSettings, manoeuvre_text: str) -> str:
    quiet = replace(settings, sensors=Sensors(noise={}, bias={}))  # noise does not matter
    text = repr(vehicle) + repr(quiet) + manoeuvre_text
    return hashlib.sha256(text.encode()).hexdigest()[:24]


def measure_steer_angle_at(
    vehicle: VehicleConfig, settings: PlantSettings, direction: str, target_g: float = TARGET_G
) -> float:
    """Handwheel angle magnitude (rad) where |a_y| first reaches ``target_g`` in a SIS run."""
    manoeuvre = load_manoeuvre(SIS, direction=direction)
    plant = Plant(vehicle, settings, manoeuvre)
    target = target_g * GRAVITY
    previous = None
    while not plant.finished():
        plant.apply_motor_commands(plant.driver_request_torques(), CommandState.PASSIVE)
        plant.step(0.01)
        if manoeuvre.phase is not ManoeuvrePhase.RUN:
            continue
        sample = (abs(plant.driver.steer_wheel_angle), abs(plant.body.lat_accel))
        if sample[1] >= target and previous is not None:
            (a0, y0), (a1, y1) = previous, sample
            return a0 + (a1 - a0) * (target - y0) / (y1 - y0)
        previous = sample
    raise ReferenceAngleUnreachable(
        f"slowly increasing steer ({direction}) never reached {target_g} g on this road, so an "
        f"amplitude in multiples of that angle is undefined: give it in degrees instead")


def reference_steer_angle(vehicle: VehicleConfig, settings: PlantSettings,
                          cache: ReferenceAngleCache | None = None) -> float:
    """The 0.3 g handwheel angle (rad), mean of left and right runs; from ``cache`` (default:
    :func:`default_cache`) when it has it."""
    cache = cache if cache is not None else default_cache()
    text = (MANOEUVRE_DIR / f"{SIS}.yaml").read_text(encoding="utf-8")
    key = _key(vehicle, settings, text)
    angle = cache.get(key)
    if angle is None:
        left = measure_steer_angle_at(vehicle, settings, "left")
        right = measure_steer_angle_at(vehicle, settings, "right")
        angle = cache.put(key, left, right)
    return angle


def load_scaled_manoeuvre(
    name_or_path: str | Path, vehicle: VehicleConfig, settings: PlantSettings, *,
    entry_speed_kph: float | None = None, direction: str | None = None,
    cache: ReferenceAngleCache | None = None,
) -> Manoeuvre:
    """:func:`load_manoeuvre` with the reference angle this vehicle and plant need, measured
    (or taken from ``cache``) only if the manoeuvre scales its amplitude by it."""
    manoeuvre = load_manoeuvre(name_or_path, entry_speed_kph, direction)
    if manoeuvre.needs_reference_angle:
        manoeuvre.reference_angle = reference_steer_angle(vehicle, settings, cache)
    return manoeuvre

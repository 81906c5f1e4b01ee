"""Manoeuvres as data (``config/manoeuvres/*.yaml``) and the driver that performs them.

Every manoeuvre starts straight at its entry speed (SETTLE: the driver holds speed with the
pedals for ``settle_time``), then RUN applies the manoeuvre's steering program and throttle
rule (``hold`` speed, ``release`` = coast, ``full`` accelerator, ``brake``), then DONE.
Angles scaled by ``amplitude_factor`` multiply the handwheel angle that gives 0.3 g in this
vehicle's slowly-increasing-steer test, passed in as ``reference_angle`` (``reference.py``
measures it by running that test on the plant, and ``load_scaled_manoeuvre`` passes it).
Steering robots (fishhook, sine with dwell, step, SIS) command the handwheel exactly;
path-following manoeuvres use a pure-pursuit driver with a rate-limited, lagging arm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from fwid.config.loader import ConfigError, bounds, load_file
from fwid.config.vehicle import GRAVITY, VehicleConfig
from fwid.dbc.enums import ManoeuvrePhase
from fwid.plant_emulator.body import Body
from fwid.plant_emulator.courses import COURSES, Course
from fwid.plant_emulator.driver import (
    DriverInputs,
    HandwheelActuator,
    SpeedHolder,
    pure_pursuit_steer,
)
from fwid.plant_emulator.settings import CONFIG_DIR, PlantSettings

MANOEUVRE_DIR = CONFIG_DIR / "manoeuvres"
KINDS = ("straight_line", "slowly_increasing_steer", "fishhook", "step_steer",
         "sine_with_dwell", "lane_change", "constant_radius")
THROTTLE_RULES = ("hold", "release", "full", "brake")
KPH = 1.0 / 3.6


@dataclass(frozen=True)
class ManoeuvreSpec:
    """Schema of one manoeuvre file; fields a kind does not use stay unset."""

    kind: str
    description: str
    entry_speed_kph: float = field(metadata=bounds(0.0, 200.0))
    direction: str = "left"  # first steer (or lane change) to the left / right
    settle_time: float = field(default=2.0, metadata=bounds(0.0, 60.0))
    run_time: float = field(default=10.0, metadata=bounds(0.1, 3600.0))  # s, RUN ends at most
    throttle: str = "hold"
    pedal: float = field(default=1.0, metadata=bounds(0.0, 1.0))  # for full / brake
    amplitude_factor: float | None = field(default=None, metadata=bounds(0.1, 20.0))
    amplitude_deg: float | None = field(default=None, metadata=bounds(0.0, 1000.0))
    max_amplitude_deg: float | None = field(default=None, metadata=bounds(1.0, 1000.0))
    steer_rate_dps: float | None = field(default=None, metadata=bounds(0.1, 3000.0))
    return_rate_dps: float | None = field(default=None, metadata=bounds(0.1, 3000.0))
    hold_time: float | None = field(default=None, metadata=bounds(0.0, 60.0))
    countersteer_roll_rate_dps: float | None = field(default=None, metadata=bounds(0.0, 20.0))
    frequency_hz: float | None = field(default=None, metadata=bounds(0.05, 5.0))
    dwell_time: float | None = field(default=None, metadata=bounds(0.0, 5.0))
    end_lat_accel_g: float | None = field(default=None, metadata=bounds(0.05, 2.0))
    course: str | None = None
    radius: float | None = field(default=None, metadata=bounds(5.0, 1000.0))
    speed_ramp: float | None = field(default=None, metadata=bounds(0.0, 5.0))  # m/s^2
    preview_time: float = field(default=0.9, metadata=bounds(0.05, 5.0))  # s, path driver
    min_preview: float = field(default=6.0, metadata=bounds(0.5, 50.0))  # m
    arm_rate_dps: float = field(default=1000.0, metadata=bounds(10.0, 3000.0))
    arm_time_constant: float = field(default=0.08, metadata=bounds(0.0, 1.0))  # s
    after_time: float = field(default=2.0, metadata=bounds(0.0, 60.0))  # s after the program
    controller_enable: bool = True

    def validate(self) -> str | None:
        needs = {
            "slowly_increasing_steer": ("steer_rate_dps", "end_lat_accel_g", "max_amplitude_deg"),
            "fishhook": ("amplitude_factor", "steer_rate_dps", "hold_time",
                         "countersteer_roll_rate_dps", "return_rate_dps"),
            "step_steer": ("steer_rate_dps",),
            "sine_with_dwell": ("amplitude_factor", "frequency_hz", "dwell_time"),
            "lane_change": ("course",),
            "constant_radius": ("radius", "speed_ramp"),
        }
        if self.kind not in KINDS:
            return f"kind: expected one of {list(KINDS)}"
        if self.direction not in ("left", "right"):
            return "direction: expected left or right"
        if self.throttle not in THROTTLE_RULES:
            return f"throttle: expected one of {list(THROTTLE_RULES)}"
        if self.course is not None and self.course not in COURSES:
            return f"course: expected one of {list(COURSES)}"
        for name in needs.get(self.kind, ()):
            if getattr(self, name) is None:
                return f"{name}: missing key (needed by {self.kind})"
        if self.kind == "step_steer" and (self.amplitude_deg is None) == (
            self.amplitude_factor is None
        ):
            return "amplitude_deg: give exactly one of amplitude_deg and amplitude_factor"
        return None


def load_manoeuvre(
    name_or_path: str | Path, entry_speed_kph: float | None = None, direction: str | None = None,
    reference_angle: float | None = None,
) -> Manoeuvre:
    """A fresh manoeuvre from ``config/manoeuvres/<name>.yaml`` or a path, with overrides.
    ``reference_angle`` (rad, the 0.3 g handwheel angle) is needed where the file scales its
    amplitude by ``amplitude_factor`` (see :attr:`Manoeuvre.needs_reference_angle`)."""
    path = Path(name_or_path)
    if path.suffix != ".yaml":
        path = MANOEUVRE_DIR / f"{name_or_path}.yaml"
    spec = load_file(path, ManoeuvreSpec)
    if entry_speed_kph is not None:
        if not 0.0 <= entry_speed_kph <= 200.0:
            raise ConfigError(f"{path}: entry_speed_kph: {entry_speed_kph} out of 0..200")
        spec = replace(spec, entry_speed_kph=float(entry_speed_kph))
    if direction is not None:
        if direction not in ("left", "right"):
            raise ConfigError(f"{path}: direction: expected left or right, got {direction!r}")
        spec = replace(spec, direction=direction)
    return Manoeuvre(spec, name=path.stem, reference_angle=reference_angle)


class Manoeuvre:
    """One run of a manoeuvre: a state machine that returns the driver's inputs."""

    def __init__(self, spec: ManoeuvreSpec, name: str,
                 reference_angle: float | None = None) -> None:
        self.spec = spec
        self.name = name
        self.sign = 1.0 if spec.direction == "left" else -1.0
        self.initial_speed = spec.entry_speed_kph * KPH
        self.controller_enable = spec.controller_enable
        self.phase: ManoeuvrePhase = ManoeuvrePhase.IDLE
        self.cones_struck = 0
        self.path_deviation = 0.0
        self.max_path_deviation = 0.0
        self.reference_angle = reference_angle  # rad, the 0.3 g handwheel angle, if given
        self.amplitude = 0.0  # rad, the program's handwheel amplitude
        self.course: Course | None = None
        self._vehicle: VehicleConfig | None = None
        self._run_start = 0.0
        self._stage = 0
        self._stage_start = 0.0
        self._roll_rate_peak = 0.0
        self._angle = 0.0

    # --- setup ------------------------------------------------------------------------------
    @property
    def needs_reference_angle(self) -> bool:
        """The amplitude is a factor of the 0.3 g handwheel angle."""
        return self.spec.amplitude_factor is not None

    def bind(self, vehicle: VehicleConfig, settings: PlantSettings) -> None:
        """Resolve vehicle-dependent quantities (amplitude, course, footprint)."""
        spec = self.spec
        self._vehicle = vehicle
        self._settings = settings
        self.speed = SpeedHolder(vehicle)
        self.arm = HandwheelActuator(math.radians(spec.arm_rate_dps), spec.arm_time_constant)
        if spec.amplitude_factor is not None:
            if self.reference_angle is None:
                raise ValueError(f"{self.name}: amplitude_factor needs the 0.3 g reference "
                                 "angle (plant_emulator.reference.load_scaled_manoeuvre)")
            self.amplitude = spec.amplitude_factor * self.reference_angle
        elif spec.amplitude_deg is not None:
            self.amplitude = math.radians(spec.amplitude_deg)
        if spec.max_amplitude_deg is not None and spec.kind != "slowly_increasing_steer":
            self.amplitude = min(self.amplitude, math.radians(spec.max_amplitude_deg))
        if spec.course is not None:
            self.course = COURSES[spec.course](vehicle.body.width, self.sign)
        self.settle_distance = self.initial_speed * spec.settle_time
        self.target_speed = self.initial_speed

    def abort(self) -> None:
        if self.phase not in (ManoeuvrePhase.DONE, ManoeuvrePhase.ABORTED):
            self.phase = ManoeuvrePhase.ABORTED

    # --- the driver -------------------------------------------------------------------------
    def drive(self, time: float, dt: float, body: Body) -> DriverInputs:
        """Inputs for the next ``dt`` seconds given the true vehicle state."""
        spec = self.spec
        if self.phase == ManoeuvrePhase.IDLE:
            self.phase = ManoeuvrePhase.SETTLE
        if self.phase == ManoeuvrePhase.SETTLE and self._settled(time, body):
            self.phase = ManoeuvrePhase.RUN
            self._run_start = time
            self._stage_start = time
        x_course = body.x - self.settle_distance
        if self.course is not None:
            b = self._vehicle.body
            g = self._settings.geometry
            self.cones_struck = self.course.check_cones(
                x_course, body.y, body.yaw, b.cg_to_front_axle + g.front_overhang,
                b.cg_to_rear_axle + g.rear_overhang, 0.5 * b.width,
            )
            self.path_deviation = body.y - self.course.reference_y(x_course)
            if 0.0 <= x_course <= self.course.end:
                self.max_path_deviation = max(self.max_path_deviation, abs(self.path_deviation))
        if self.phase in (ManoeuvrePhase.DONE, ManoeuvrePhase.ABORTED):
            return DriverInputs(self.arm.angle, 0.0, 0.0, 0.0)
        run_time = time - self._run_start if self.phase == ManoeuvrePhase.RUN else 0.0
        angle, robot = self._steering(run_time, dt, body, x_course)
        if robot:
            rate = (angle - self._angle) / dt
            self._angle = angle
            self.arm.angle, self.arm.rate = angle, rate
        else:
            self.arm.track(angle, dt)
            self._angle = self.arm.angle
        accel, brake = self._pedals(run_time, dt, body)
        if self.phase == ManoeuvrePhase.RUN and run_time >= spec.run_time:
            self.phase = ManoeuvrePhase.DONE
        return DriverInputs(self.arm.angle, self.arm.rate, accel, brake)

    def _settled(self, time: float, body: Body) -> bool:
        if self.course is not None:
            return body.x >= self.settle_distance  # RUN starts at the entry gate
        return time >= self.spec.settle_time

    def _pedals(self, run_time: float, dt: float, body: Body) -> tuple[float, float]:
        spec = self.spec
        rule = spec.throttle if self.phase == ManoeuvrePhase.RUN else "hold"
        if rule == "hold":
            target = self.initial_speed
            if spec.kind == "constant_radius" and self.phase == ManoeuvrePhase.RUN:
                target += spec.speed_ramp * run_time
            return self.speed.pedals(target, body.vx, dt)
        if rule == "full":
            return spec.pedal, 0.0
        if rule == "brake":
            if body.vx < 0.05:
                self.phase = ManoeuvrePhase.DONE
            return 0.0, spec.pedal
        return 0.0, 0.0  # release: coast

    def _steering(
        self, run_time: float, dt: float, body: Body, x_course: float
    ) -> tuple[float, bool]:
        """Desired handwheel angle (rad) and whether a steering robot applies it exactly."""
        spec, s = self.spec, self.sign
        kind = spec.kind
        if kind == "lane_change":
            return self._follow_course(body, x_course), False
        if kind == "constant_radius":
            return self._follow_circle(body), False
        if self.phase != ManoeuvrePhase.RUN:
            if kind == "straight_line" or spec.settle_time > 0.0:
                return self._follow_line(body), False
            return 0.0, True
        if kind == "straight_line":
            return self._follow_line(body), False
        if kind == "slowly_increasing_steer":
            if abs(body.lat_accel) >= spec.end_lat_accel_g * GRAVITY or run_time * math.radians(
                spec.steer_rate_dps
            ) >= math.radians(spec.max_amplitude_deg):
                self.phase = ManoeuvrePhase.DONE
            return s * math.radians(spec.steer_rate_dps) * run_time, True
        if kind == "step_steer":
            return s * min(self.amplitude, math.radians(spec.steer_rate_dps) * run_time), True
        if kind == "sine_with_dwell":
            return s * self._sine_with_dwell(run_time), True
        return s * self._fishhook(run_time, dt, body), True

    def _sine_with_dwell(self, t: float) -> float:
        """FMVSS 126: sin(2 pi f t), held at the third-quarter peak for the dwell (unsigned)."""
        spec = self.spec
        f, a = spec.frequency_hz, self.amplitude
        t_peak = 0.75 / f
        if t < t_peak:
            return a * math.sin(2.0 * math.pi * f * t)
        if t < t_peak + spec.dwell_time:
            return -a
        t_rest = t - spec.dwell_time
        if t_rest < 1.0 / f:
            return a * math.sin(2.0 * math.pi * f * t_rest)
        self._finish_after(t, 1.0 / f + spec.dwell_time)
        return 0.0

    def _fishhook(self, t: float, dt: float, body: Body) -> float:
        """NHTSA fishhook (roll-rate feedback), unsigned: + is the first steer direction."""
        spec = self.spec
        a, rate = self.amplitude, math.radians(spec.steer_rate_dps)
        roll_rate = self.sign * body.roll_rate  # a left turn rolls right (+)
        if self._stage == 0:  # steer to +A, wait for the first roll-rate peak to pass
            angle = min(a, rate * t)
            self._roll_rate_peak = max(self._roll_rate_peak, roll_rate)
            threshold = math.radians(spec.countersteer_roll_rate_dps)
            if self._roll_rate_peak > 2.0 * threshold and roll_rate <= threshold:
                self._stage, self._stage_start, self._from = 1, t, angle
            return angle
        if self._stage == 1:  # countersteer to -A, hold
            angle = max(-a, self._from - rate * (t - self._stage_start))
            if angle <= -a and t - self._stage_start >= (self._from + a) / rate + spec.hold_time:
                self._stage, self._stage_start = 2, t
            return angle
        angle = min(0.0, -a + math.radians(spec.return_rate_dps) * (t - self._stage_start))
        if angle >= 0.0:
            self._finish_after(t, self._stage_start + a / math.radians(spec.return_rate_dps))
        return angle

    def _finish_after(self, t: float, program_end: float) -> None:
        if t >= program_end + self.spec.after_time:
            self.phase = ManoeuvrePhase.DONE

    # --- path following ---------------------------------------------------------------------
    def _preview(self, body: Body) -> float:
        return max(self.spec.min_preview, self.spec.preview_time * abs(body.vx))

    def _handwheel(self, road_wheel: float) -> float:
        return road_wheel * self._vehicle.driveline.steering_ratio

    def _follow_line(self, body: Body) -> float:
        preview = self._preview(body)
        steer = pure_pursuit_steer(self._vehicle.body.wheelbase, body.x, body.y, body.yaw,
                                   body.x + preview, 0.0)
        return self._handwheel(steer)

    def _follow_course(self, body: Body, x_course: float) -> float:
        preview = self._preview(body)
        target = self.course.reference_y(x_course + preview)
        steer = pure_pursuit_steer(self._vehicle.body.wheelbase, body.x, body.y, body.yaw,
                                   body.x + preview, target)
        if self.phase == ManoeuvrePhase.RUN and x_course > self.course.end:
            self.phase = ManoeuvrePhase.DONE
        return self._handwheel(steer)

    def _follow_circle(self, body: Body) -> float:
        """Circle of ``radius`` through the origin, centre to the side of ``direction``."""
        radius, s = self.spec.radius, self.sign
        cx, cy = 0.0, s * radius
        heading = math.atan2(body.y - cy, body.x - cx)
        ahead = heading + s * self._preview(body) / radius
        self.path_deviation = math.hypot(body.x - cx, body.y - cy) - radius
        if self.phase == ManoeuvrePhase.RUN:
            self.max_path_deviation = max(self.max_path_deviation, abs(self.path_deviation))
        steer = pure_pursuit_steer(
            self._vehicle.body.wheelbase, body.x, body.y, body.yaw,
            cx + radius * math.cos(ahead), cy + radius * math.sin(ahead),
        )
        return self._handwheel(steer)

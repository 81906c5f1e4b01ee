"""Schema of ``vehicle.yaml``: the SUV of the paper's Table 1 plus what the paper leaves open.

Fields whose YAML unit is not SI say so in their name (``roll_stiffness_nm_per_deg``); the
properties without the suffix return SI values, so code never converts units itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from fwid.config.loader import bounds, load_file

GRAVITY = 9.80665  # m/s^2, standard gravity
CONFIG_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True)
class BodyParameters:
    mass: float = field(metadata=bounds(500.0, 10_000.0))
    yaw_inertia: float = field(metadata=bounds(100.0, 50_000.0))
    roll_inertia: float = field(metadata=bounds(100.0, 50_000.0))
    cg_to_front_axle: float = field(metadata=bounds(0.3, 3.0))
    cg_to_rear_axle: float = field(metadata=bounds(0.3, 3.0))
    track_front: float = field(metadata=bounds(0.8, 2.5))
    track_rear: float = field(metadata=bounds(0.8, 2.5))
    cg_above_roll_axis: float = field(metadata=bounds(0.1, 1.5))
    roll_centre_height_front: float = field(metadata=bounds(0.0, 0.6))
    roll_centre_height_rear: float = field(metadata=bounds(0.0, 0.6))
    width: float = field(metadata=bounds(1.0, 3.0))

    @property
    def wheelbase(self) -> float:
        return self.cg_to_front_axle + self.cg_to_rear_axle

    @property
    def track(self) -> float:
        """Mean track width t of eq. (15)-(17)."""
        return 0.5 * (self.track_front + self.track_rear)

    @property
    def roll_axis_height_at_cg(self) -> float:
        """Height of the roll axis under the CoG, interpolated between the roll centres."""
        share_rear = self.cg_to_front_axle / self.wheelbase
        return self.roll_centre_height_front + share_rear * (
            self.roll_centre_height_rear - self.roll_centre_height_front
        )

    @property
    def cg_height(self) -> float:
        """CoG height above ground."""
        return self.roll_axis_height_at_cg + self.cg_above_roll_axis

    def validate(self) -> str | None:
        if self.roll_centre_height_front >= self.cg_height:
            return "roll_centre_height_front: roll centre above the CoG"
        return None


@dataclass(frozen=True)
class SuspensionParameters:
    roll_stiffness_nm_per_deg: float = field(metadata=bounds(100.0, 20_000.0))
    roll_damping_nms_per_deg: float = field(metadata=bounds(1.0, 5_000.0))
    roll_stiffness_share_front: float = field(metadata=bounds(0.1, 0.9))
    spring_rate_front: float = field(metadata=bounds(5_000.0, 300_000.0))
    spring_rate_rear: float = field(metadata=bounds(5_000.0, 300_000.0))
    heave_damping_front: float = field(metadata=bounds(100.0, 50_000.0))
    heave_damping_rear: float = field(metadata=bounds(100.0, 50_000.0))
    tyre_vertical_stiffness: float = field(metadata=bounds(50_000.0, 1_000_000.0))
    tyre_vertical_damping: float = field(metadata=bounds(0.0, 5_000.0))
    unsprung_mass_front: float = field(metadata=bounds(10.0, 300.0))
    unsprung_mass_rear: float = field(metadata=bounds(10.0, 300.0))
    pitch_inertia: float = field(metadata=bounds(100.0, 50_000.0))
    anti_squat_dive: float = field(metadata=bounds(0.0, 1.0))

    @property
    def roll_stiffness(self) -> float:
        """K of eq. (4), N m/rad."""
        return math.degrees(self.roll_stiffness_nm_per_deg)

    @property
    def roll_damping(self) -> float:
        """C of eq. (4), N m s/rad."""
        return math.degrees(self.roll_damping_nms_per_deg)


@dataclass(frozen=True)
class TyreCoefficients:
    """Magic Formula 5.2 coefficients (Pacejka 2006, Table A3.1 naming, lower case)."""

    fnomin: float = field(metadata=bounds(1_000.0, 20_000.0))
    unloaded_radius: float = field(metadata=bounds(0.2, 0.6))
    effective_radius: float = field(metadata=bounds(0.2, 0.6))
    pcx1: float
    pdx1: float
    pdx2: float
    pex1: float
    pex2: float
    pex3: float
    pex4: float
    pkx1: float
    pkx2: float
    pkx3: float
    phx1: float
    phx2: float
    pvx1: float
    pvx2: float
    rbx1: float
    rbx2: float
    rcx1: float
    rex1: float
    rex2: float
    rhx1: float
    pcy1: float
    pdy1: float
    pdy2: float
    pdy3: float
    pey1: float
    pey2: float
    pey3: float
    pey4: float
    pky1: float
    pky2: float
    pky3: float
    phy1: float
    phy2: float
    pvy1: float
    pvy2: float
    pvy3: float
    pvy4: float
    rby1: float
    rby2: float
    rby3: float
    rcy1: float
    rey1: float
    rey2: float
    rhy1: float
    rvy1: float
    rvy2: float
    rvy3: float
    rvy4: float
    rvy5: float
    rvy6: float
    relaxation_length_x: float = field(metadata=bounds(0.01, 2.0))
    relaxation_length_y: float = field(metadata=bounds(0.01, 2.0))
    rolling_resistance: float = field(metadata=bounds(0.0, 0.05))


@dataclass(frozen=True)
class MotorParameters:
    peak_torque: float = field(metadata=bounds(50.0, 5_000.0))
    peak_power: float = field(metadata=bounds(1_000.0, 500_000.0))
    time_constant: float = field(metadata=bounds(0.001, 0.5))
    wheel_spin_inertia: float = field(metadata=bounds(0.1, 20.0))


@dataclass(frozen=True)
class DrivelineParameters:
    steering_ratio: float = field(metadata=bounds(5.0, 40.0))
    drag_area: float = field(metadata=bounds(0.1, 5.0))
    air_density: float = field(metadata=bounds(0.5, 1.5))
    max_drive_force: float = field(metadata=bounds(100.0, 50_000.0))
    max_brake_force: float = field(metadata=bounds(100.0, 100_000.0))


@dataclass(frozen=True)
class VehicleConfig:
    body: BodyParameters
    suspension: SuspensionParameters
    tyre: TyreCoefficients
    motor: MotorParameters
    driveline: DrivelineParameters
    road_friction: float = field(metadata=bounds(0.05, 1.5))

    @property
    def cg_height(self) -> float:
        """CoG height of the whole vehicle above ground: the sprung mass's CoG
        (``body.cg_height``) and the unsprung masses at wheel-centre height (the effective
        radius). Longitudinal load transfer and the static stability factor use this one."""
        s, b = self.suspension, self.body
        unsprung = 2.0 * (s.unsprung_mass_front + s.unsprung_mass_rear)
        return ((b.mass - unsprung) * b.cg_height
                + unsprung * self.tyre.effective_radius) / b.mass

    def validate(self) -> str | None:
        """Springs, bars and dampers must be able to make up Table 1's K and C per axle."""
        s, b = self.suspension, self.body
        for axle, share, spring, damper, track in (
            ("front", s.roll_stiffness_share_front, s.spring_rate_front, s.heave_damping_front,
             b.track_front),
            ("rear", 1.0 - s.roll_stiffness_share_front, s.spring_rate_rear, s.heave_damping_rear,
             b.track_rear),
        ):
            arm = 0.5 * track * track  # roll moment per unit wheel rate in pure roll
            if spring * arm > share * s.roll_stiffness:
                return f"suspension.spring_rate_{axle}: springs alone exceed the axle's K"
            if damper * arm > share * s.roll_damping:
                return f"suspension.heave_damping_{axle}: dampers alone exceed the axle's C"
        return None

    def static_wheel_loads(self) -> tuple[float, float, float, float]:
        """Static vertical loads FL, FR, RL, RR in N (flat road, at rest)."""
        weight = self.body.mass * GRAVITY
        front_axle = weight * self.body.cg_to_rear_axle / self.body.wheelbase
        rear_axle = weight - front_axle
        return (front_axle / 2, front_axle / 2, rear_axle / 2, rear_axle / 2)


def load_vehicle(path: str | Path = CONFIG_DIR / "vehicle.yaml") -> VehicleConfig:
    return load_file(path, VehicleConfig)

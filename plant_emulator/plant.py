"""The plant: body, motors, sensors, driver and manoeuvre behind one stepping interface.

The CAN node (real time) and the offline lockstep runner both drive it the same way: call
:meth:`Plant.apply_motor_commands` when a valid command frame arrives, :meth:`Plant.step` to
advance the physics, and read :meth:`Plant.sensor_signals` / :meth:`Plant.truth_signals` to
fill frames. Command timeout: with no valid command for ``settings.command_timeout``, each
motor ramps (``fallback_ramp_rate``) to the driver's request split equally, and the truth frame
sets CMD_TIMEOUT_ACTIVE. Before the first command, the timeout is active: an unattended plant
is the passive vehicle.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import TYPE_CHECKING

from fwid.config.vehicle import VehicleConfig
from fwid.dbc.enums import CommandState, ManoeuvrePhase
from fwid.plant_emulator.body import Body
from fwid.plant_emulator.driver import DriverInputs, equal_split_torques, requested_force
from fwid.plant_emulator.motors import Motors
from fwid.plant_emulator.record import RunRecord
from fwid.plant_emulator.sensors import WHEELS, Sensors, imu_specific_force
from fwid.plant_emulator.settings import PlantSettings

if TYPE_CHECKING:
    from fwid.plant_emulator.manoeuvres import Manoeuvre


class Plant:
    """The emulated vehicle; time advances only through :meth:`step`."""

    def __init__(
        self,
        vehicle: VehicleConfig,
        settings: PlantSettings,
        manoeuvre: Manoeuvre | None = None,
        seed: int = 0,
    ) -> None:
        self.vehicle = vehicle
        self.settings = settings
        self.body = Body(vehicle, settings)
        mismatch = settings.mismatch
        self.motors = Motors(vehicle.motor, settings.integration_step, mismatch.motor_lag_scale,
                             mismatch.motor_torque_limit_scale, mismatch.motor_power_limit_scale)
        self.sensors = Sensors(settings, seed)
        self.record = RunRecord()
        self.rejected: Counter[str] = Counter()
        self.driver = DriverInputs()
        self.controller_enable = True
        self.manoeuvre = manoeuvre
        self._step = settings.integration_step
        self._driver_every = round(settings.driver_step / settings.integration_step)
        self._steps = 0
        self._pending = 0.0
        self._targets = [0.0, 0.0, 0.0, 0.0]
        self._fallback = [0.0, 0.0, 0.0, 0.0]
        self._last_command: float | None = None
        self.command_state = CommandState.PASSIVE
        if manoeuvre is not None:
            manoeuvre.bind(vehicle, settings)
            self.body.reset(manoeuvre.initial_speed)
            self.controller_enable = manoeuvre.controller_enable
            self._update_driver()
        self._fallback = list(self.driver_request_torques())

    # --- time -------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Seconds since start (a whole number of integration steps)."""
        return self._steps * self._step

    def step(self, duration: float) -> None:
        """Advance the physics by ``duration`` s in fixed integration steps (a remainder that
        is not a whole step is carried to the next call)."""
        self._pending += duration
        count = int(self._pending / self._step + 1e-9)
        self._pending -= count * self._step
        for _ in range(count):
            self._advance()

    def _advance(self) -> None:
        h = self._step
        if self._steps % self._driver_every == 0:
            self._update_driver()
        timeout = self.command_timeout_active
        if timeout:
            request = self.driver_request_torques()
            limit = self.settings.fallback_ramp_rate * h
            for i in range(4):
                self._fallback[i] += max(-limit, min(limit, request[i] - self._fallback[i]))
            targets = self._fallback
        else:
            targets = self._targets
        torques = self.motors.step(targets, self.body.omega)
        body = self.body
        body.step(h, self.driver.steer_wheel_angle / self.vehicle.driveline.steering_ratio, torques)
        self._steps += 1
        self.record.update(
            self.time, h, body.loads, body.load_transfer_ratio, body.body_roll,
            self.sideslip, body.lat_accel, body.suspension.lift_heights, timeout,
            body.rolled_over,
        )

    def _update_driver(self) -> None:
        if self.manoeuvre is None:
            return
        if self.body.rolled_over:
            self.manoeuvre.abort()
        self.driver = self.manoeuvre.drive(self.time, self.settings.driver_step, self.body)

    # --- commands ---------------------------------------------------------------------------
    def apply_motor_commands(
        self, torques: tuple[float, float, float, float],
        state: CommandState = CommandState.ACTIVE,
    ) -> None:
        """A valid MOTOR_TORQUE_CMD arrived now: wheel torques FL FR RL RR (N m)."""
        self.command_state = CommandState(state)   # ValueError for anything else
        self._targets = ([0.0] * 4 if self.command_state is CommandState.ZERO_TORQUE
                         else [float(t) for t in torques])
        self._last_command = self.time
        self._fallback = list(self.motors.torque)  # a later timeout ramps from here

    def note_rejected_command(self, reason: str) -> None:
        """A command frame failed its CRC, counter or range check; count it by reason."""
        self.rejected[reason] += 1

    @property
    def command_timeout_active(self) -> bool:
        last = self._last_command
        return last is None or self.time - last > self.settings.command_timeout + 1e-9

    def set_driver_inputs(self, inputs: DriverInputs) -> None:
        """Drive by hand (no manoeuvre): the inputs hold until changed."""
        if self.manoeuvre is not None:
            raise RuntimeError("a manoeuvre is driving this plant")
        self.driver = inputs

    def driver_request_torques(self) -> tuple[float, float, float, float]:
        """The passive vehicle's command: the pedals' requested force split equally."""
        force = requested_force(self.vehicle, self.driver, self.body.vx,
                                self.settings.brake_fade_speed)
        return equal_split_torques(self.vehicle, force)

    # --- outputs ----------------------------------------------------------------------------
    @property
    def sideslip(self) -> float:
        """Body sideslip angle at the CoG, rad."""
        vx = self.body.vx
        return math.atan2(self.body.vy, vx) if abs(vx) > 0.1 else 0.0

    def sensor_signals(self) -> dict[str, dict[str, float]]:
        """Message name -> DBC signal name -> measured value (SI, with bias and noise)."""
        body, m = self.body, self.sensors.measure
        susp = body.suspension
        disp = susp.travel
        # The IMU at the sprung CoG sees the roll axis acceleration minus h*phi'' (sensors.py).
        lat = body.lat_accel - body.roll_lever * susp.roll_accel * math.cos(susp.roll)
        long_f, lat_f = imu_specific_force(body.long_accel, lat, susp.heave_accel, susp.roll,
                                           susp.pitch)
        d = self.driver
        return {
            "WHEEL_SPEEDS": {f"WHEEL_SPEED_{w}": m(f"WHEEL_SPEED_{w}", body.omega[i])
                             for i, w in enumerate(WHEELS)},
            "MOTOR_TORQUE_FB": {f"TORQUE_FB_{w}": m(f"TORQUE_FB_{w}", self.motors.torque[i])
                                for i, w in enumerate(WHEELS)},
            "SUSPENSION_DISP": {f"SUSP_DISP_{w}": m(f"SUSP_DISP_{w}", disp[i])
                                for i, w in enumerate(WHEELS)},
            "IMU": {
                "YAW_RATE": m("YAW_RATE", body.yaw_rate),
                "LAT_ACCEL": m("LAT_ACCEL", lat_f),
                "LONG_ACCEL": m("LONG_ACCEL", long_f),
                "ROLL_RATE": m("ROLL_RATE", body.roll_rate),
            },
            "STEERING": {
                "STEER_WHEEL_ANGLE": m("STEER_WHEEL_ANGLE", d.steer_wheel_angle),
                "STEER_WHEEL_RATE": m("STEER_WHEEL_RATE", d.steer_wheel_rate),
            },
            "DRIVER": {
                "ACCEL_PEDAL": d.accel_pedal,
                "BRAKE_PEDAL": d.brake_pedal,
                "CTRL_ENABLE_REQ": 1.0 if self.controller_enable else 0.0,
            },
        }

    def truth_signals(self) -> dict[str, dict[str, float]]:
        """RIG_TRUTH_MOTION and RIG_TRUTH_EVENTS, true values in SI units."""
        body, man = self.body, self.manoeuvre
        lifted = [load <= 1.0 for load in body.loads]
        return {
            "RIG_TRUTH_MOTION": {
                "TRUE_VX": body.vx,
                "TRUE_VY": body.vy,
                "TRUE_ROLL": body.body_roll,
                "TRUE_SIDESLIP": self.sideslip,
            },
            "RIG_TRUTH_EVENTS": {
                "TRUE_LTR": body.load_transfer_ratio,
                **{f"WHEEL_LIFT_{w}": float(lifted[i]) for i, w in enumerate(WHEELS)},
                "TWO_WHEEL_LIFT": float((lifted[0] and lifted[2]) or (lifted[1] and lifted[3])),
                "CMD_TIMEOUT_ACTIVE": float(self.command_timeout_active),
                "CONES_STRUCK": float(man.cones_struck if man else 0),
                "PATH_DEVIATION": man.path_deviation if man else 0.0,
                "MANOEUVRE_PHASE": float(man.phase if man else ManoeuvrePhase.IDLE),
                "TRUE_MU": body.mu,
            },
        }

    def finished(self) -> bool:
        """The manoeuvre is over (done or aborted); never for a plant without one."""
        return self.manoeuvre is not None and self.manoeuvre.phase in (
            ManoeuvrePhase.DONE, ManoeuvrePhase.ABORTED)

    def summary(self) -> dict[str, float | bool | int | str]:
        """The run's figures: what a manoeuvre table prints."""
        r, man = self.record, self.manoeuvre
        return {
            "manoeuvre": man.name if man else "",
            "time": self.time,
            "max_abs_ltr": r.max_abs_ltr,
            "max_abs_roll_deg": math.degrees(r.max_abs_roll),
            "max_abs_sideslip_deg": math.degrees(r.max_abs_sideslip),
            "max_abs_lat_accel": r.max_abs_lat_accel,
            "wheel_lift_events": len(r.wheel_lifts),
            "wheel_lift_time": sum(e.duration for e in r.wheel_lifts),
            "two_wheel_lift": r.two_wheel_lift,
            "two_wheel_lift_time": r.two_wheel_lift_time,
            "max_lift_height": r.max_lift_height,
            "tip_up": r.tip_up,
            "spun_out": r.spun_out,
            "rolled_over": r.rolled_over,
            "cones_struck": man.cones_struck if man else 0,
            "max_path_deviation": man.max_path_deviation if man else 0.0,
            "aborted": bool(man and man.phase is ManoeuvrePhase.ABORTED),
            "rejected_commands": sum(self.rejected.values()),
            "timeout_time": r.timeout_time,
        }

"""The control core: ``StabilityController.step(measurements) -> (Commands, Status)``.

Pure given the object's state: no clock (time is ``measurements.time``), no I/O, no globals;
identical input sequences give bit-identical outputs. ``step`` never raises: an internal fault
gives the passive split, ``core_fault`` and the fault itself (:class:`CoreFault`: type, text and
where it was raised) in ``Status.fault``, for the shell to log; the core logs nothing.

Degradation by input validity:
- wheel speeds, IMU, steering or driver invalid, non-finite inputs, speed below
  ``supervisor.min_speed``, no enable request, or ``mode: passive``: passive split
  (``Status.mode`` PASSIVE; estimation, prediction and references still run where they can);
- suspension invalid: roll from the gyro + eq. (4)'s response to a_y, loads from the model,
  LTR thresholds and LTR_max lowered by ``ltr_margin_no_suspension``;
- motor torque feedback invalid: eq. (20) uses the torques last commanded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from fwid.config.kernels import Kernel
from fwid.config.vehicle import VehicleConfig
from fwid.daemon.core.allocation import (
    NO_WHEEL,
    force_limits,
    forces_to_torques,
    passive_forces,
    passive_torques,
)
from fwid.daemon.core.estimation.estimator import StateEstimator, VehicleEstimate
from fwid.daemon.core.estimation.wheel_forces import rolling_resistance_moment
from fwid.daemon.core.ltr_prediction import LtrPredictor, SteeringExtrapolator, steering_profile
from fwid.daemon.core.measurements import Measurements, Quad
from fwid.daemon.core.mpc import ModelPredictiveController, MpcProblem, SolverStatus
from fwid.daemon.core.supervisor import ControlMode, References, Supervisor
from fwid.daemon.core.torque_rate import torque_rate
from fwid.daemon.core.tuning import ControllerTuning, OperatingMode
from fwid.daemon.core.vehicle_model import VehicleModel
from fwid.dbc.enums import CommandState

__all__ = ["CommandState", "Commands", "ControlMode", "CoreFault", "SolverStatus",
           "StabilityController", "Status", "passive_torques"]

_MAX_DT = 0.1   # s: a longer gap between ticks is integrated as this (estimators stay sane)
_ZERO: Quad = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Commands:
    torques: Quad          # N m at each wheel, FL FR RL RR
    state: CommandState    # ACTIVE or PASSIVE


@dataclass(frozen=True)
class CoreFault:
    """An exception the core caught: its type, its text and where it was raised, one
    ``File "...", line N, in f`` entry per frame (no source lines: reading them is I/O)."""

    kind: str
    message: str
    stack: tuple[str, ...]

    @classmethod
    def from_exception(cls, exc: BaseException) -> CoreFault:
        stack = []
        tb = exc.__traceback__
        while tb is not None:
            code = tb.tb_frame.f_code
            stack.append(f'File "{code.co_filename}", line {tb.tb_lineno}, in {code.co_name}')
            tb = tb.tb_next
        return cls(type(exc).__name__, str(exc), tuple(stack))

    @property
    def text(self) -> str:
        """One line: ``RuntimeError: injected``."""
        return f"{self.kind}: {self.message}" if self.message else self.kind

    @property
    def where(self) -> str:
        """The innermost frame, where it was raised."""
        return self.stack[-1] if self.stack else ""

    def traceback(self) -> str:
        """The traceback as Python prints it, without the source lines."""
        lines = ["Traceback (most recent call last):", *(f"  {s}" for s in self.stack),
                 self.text]
        return "\n".join(lines)


@dataclass(frozen=True)
class Status:
    mode: ControlMode
    ltr_predicted: float
    yaw_rate_ref: float          # rad/s
    speed_ref: float             # m/s
    solver_status: SolverStatus
    solver_iterations: int
    solver_fallback: bool
    core_fault: bool
    inputs_degraded: bool        # a critical input group invalid (passive split)
    vx: float = 0.0              # m/s
    vy: float = 0.0              # m/s
    sideslip: float = 0.0        # rad
    roll: float = 0.0            # rad, the body's over the road
    suspension_roll: float = 0.0   # rad, the springs' share of it (the model's roll state)
    roll_rate: float = 0.0       # rad/s
    mu: float = 0.0
    fz: Quad = _ZERO             # N
    fx: Quad = _ZERO             # N, eq. (20)
    ltr_now: float = 0.0
    ltr_desired: float = math.nan
    vx_confidence: float = 0.0
    mu_confidence: float = 0.0
    loads_from_suspension: bool = True
    # Seconds per stage (estimation, prediction, linearisation, qp); zeros without a timer.
    timings: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fault: CoreFault | None = None   # set with core_fault: what the core caught


class StabilityController:
    def __init__(self, vehicle: VehicleConfig, tuning: ControllerTuning,
                 timer: Callable[[], float] | None = None) -> None:
        """``timer`` (e.g. time.perf_counter) is only for the per-stage timings in Status;
        the default None keeps the core free of any clock."""
        self.vehicle = vehicle
        self.tuning = tuning
        self.timer = timer
        self.model = VehicleModel(vehicle, tuning.kernel)
        self.estimator = StateEstimator(vehicle, self.model, tuning.estimation, tuning.kernel)
        self.steering = SteeringExtrapolator(tuning.prediction)
        self.ltr_predictor = LtrPredictor(self.model, tuning.prediction,
                                          vehicle.driveline.steering_ratio, tuning.kernel)
        self.supervisor = Supervisor(vehicle, self.model, tuning.supervisor)
        self.mpc = ModelPredictiveController(self.model, tuning.mpc, tuning.kernel)
        self.reset()

    @property
    def kernel(self) -> Kernel:
        """The kernel that runs (``kernel`` in the tuning, unless it cannot be compiled)."""
        return Kernel.PYTHON if self.kernel_unavailable is not None else self.tuning.kernel

    @property
    def kernel_unavailable(self) -> str | None:
        """Why the compiled kernel the tuning asks for is not running, or None."""
        return (self.model.kernel_unavailable or self.ltr_predictor.kernel_unavailable
                or self.mpc.kernel_unavailable or self.estimator.velocity.kernel_unavailable)

    def reset(self) -> None:
        self.estimator.reset()
        self.steering.reset()
        self.supervisor.reset()
        self.mpc = ModelPredictiveController(self.model, self.tuning.mpc,
                                             self.tuning.kernel)   # clears warm start
        self.last_time: float | None = None
        self.last_forces: Quad | None = None
        self.last_torques: Quad = _ZERO
        self.plan: tuple[Quad, ...] = ()
        self.plan_time = 0.0

    def _clock(self) -> float:
        return self.timer() if self.timer is not None else 0.0

    def step(self, measurements: Measurements) -> tuple[Commands, Status]:
        try:
            return self._step(measurements)
        except Exception as exc:   # never out of the tick: passive split + the fault
            fault = CoreFault.from_exception(exc)
        torques = _safe_passive(measurements, self.vehicle)
        self.last_torques = torques
        self.last_forces = None
        self.plan = ()
        return Commands(torques, CommandState.PASSIVE), Status(
            mode=ControlMode.PASSIVE, ltr_predicted=0.0, yaw_rate_ref=0.0, speed_ref=0.0,
            solver_status=SolverStatus.ERROR, solver_iterations=0, solver_fallback=True,
            core_fault=True, inputs_degraded=False, fault=fault)

    def _step(self, m: Measurements) -> tuple[Commands, Status]:
        v = m.validity
        dt = 0.0 if self.last_time is None else min(max(m.time - self.last_time, 0.0), _MAX_DT)
        self.last_time = m.time
        if not v.motor_torques:
            m = replace(m, motor_torques=self.last_torques)
        if not v.suspension:
            m = replace(m, suspension_displacements=_ZERO)
        passive = _safe_passive(m, self.vehicle)
        critical_ok = v.wheel_speeds and v.imu and v.steering and v.driver and _finite(m)
        if not critical_ok:
            self.estimator.reset()
            self.steering.reset()
            return self._passive(passive, None, None, 0.0, inputs_degraded=True)
        t0 = self._clock()
        est = self.estimator.update(m, dt)
        self.steering.add(m.sample_time("steering"), m.steering_wheel_angle,
                          m.steering_wheel_rate)
        t1 = self._clock()
        vx = est.state[0]
        tuning = self.tuning
        if vx < tuning.supervisor.min_speed:
            return self._passive(passive, est, None, 0.0, timings=(t1 - t0, 0.0, 0.0, 0.0))
        driver_forces = passive_forces(m, self.vehicle)
        steering = steering_profile(self.steering.coefficients(), tuning.prediction)
        prediction = self.ltr_predictor.predict(est.state, steering, driver_forces, est.mu,
                                                est.ay_kin, m.longitudinal_accel)
        refs = self.supervisor.update(
            m.time, dt, vx, est.state[3], est.state[4], est.state[2], est.ay_kin, est.delta,
            est.rear_slip_angle, est.mu, m.accel_pedal, m.brake_pedal, prediction.ltr,
            est.loads_from_suspension)
        t2 = self._clock()
        if tuning.mode is OperatingMode.PASSIVE or not m.enable_request:
            return self._passive(passive, est, refs, prediction.ltr,
                                 timings=(t1 - t0, t2 - t1, 0.0, 0.0))
        lin = self.model.linearise(est.state, est.fx, est.delta, est.fz, est.mu)
        u_min, u_max = force_limits(m.wheel_speeds, est.fz, est.fy, est.mu,
                                    tuning.mpc.adhesion_margin, self.model.tyre, self.vehicle,
                                    self._lateral_traded(refs.mode, est.rear_slip_angle))
        step = tuning.mpc.step
        rate = torque_rate(tuning.mpc, m.time, m.steering_wheel_rate, refs.mode,
                           refs.mode_since, refs.slip_weight)
        self.mpc.load(MpcProblem(
            state=est.state, linearisation=lin, u_operating=est.fx,
            u_previous=self.last_forces if self.last_forces is not None else driver_forces,
            u_driver=driver_forces,
            speed_refs=refs.speed_refs(vx, self.mpc.step_times),
            yaw_rate_ref=refs.yaw_rate_ref, u_min=u_min, u_max=u_max, ltr_max=refs.ltr_max,
            torque_rate=rate))
        t3 = self._clock()
        solution = self.mpc.solve()
        t4 = self._clock()
        timings = (t1 - t0, t2 - t1, t3 - t2, t4 - t3)
        if solution.plan:
            self.plan, self.plan_time = solution.plan, m.time
            forces, fallback = solution.plan[0], False
            accel = (solution.predicted_vx[0] - vx) / step
        else:
            age = round((m.time - self.plan_time) / step)
            if self.plan and age <= tuning.mpc.plan_max_age:
                forces = self.plan[min(age, len(self.plan) - 1)]   # previous plan, shifted
            else:
                self.plan = ()
                return self._passive(passive, est, refs, prediction.ltr, timings=timings,
                                     mode=refs.mode, solver=solution.status,
                                     iterations=solution.iterations)
            fallback = True
            accel = lin.xdot[0]
        wheel_accel = accel / self.vehicle.tyre.effective_radius
        torques = self._rate_limited(
            forces_to_torques(forces, est.fz, m.wheel_speeds, wheel_accel, self.vehicle),
            rate * dt)
        # The MPC's next increments count from what was sent (eq. 20 of the sent torques).
        self.last_forces = _road_forces(torques, est.fz, m.wheel_speeds, wheel_accel,
                                        self.vehicle)
        self.last_torques = torques
        return Commands(torques, CommandState.ACTIVE), self._status(
            refs.mode, est, refs, prediction.ltr, solution.status, solution.iterations,
            fallback, timings)

    def _lateral_traded(self, mode: ControlMode,
                        rear_slip: float) -> tuple[bool, bool, bool, bool]:
        """The wheels the MPC may drive or brake past the friction ellipse, in
        ROLLOVER_PREVENTION only: the fronts (``mpc.rollover_front_trade``), and the rears
        (``mpc.rollover_rear_trade``) while the rear slip angle is below eq. (12)'s sliding
        limit beta_lim. A tyre that gives up lateral force for longitudinal lowers a_y and the
        roll moment; at the rears that lateral force is also the car's yaw stability, so past
        the sliding limit they keep the friction ellipse."""
        if mode is not ControlMode.ROLLOVER_PREVENTION:
            return NO_WHEEL
        mpc = self.tuning.mpc
        front = mpc.rollover_front_trade
        rear = mpc.rollover_rear_trade and abs(rear_slip) < self.tuning.supervisor.beta_lim
        return (front, front, rear, rear)

    def _rate_limited(self, torques: Quad, step: float) -> Quad:
        """Within ``step`` (N m) of the torques last sent: the rate eq. (26)'s increments were
        planned with."""
        last = self.last_torques
        out = [max(last[i] - step, min(last[i] + step, torques[i])) for i in range(4)]
        return (out[0], out[1], out[2], out[3])

    def _passive(self, torques: Quad, est: VehicleEstimate | None, refs: References | None,
                 ltr: float, *, inputs_degraded: bool = False,
                 timings: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0),
                 mode: ControlMode = ControlMode.PASSIVE,
                 solver: SolverStatus = SolverStatus.NOT_RUN,
                 iterations: int = 0) -> tuple[Commands, Status]:
        r = self.vehicle.tyre.effective_radius
        self.last_torques = torques
        self.last_forces = (torques[0] / r, torques[1] / r, torques[2] / r, torques[3] / r)
        fallback = solver is not SolverStatus.NOT_RUN
        return Commands(torques, CommandState.PASSIVE), self._status(
            mode, est, refs, ltr, solver, iterations, fallback, timings, inputs_degraded)

    def _status(self, mode: ControlMode, est: VehicleEstimate | None, refs: References | None,
                ltr: float, solver: SolverStatus, iterations: int, fallback: bool,
                timings: tuple[float, float, float, float],
                inputs_degraded: bool = False) -> Status:
        if est is None:
            return Status(mode=mode, ltr_predicted=0.0, yaw_rate_ref=0.0, speed_ref=0.0,
                          solver_status=solver, solver_iterations=iterations,
                          solver_fallback=fallback, core_fault=False,
                          inputs_degraded=inputs_degraded, timings=timings)
        vx = est.state[0]
        return Status(
            mode=mode, ltr_predicted=ltr,
            yaw_rate_ref=refs.yaw_rate_ref if refs is not None else 0.0,
            speed_ref=refs.speed_ref(vx, self.tuning.mpc.step) if refs is not None else vx,
            solver_status=solver, solver_iterations=iterations, solver_fallback=fallback,
            core_fault=False, inputs_degraded=inputs_degraded, vx=vx, vy=est.state[1],
            sideslip=est.sideslip, roll=est.road_roll, suspension_roll=est.state[3],
            roll_rate=est.state[4], mu=est.mu,
            fz=est.fz, fx=est.fx, ltr_now=est.ltr_now,
            ltr_desired=refs.ltr_desired if refs is not None else math.nan,
            vx_confidence=est.vx_confidence, mu_confidence=est.mu_confidence,
            loads_from_suspension=est.loads_from_suspension, timings=timings)


def _road_forces(torques: Quad, fz: Quad, wheel_speeds: Quad, wheel_accel: float,
                 vehicle: VehicleConfig) -> Quad:
    """Eq. (20): the tyre forces the torques give at the planned wheel acceleration."""
    r, inertia = vehicle.tyre.effective_radius, vehicle.motor.wheel_spin_inertia
    out = [(torques[i] - rolling_resistance_moment(fz[i], wheel_speeds[i], vehicle)
            - inertia * wheel_accel) / r for i in range(4)]
    return (out[0], out[1], out[2], out[3])


def _finite(m: Measurements) -> bool:
    values = (*m.wheel_speeds, *m.motor_torques, *m.suspension_displacements, m.yaw_rate,
              m.lateral_accel, m.longitudinal_accel, m.roll_rate, m.steering_wheel_angle,
              m.steering_wheel_rate, m.accel_pedal, m.brake_pedal, m.time)
    return all(math.isfinite(x) for x in values)


def _safe_passive(m: Measurements, vehicle: VehicleConfig) -> Quad:
    """The passive split, or zero torque where non-finite pedals make it non-finite."""
    torques = passive_torques(m, vehicle)
    return torques if all(math.isfinite(t) for t in torques) else _ZERO

"""StabilityController: the interface, determinism, degradation, faults, solver fallback,
500 Hz, and the closed loop against the plant emulator (passive vs active fishhook)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fwid.daemon.core.allocation import (
    NO_WHEEL,
    force_limits,
    forces_to_torques,
    motor_torque_limit,
    passive_torques,
)
from fwid.daemon.core.controller import (
    Commands,
    CommandState,
    ControlMode,
    CoreFault,
    SolverStatus,
    StabilityController,
)
from fwid.daemon.core.measurements import InputValidity, Measurements
from fwid.daemon.core.mpc import MpcSolution
from fwid.daemon.core.tuning import OperatingMode


@pytest.fixture(scope="module")
def recording(plant_run):
    """Measurements of a passive 65 km/h fishhook, 2.0-4.5 s (steer, countersteer, lift)."""
    samples = plant_run("fishhook", duration=4.5)
    return [s.measurements for s, _, _ in samples if s.measurements.time >= 2.0]


def outputs(controller: StabilityController, recording: list[Measurements]) -> list[str]:
    return [repr(controller.step(m)) for m in recording]


def test_identical_inputs_give_bit_identical_outputs(vehicle, tuning, recording):
    a = StabilityController(vehicle, tuning)
    b = StabilityController(vehicle, tuning)
    first = outputs(a, recording)
    assert first == outputs(b, recording)
    a.reset()
    assert first == outputs(a, recording)
    modes = {eval_mode(line) for line in first}
    assert ControlMode.ROLLOVER_PREVENTION.name in modes   # the sequence exercises the MPC


def eval_mode(line: str) -> str:
    return line.split("mode=<ControlMode.")[1].split(":")[0]


def test_step_returns_the_interface_types(vehicle, tuning, recording):
    commands, status = StabilityController(vehicle, tuning).step(recording[0])
    assert isinstance(commands, Commands) and len(commands.torques) == 4
    assert commands.state in (CommandState.ACTIVE, CommandState.PASSIVE)
    assert isinstance(status.mode, ControlMode) and isinstance(status.solver_status,
                                                                SolverStatus)


def test_passive_mode_gives_the_equal_split(vehicle, tuning, recording):
    c = StabilityController(vehicle, dataclasses.replace(tuning, mode=OperatingMode.PASSIVE))
    for m in recording[:50]:
        commands, status = c.step(m)
        assert commands.torques == passive_torques(m, vehicle)
        assert commands.state is CommandState.PASSIVE and status.mode is ControlMode.PASSIVE
        assert math.isfinite(status.ltr_predicted)


def test_passive_split_formula(vehicle, recording):
    m = dataclasses.replace(recording[0], accel_pedal=0.5, brake_pedal=0.1)
    d = vehicle.driveline
    expected = (0.5 * d.max_drive_force - 0.1 * d.max_brake_force) / 4 * (
        vehicle.tyre.effective_radius)
    assert passive_torques(m, vehicle) == (expected,) * 4


@pytest.mark.parametrize("group", ["wheel_speeds", "imu", "steering", "driver"])
def test_critical_input_invalid_gives_passive_and_flag(vehicle, tuning, recording, group):
    c = StabilityController(vehicle, tuning)
    for m in recording[:20]:
        c.step(m)
    m = dataclasses.replace(recording[20], validity=InputValidity(**{group: False}))
    commands, status = c.step(m)
    assert commands.torques == passive_torques(m, vehicle)
    assert status.inputs_degraded and status.mode is ControlMode.PASSIVE
    assert not status.core_fault


def test_suspension_invalid_uses_model_loads_and_stays_active(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    for m in recording[:40]:
        commands, status = c.step(dataclasses.replace(m, validity=InputValidity(
            suspension=False)))
    assert not status.loads_from_suspension and commands.state is CommandState.ACTIVE
    assert status.mode is not ControlMode.PASSIVE


def test_motor_feedback_invalid_uses_commanded_torques(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    for m in recording[:30]:
        commands, _ = c.step(dataclasses.replace(m, validity=InputValidity(
            motor_torques=False), motor_torques=(float("nan"),) * 4))
    assert commands.state is CommandState.ACTIVE and all(math.isfinite(t) for t in commands.torques)


def test_non_finite_input_never_raises(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    m = dataclasses.replace(recording[5], yaw_rate=float("nan"))
    commands, status = c.step(m)
    assert commands.state is CommandState.PASSIVE and status.inputs_degraded


def test_internal_fault_gives_passive_and_core_fault(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)

    def broken(problem):
        raise RuntimeError("injected")

    c.mpc.load = broken
    commands, status = c.step(recording[10])
    assert status.core_fault and commands.torques == passive_torques(recording[10], vehicle)
    assert (status.mode, status.ltr_predicted, status.yaw_rate_ref, status.speed_ref) == (
        ControlMode.PASSIVE, 0.0, 0.0, 0.0)
    assert status.solver_status is SolverStatus.ERROR and status.solver_iterations == 0
    assert status.solver_fallback and not status.inputs_degraded
    fault = status.fault
    assert fault is not None and fault.text == "RuntimeError: injected"
    assert fault.where.endswith(", in broken") and "controller.py" in fault.stack[0]
    assert fault.traceback().splitlines() == [
        "Traceback (most recent call last):", *(f"  {s}" for s in fault.stack),
        "RuntimeError: injected"]
    assert c.step(recording[11])[1] == dataclasses.replace(status)   # same fault, same status


def test_a_clean_step_carries_no_fault(vehicle, tuning, recording):
    status = StabilityController(vehicle, tuning).step(recording[10])[1]
    assert not status.core_fault and status.fault is None


def test_solver_failure_shifts_the_previous_plan_then_falls_back_to_passive(
        vehicle, tuning, recording):
    # The torque rate limit out of the way (tested below): what is sent is the plan's entry.
    tuning = dataclasses.replace(tuning, mpc=dataclasses.replace(
        tuning.mpc, torque_rate_max=1e6, hold_torque_rate=1e6))
    c = StabilityController(vehicle, tuning)
    for m in recording[:10]:
        commands, status = c.step(m)
    assert status.solver_status is SolverStatus.SOLVED
    plan = c.plan
    c.mpc.solve = lambda: MpcSolution(SolverStatus.MAX_ITER, 200, (), math.nan, ())
    step = tuning.mpc.step
    seen_shift = False
    for m in recording[10:10 + 40]:
        commands, status = c.step(m)
        assert status.solver_fallback and status.solver_status is SolverStatus.MAX_ITER
        age = round((m.time - recording[9].time) / step)
        if age <= tuning.mpc.plan_max_age:
            assert commands.state is CommandState.ACTIVE
            seen_shift = seen_shift or age >= 1
            entry = plan[min(age, len(plan) - 1)]
            for k in range(4):   # the entry sent, unless the motor's limit cuts it
                limit = motor_torque_limit(m.wheel_speeds[k], vehicle)
                if abs(commands.torques[k]) < limit:
                    assert c.last_forces[k] == pytest.approx(entry[k], abs=1e-9)
                else:
                    assert abs(c.last_forces[k]) < abs(entry[k])
        else:
            assert commands.state is CommandState.PASSIVE
            assert commands.torques == passive_torques(m, vehicle)
    assert seen_shift


def test_commands_move_at_most_the_ticks_scheduled_torque_rate(vehicle, tuning, recording,
                                                               monkeypatch):
    """Each tick the controller sends no faster than the rate its schedule gave the MPC
    (daemon/core/torque_rate.py), never above mpc.torque_rate_max, the rate the daemon's safety
    limiter allows, so the limiter never cuts a command the MPC counts its increments from.
    Both bind somewhere in the fishhook: the full rate, and the hold rate (within the share
    the handwheel rate sensor's noise adds)."""
    import fwid.daemon.core.controller as controller_module
    from fwid.daemon.settings import load_daemon_settings

    assert tuning.mpc.torque_rate_max == load_daemon_settings().safety.max_torque_rate
    c = StabilityController(vehicle, tuning)
    rates: list[float] = []
    schedule = controller_module.torque_rate
    monkeypatch.setattr(controller_module, "torque_rate",
                        lambda *args: rates.append(schedule(*args)) or rates[-1])
    previous, last_time, bound_at = None, None, set()
    for m in recording:
        rates.clear()
        commands, _ = c.step(m)
        if previous is not None and commands.state is CommandState.ACTIVE:
            (rate,) = rates
            assert tuning.mpc.hold_torque_rate <= rate <= tuning.mpc.torque_rate_max
            step = rate * (m.time - last_time)
            moves = [abs(a - b) for a, b in zip(commands.torques, previous, strict=True)]
            assert max(moves) <= step + 1e-9
            if max(moves) >= step - 1e-9:
                bound_at.add(rate)
        previous, last_time = commands.torques, m.time
    assert min(bound_at) < 1.05 * tuning.mpc.hold_torque_rate
    assert max(bound_at) == tuning.mpc.torque_rate_max


def test_runs_at_500_hz_closed_loop(plant_run, vehicle, tuning):
    c = StabilityController(vehicle, tuning)
    out = plant_run("fishhook", controller=c, dt=0.002, duration=4.0)
    statuses = [s for _, _, s in out]
    assert not any(s.core_fault for s in statuses)
    assert sum(s.solver_fallback for s in statuses) < 0.02 * len(statuses)
    assert any(s.mode is ControlMode.ROLLOVER_PREVENTION for s in statuses)


@pytest.mark.parametrize("speed_kph", [65.0, 75.0])
def test_every_tick_of_the_fishhook_solves_its_qp_without_a_plan_shift(plant_run, vehicle,
                                                                      tuning, speed_kph):
    """With the torque rate scheduled the holds' QPs are tightly boxed (10 N m per tick); OSQP
    with its Ruiz scaling fitted to the set-up's sparsity patterns ran 6 / 2 of these ticks to
    max_iter (plan-shift fallbacks) and 10 / 29 to an inaccurate solve (mpc.osqp_settings)."""
    out = plant_run("fishhook", controller=StabilityController(vehicle, tuning),
                    speed_kph=speed_kph)
    statuses = [s for _, _, s in out if s.solver_status is not SolverStatus.NOT_RUN]
    assert len(statuses) > 700
    assert not any(s.solver_fallback for s in statuses)
    inaccurate = sum(s.solver_status is SolverStatus.SOLVED_INACCURATE for s in statuses)
    assert inaccurate <= 0.005 * len(statuses)


def test_active_control_prevents_the_two_wheel_lift_of_the_passive_fishhook(
        plant_run, vehicle, tuning):
    passive = plant_run("fishhook")
    active = plant_run("fishhook", controller=StabilityController(vehicle, tuning))

    def peak(run):
        return max(abs(s.truth["RIG_TRUTH_EVENTS"]["TRUE_LTR"]) for s, _, _ in run)

    def lifted(run):
        return any(s.truth["RIG_TRUTH_EVENTS"]["TWO_WHEEL_LIFT"] > 0.5 for s, _, _ in run)

    assert lifted(passive) and peak(passive) >= 0.99
    assert not lifted(active) and peak(active) < 0.95


def test_a_status_without_an_estimate_reports_zeros(vehicle, tuning, recording):
    """Inputs invalid: no estimate, so the status carries zeros, not stale or made-up values."""
    c = StabilityController(vehicle, tuning)
    m = dataclasses.replace(recording[5], validity=InputValidity(imu=False))
    status = c.step(m)[1]
    assert (status.vx, status.vy, status.sideslip, status.roll, status.suspension_roll,
            status.roll_rate, status.mu) == (0.0,) * 7
    assert status.fz == status.fx == (0.0,) * 4
    assert status.solver_status is SolverStatus.NOT_RUN and not status.solver_fallback
    assert (status.ltr_predicted, status.yaw_rate_ref, status.speed_ref, status.ltr_now,
            status.vx_confidence, status.mu_confidence) == (0.0,) * 6
    assert math.isnan(status.ltr_desired) and status.timings == (0.0,) * 4
    assert status.inputs_degraded and status.solver_iterations == 0
    assert status.mode is ControlMode.PASSIVE


def test_non_finite_pedals_give_zero_torque(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    commands, status = c.step(dataclasses.replace(recording[5], accel_pedal=math.nan))
    assert commands.torques == (0.0, 0.0, 0.0, 0.0) and status.inputs_degraded


def test_a_long_gap_is_integrated_as_max_dt_and_a_clock_step_back_as_zero(
        vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    seen: list[float] = []
    update = c.estimator.update

    def recording_update(m, dt):
        seen.append(dt)
        return update(m, dt)

    c.estimator.update = recording_update
    first = recording[0]
    for t in (first.time, first.time + 0.01, first.time + 5.0, first.time + 4.0):
        c.step(dataclasses.replace(first, time=t))
    assert seen == [0.0, pytest.approx(0.01), 0.1, 0.0]


def test_outputs_are_immutable(vehicle, tuning, recording):
    commands, status = StabilityController(vehicle, tuning).step(recording[0])
    fault = CoreFault("RuntimeError", "x", ())
    for value, name in ((commands, "state"), (status, "mode"), (fault, "kind")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(value, name, None)
    assert fault.where == "" and fault.text == "RuntimeError: x"
    assert CoreFault("KeyError", "", ()).text == "KeyError"


def _capturing_solver(c: StabilityController) -> list:
    solutions: list = []
    solve = c.mpc.solve

    def capture():
        solutions.append(solve())
        return solutions[-1]

    c.mpc.solve = capture
    return solutions


def test_the_first_planned_force_goes_to_eq20_with_the_planned_wheel_acceleration(
        vehicle, tuning, recording, monkeypatch):
    """u_0 of the plan, with the wheel acceleration the plan implies ((vx_1 - vx) / step / r),
    is what forces_to_torques turns into the command (before the torque-rate limit)."""
    import fwid.daemon.core.controller as controller_module

    c = StabilityController(vehicle, tuning)
    for m in recording[:10]:
        c.step(m)
    solutions = _capturing_solver(c)
    calls = []

    def spy(forces, fz, wheel_speeds, wheel_accel, vehicle_config):
        calls.append((forces, fz, wheel_speeds, wheel_accel))
        return forces_to_torques(forces, fz, wheel_speeds, wheel_accel, vehicle_config)

    monkeypatch.setattr(controller_module, "forces_to_torques", spy)
    m = recording[10]
    status = c.step(m)[1]
    (solution,) = solutions
    assert status.solver_status is SolverStatus.SOLVED and not status.solver_fallback
    accel = (solution.predicted_vx[0] - status.vx) / tuning.mpc.step
    assert calls == [(solution.plan[0], status.fz, m.wheel_speeds,
                      accel / vehicle.tyre.effective_radius)]


def test_the_supervisor_gets_the_estimated_roll_roll_rate_and_speed(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    seen = []
    update = c.supervisor.update

    def spy(*args):
        seen.append(args)
        return update(*args)

    c.supervisor.update = spy
    for m in recording[:20]:
        status = c.step(m)[1]
    _, _, vx, roll, roll_rate, yaw_rate, *_ = seen[-1]
    assert (vx, roll, roll_rate) == (status.vx, status.suspension_roll, status.roll_rate)
    assert yaw_rate == pytest.approx(recording[19].yaw_rate, abs=0.05)


def test_stage_timings_come_from_the_timer_only(vehicle, tuning, recording):
    # A clock far from zero: each stage is a difference of two readings (t1 + t0 would show).
    ticks = iter(range(100, 1000))
    c = StabilityController(vehicle, tuning, timer=lambda: float(next(ticks)))
    status = c.step(recording[10])[1]
    assert status.solver_status is SolverStatus.SOLVED and status.timings == (1.0,) * 4
    slow = dataclasses.replace(recording[11], wheel_speeds=(0.1,) * 4, time=recording[11].time)
    c.reset()
    assert c.step(slow)[1].timings == (1.0, 0.0, 0.0, 0.0)   # below min_speed: estimation only
    c.reset()
    off = dataclasses.replace(recording[12], enable_request=False)
    assert c.step(off)[1].timings == (1.0, 1.0, 0.0, 0.0)    # not enabled: no MPC stages
    untimed = StabilityController(vehicle, tuning).step(recording[10])[1]
    assert untimed.timings == (0.0, 0.0, 0.0, 0.0)


def test_the_mpc_plans_from_the_forces_a_passive_tick_sent(vehicle, tuning, recording):
    """After passive ticks (here: not enabled) the next plan's increments start from the sent
    torques as wheel forces, T / r, not from an older plan or the torques themselves."""
    c = StabilityController(vehicle, tuning)
    problems = []
    load = c.mpc.load

    def spy(problem):
        problems.append(problem)
        load(problem)

    c.mpc.load = spy
    for m in recording[:10]:
        sent = c.step(dataclasses.replace(m, enable_request=False, accel_pedal=0.3))[0].torques
    assert not problems and min(sent) > 100.0   # N m: a force r would change
    c.step(recording[10])
    r = vehicle.tyre.effective_radius
    assert problems[0].u_previous == pytest.approx([t / r for t in sent], rel=1e-12)


def test_valid_suspension_displacements_reach_the_loads(vehicle, tuning, recording):
    """Valid displacements are used (the damper and spring terms of eq. 21); only invalid ones
    are replaced. Zeroed but valid displacements must give other loads than the measured."""
    measured, zeroed = StabilityController(vehicle, tuning), StabilityController(vehicle, tuning)
    for m in recording[:60]:
        a = measured.step(m)[1]
        b = zeroed.step(dataclasses.replace(m, suspension_displacements=(0.0,) * 4))[1]
    assert a.loads_from_suspension and b.loads_from_suspension
    assert max(abs(x - y) for x, y in zip(a.fz, b.fz, strict=True)) > 100.0   # N
    assert abs(a.roll - b.roll) > math.radians(0.5)


def test_each_wheel_is_rate_limited_toward_its_own_request(vehicle, tuning):
    c = StabilityController(vehicle, tuning)
    c.last_torques = (0.0, 100.0, 200.0, 300.0)
    step = 100.0
    limited = c._rate_limited((1000.0, -1000.0, 1000.0, 250.0), step)
    assert limited == (step, 100.0 - step, 200.0 + step, 250.0)


def test_the_status_reports_the_estimated_lateral_speed(vehicle, tuning, recording):
    c = StabilityController(vehicle, tuning)
    for m in recording[:80]:
        status = c.step(m)[1]
    assert status.vy != 0.0
    assert status.sideslip == pytest.approx(math.atan2(status.vy, status.vx), abs=1e-6)


@pytest.mark.parametrize(("front_trade", "rear_trade"), [(True, True), (True, False),
                                                         (False, True), (False, False)])
def test_wheels_trade_lateral_force_in_rollover_prevention_only(
        vehicle, tuning, recording, monkeypatch, front_trade, rear_trade):
    """The force bounds let the fronts past their friction ellipse exactly on the ticks that run
    in ROLLOVER_PREVENTION while mpc.rollover_front_trade is on, and the rears on those of them
    whose estimated rear slip angle is below beta_lim while mpc.rollover_rear_trade is on."""
    import fwid.daemon.core.controller as controller_module

    traded, rear_slips = [], []

    def spy(*args):
        traded.append(args[-1])
        return force_limits(*args)

    monkeypatch.setattr(controller_module, "force_limits", spy)
    t = dataclasses.replace(tuning, mpc=dataclasses.replace(
        tuning.mpc, rollover_front_trade=front_trade, rollover_rear_trade=rear_trade))
    c = StabilityController(vehicle, t)
    update = c.estimator.update

    def estimated(*args):
        est = update(*args)
        rear_slips.append(est.rear_slip_angle)
        return est

    monkeypatch.setattr(c.estimator, "update", estimated)
    modes, slips = [], []
    for m in recording:
        before = len(traded)
        status = c.step(m)[1]
        if len(traded) > before:
            modes.append(status.mode)
            slips.append(rear_slips[-1])
    assert len(modes) == len(traded) > 0
    assert ControlMode.ROLLOVER_PREVENTION in modes and ControlMode.NORMAL in modes
    beta_lim = tuning.supervisor.beta_lim
    assert any(abs(b) < beta_lim for b, mode in zip(slips, modes, strict=True)
               if mode is ControlMode.ROLLOVER_PREVENTION)
    expected = []
    for mode, rear_slip in zip(modes, slips, strict=True):
        rollover = mode is ControlMode.ROLLOVER_PREVENTION
        front = front_trade and rollover
        rear = rear_trade and rollover and abs(rear_slip) < beta_lim
        expected.append((front, front, rear, rear))
    assert traded == expected


@pytest.mark.parametrize("rear_slip_deg", [0.0, 5.9, -5.9, 6.1, -6.1, 20.0])
def test_a_rear_past_the_sliding_limit_keeps_its_friction_ellipse(vehicle, tuning,
                                                                  rear_slip_deg):
    """beta_lim_deg is 6 (config/controller.yaml): the rears trade below it, either side."""
    assert tuning.supervisor.beta_lim_deg == 6.0
    c = StabilityController(vehicle, tuning)
    rears = c._lateral_traded(ControlMode.ROLLOVER_PREVENTION, math.radians(rear_slip_deg))[2:]
    assert rears == ((True, True) if abs(rear_slip_deg) < 6.0 else (False, False))
    assert c._lateral_traded(ControlMode.LATERAL_STABILITY, 0.0) == NO_WHEEL

"""The condensed QP of eq. (25)-(26): OSQP's solution satisfies the constraints and matches a
second method, a dense KKT solve (numpy) of the equality-constrained QP on the active set OSQP
found; the predicted states, the cost and the LTR rows are held to the Euler steps of the
linearised model (eq. 23) stepped by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fwid.daemon.core.mpc import KN, NU, ModelPredictiveController, MpcProblem, SolverStatus
from fwid.daemon.core.vehicle_model import VehicleModel


def make_problem(model: VehicleModel, tight: bool, p: int,
                 torque_rate: float = 10_000.0) -> MpcProblem:
    """``torque_rate`` in N m/s per wheel (the configured full rate by default)."""
    x0 = (18.0, 0.4, 0.35, 0.05, 0.15)
    u0 = (300.0, 300.0, 300.0, 300.0)
    fz = model.wheel_loads(x0[3], x0[4], 6.0, 0.0)
    lin = model.linearise(x0, u0, 0.06, fz, 1.0)
    limit = 600.0 if tight else 4000.0
    return MpcProblem(
        state=x0, linearisation=lin, u_operating=u0, u_previous=(200.0, 400.0, 200.0, 400.0),
        u_driver=u0, speed_refs=tuple(17.0 - 0.05 * j for j in range(p)), yaw_rate_ref=0.25,
        u_min=(-limit,) * 4, u_max=(limit,) * 4, ltr_max=0.5, torque_rate=torque_rate)


def solve_tight(vehicle, tuning, soft: bool, tight: bool):
    solver = dataclasses.replace(tuning.mpc.solver, eps_abs=1e-9, eps_rel=1e-9, max_iter=200000)
    mt = dataclasses.replace(tuning.mpc, solver=solver, ltr_soft_constraint=soft,
                             ltr_slack_weight=100.0)
    model = VehicleModel(vehicle)
    mpc = ModelPredictiveController(model, mt)
    problem = make_problem(model, tight, mpc.p)
    mpc.load(problem)
    solution = mpc.solve()
    return mpc, problem, solution



def loaded_constraints(model: VehicleModel, mpc_tuning) -> tuple:
    """A controller with ``make_problem`` loaded: (mpc, problem, dense A, lower, upper)."""
    mpc = ModelPredictiveController(model, mpc_tuning)
    problem = make_problem(model, False, mpc.p)
    mpc.load(problem)
    _, _, _, lo, up = mpc.loaded
    return mpc, problem, mpc.dense()[1], lo, up


def euler_states(problem: MpcProblem, u: np.ndarray, p: int, nc: int, dt: float) -> np.ndarray:
    """x_1 .. x_p stepped by hand through eq. (23) linearised, x_(j+1) = x_j + dT (f0 + A (x_j -
    x0) + B (u_j - u0)), u (kN) held after the control horizon: the reference the condensed
    QP's sensitivities are held to."""
    lin = problem.linearisation
    x0, u0 = np.array(problem.state), np.array(problem.u_operating)
    a, b, f0 = np.array(lin.a), np.array(lin.b), np.array(lin.xdot)
    x, states = x0.copy(), []
    for j in range(p):
        uj = u[NU * min(j, nc - 1):NU * min(j, nc - 1) + NU] * KN
        x = x + dt * (f0 + a @ (x - x0) + b @ (uj - u0))
        states.append(x)
    return np.array(states)


@pytest.mark.parametrize(("soft", "tight"), [(False, False), (False, True), (True, True)])
def test_osqp_matches_kkt_solution_on_active_set(vehicle, tuning, soft, tight):
    mpc, _problem, solution = solve_tight(vehicle, tuning, soft, tight)
    assert solution.status is SolverStatus.SOLVED
    _, _, q, lo, up = mpc.loaded
    p_full, a = mpc.dense()
    z = mpc.solver.solve()[2]   # same problem again: the primal vector
    az = a @ z
    assert np.all(az >= lo - 1e-5) and np.all(az <= up + 1e-5)
    # Active set: equalities and bounds met with equality.
    scale = 1e-6 * (1 + np.abs(az))
    at_lo = np.abs(az - lo) <= scale
    at_up = np.abs(az - up) <= scale
    active = at_lo | at_up
    if tight:
        assert active.sum() > 0   # some input bounds are active
    a_act = a[active]
    b_act = np.where(at_lo, lo, up)[active]
    n, k = p_full.shape[0], a_act.shape[0]
    kkt = np.block([[p_full, a_act.T], [a_act, np.zeros((k, k))]])
    rhs = np.concatenate([-q, b_act])
    sol, *_ = np.linalg.lstsq(kkt, rhs, rcond=None)
    z_ref, y_ref = sol[:n], sol[n:]
    np.testing.assert_allclose(z, z_ref, rtol=1e-4, atol=1e-4)
    # Dual signs: multipliers push away from the bound they sit on (not needed at equalities).
    inequality = (lo != up)[active]
    upper = at_up[active] & ~at_lo[active]
    lower = at_lo[active] & ~at_up[active]
    assert np.all(y_ref[inequality & upper] >= -1e-5)
    assert np.all(y_ref[inequality & lower] <= 1e-5)


def test_the_first_predicted_step_is_the_euler_step_of_the_linearisation(vehicle, tuning):
    mpc, problem, solution = solve_tight(vehicle, tuning, False, False)
    lin, x0, u0 = problem.linearisation, problem.state, problem.u_operating
    u_first = solution.plan[0]
    dt = mpc.dt
    expected = [x0[k] + dt * (lin.xdot[k] + sum(lin.b[k][c] * (u_first[c] - u0[c])
                                                for c in range(NU))) for k in range(5)]
    assert solution.predicted_vx[0] == pytest.approx(expected[0], abs=1e-6)


@pytest.mark.parametrize("horizon", [1, 15, 16])
def test_the_step_times_are_those_of_the_predicted_states(vehicle, tuning, horizon):
    """The speed references are sampled where the QP predicts: x_1 .. x_p, one MPC step
    apart from x_0 at t = 0 (``euler_states``)."""
    mt = dataclasses.replace(tuning.mpc, horizon=horizon, n_control=1)
    mpc = ModelPredictiveController(VehicleModel(vehicle), mt)
    np.testing.assert_allclose(mpc.step_times, [(j + 1) * mt.step for j in range(horizon)])


def test_increment_and_box_bounds_hold_in_the_plan(vehicle, tuning):
    _, problem, solution = solve_tight(vehicle, tuning, False, True)
    du = problem.torque_rate * tuning.mpc.step / vehicle.tyre.effective_radius
    previous = problem.u_previous
    for u in solution.plan:
        for k in range(NU):
            assert abs(u[k] - previous[k]) <= du + 1e-3
            assert problem.u_min[k] - 1e-3 <= u[k] <= problem.u_max[k] + 1e-3
        previous = u
    assert KN == 1000.0
    # and the boxes bind: the tight problem's plan rides both limits (a box row scaled, or its
    # bounds left at their preset, would hold it elsewhere)
    forces = [f for u in solution.plan for f in u]
    assert max(forces) == pytest.approx(problem.u_max[0], abs=1e-2)
    assert min(forces) == pytest.approx(problem.u_min[0], abs=1e-2)


def test_non_finite_problem_is_flagged_not_raised(vehicle, tuning):
    model = VehicleModel(vehicle)
    mpc = ModelPredictiveController(model, tuning.mpc)
    problem = dataclasses.replace(make_problem(model, False, mpc.p), yaw_rate_ref=float("nan"))
    mpc.load(problem)
    assert mpc.solve().status is SolverStatus.NON_FINITE


@pytest.mark.parametrize(("array", "value", "flagged"), [
    (0, math.nan, True), (0, math.inf, True), (1, math.nan, True), (1, math.inf, True),
    (2, math.nan, True), (2, -math.inf, True), (3, math.nan, True), (4, math.nan, True),
    (3, -math.inf, False), (4, math.inf, False)])     # an open bound is a bound
def test_each_qp_array_is_checked_before_osqp_sees_it(vehicle, tuning, array, value, flagged):
    """The cost values, the constraint values, the linear cost, the lower and the upper
    bounds: a NaN (or an infinity where a finite value is needed) in any of them is
    NON_FINITE, not handed on."""
    model = VehicleModel(vehicle)
    mpc = ModelPredictiveController(model, tuning.mpc)
    mpc.load(make_problem(model, False, mpc.p))
    loaded = [a.copy() for a in mpc.loaded]
    loaded[array][len(loaded[array]) // 2] = value
    mpc.loaded = tuple(loaded)
    assert (mpc.solve().status is SolverStatus.NON_FINITE) is flagged


def test_the_qp_objective_is_eq25_evaluated_by_hand(vehicle, tuning):
    """0.5 z'Pz + q'z differs between two arbitrary decision vectors by what eq. (25) summed by
    hand does (its constant terms cancel): w_v (vx_j - vx_ref_j)^2 + w_r (r_j - r_ref)^2 over
    the horizon with the states stepped by hand (euler_states), w_du per force increment (the
    first from the previous command) and w_s toward the driver's split, forces in kN, over the
    control horizon."""
    model = VehicleModel(vehicle)
    mt = tuning.mpc
    mpc = ModelPredictiveController(model, mt)
    problem = make_problem(model, False, mpc.p)
    mpc.load(problem)
    _, _, q, _, _ = mpc.loaded
    p_full = mpc.dense()[0]
    u_prev = np.array(problem.u_previous) / KN
    u_driver = np.array(problem.u_driver) / KN

    def by_hand(z: np.ndarray) -> float:
        total = 0.0
        for j, x in enumerate(euler_states(problem, z, mpc.p, mpc.nc, mpc.dt)):
            total += mt.weight_speed * (x[0] - problem.speed_refs[j]) ** 2
            total += mt.weight_yaw_rate * (x[2] - problem.yaw_rate_ref) ** 2
        previous = u_prev
        for j in range(mpc.nc):
            u = z[mpc.iu(j):mpc.iu(j) + NU]
            total += mt.weight_move * np.sum((u - previous) ** 2)
            total += mt.weight_driver_split * np.sum((u - u_driver) ** 2)
            previous = u
        return total

    rng = np.random.default_rng(7)
    z1, z2 = (rng.normal(size=mpc.n) * 0.5 for _ in range(2))
    qp = [0.5 * z @ p_full @ z + q @ z for z in (z1, z2)]
    assert mt.weight_speed != mt.weight_yaw_rate   # else a swap would not show
    assert qp[0] - qp[1] == pytest.approx(by_hand(z1) - by_hand(z2), rel=1e-9)


@pytest.mark.parametrize(("roll", "rate", "ay"), [(0.05, 0.0, 0.0), (0.0, 0.3, 0.0),
                                                   (0.0, 0.0, 6.0), (-0.04, 0.2, -7.5)])
def test_the_qps_ltr_is_the_models_eq15(vehicle, tuning, roll, rate, ay):
    """The constraint's LTR = c_phi phi + c_rate phi_dot + c_ay a_y is eq. (15) with the
    geometric part, as the model and the supervisor compute it."""
    model = VehicleModel(vehicle)
    mpc = ModelPredictiveController(model, tuning.mpc)
    assert mpc.c_phi * roll + mpc.c_rate * rate + mpc.c_ay * ay == pytest.approx(
        model.load_transfer_ratio(roll, rate, ay), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("torque_rate", [1_000.0, 10_000.0])
def test_the_force_increment_bound_is_the_ticks_torque_rate_over_one_step(vehicle, tuning,
                                                                         torque_rate):
    """|u_j - u_(j-1)| <= torque_rate * step / r (kN in the QP), the rate of the problem loaded
    (the schedule's of that tick), from the last command for u_0; each box row stays reachable
    from the last command within (j + 1) increments. Loaded after a problem at another rate,
    so bounds kept from the tick before fail it."""
    model = VehicleModel(vehicle)
    mpc = ModelPredictiveController(model, tuning.mpc)
    mpc.load(make_problem(model, False, mpc.p, torque_rate=25_000.0))
    tight = make_problem(model, True, mpc.p, torque_rate=torque_rate)
    mpc.load(tight)
    lo, up = mpc.loaded[3], mpc.loaded[4]
    du = torque_rate * tuning.mpc.step / vehicle.tyre.effective_radius / KN
    u_prev = np.array(tight.u_previous) / KN
    inc = mpc.rows_inc.start
    np.testing.assert_allclose(lo[inc:inc + NU], u_prev - du, rtol=1e-12)
    np.testing.assert_allclose(up[inc:inc + NU], u_prev + du, rtol=1e-12)
    np.testing.assert_allclose(lo[inc + NU:mpc.rows_inc.stop], -du, rtol=1e-12)
    np.testing.assert_allclose(up[inc + NU:mpc.rows_inc.stop], du, rtol=1e-12)
    box_lo = lo[mpc.rows_box].reshape(mpc.nc, NU)
    box_up = up[mpc.rows_box].reshape(mpc.nc, NU)
    for j in range(mpc.nc):
        reach = (j + 1) * du
        np.testing.assert_allclose(box_lo[j], np.minimum(np.array(tight.u_min) / KN,
                                                         u_prev + reach), rtol=1e-12)
        np.testing.assert_allclose(box_up[j], np.maximum(np.array(tight.u_max) / KN,
                                                         u_prev - reach), rtol=1e-12)


@pytest.mark.parametrize(("soft", "tight"), [(False, False), (True, True)])
def test_the_plan_forward_simulated_gives_the_solutions_speeds_and_ltr_peak(vehicle, tuning,
                                                                           soft, tight):
    """The returned plan, stepped through eq. (23) by hand (x_(j+1) = x_j + dT (f0 + A (x_j -
    x0) + B (u_j - u0)) with the full Jacobians, inputs held after the control horizon): the
    states the QP predicted, every step's vx and the peak |LTR| (eq. 15 + the geometric part
    at a_y = vx r). Catches a Jacobian entry missing from the QP's sparsity masks, a shifted
    state or input column, and the peak's own arithmetic."""
    mpc, problem, solution = solve_tight(vehicle, tuning, soft, tight)
    assert solution.status is SolverStatus.SOLVED
    model = VehicleModel(vehicle)
    lin, x0, u0 = problem.linearisation, np.array(problem.state), np.array(problem.u_operating)
    a, b, f0 = np.array(lin.a), np.array(lin.b), np.array(lin.xdot)
    x = x0.copy()
    speeds, peak = [], 0.0
    for j in range(mpc.p):
        u = np.array(solution.plan[min(j, mpc.nc - 1)])
        x = x + mpc.dt * (f0 + a @ (x - x0) + b @ (u - u0))
        speeds.append(x[0])
        peak = max(peak, abs(model.load_transfer_ratio(x[3], x[4], x[0] * x[2])))
    assert solution.predicted_vx == pytest.approx(speeds, abs=1e-4)
    assert 0.05 < peak < 1.0
    assert solution.predicted_ltr_peak == pytest.approx(peak, abs=1e-4)
    # Every state of every step, not only vx and the peak (a roll angle that never integrates
    # its roll rate, A[3][4] missing, leaves both nearly as they are).
    z = mpc.solver.solve()[2]   # the same problem again: the primal vector
    np.testing.assert_allclose(mpc.predicted_states(z),
                               euler_states(problem, z, mpc.p, mpc.nc, mpc.dt),
                               rtol=1e-9, atol=1e-9)


def test_the_increment_rows_are_each_input_less_its_predecessor(vehicle, tuning):
    """Eq. (26) rows for an arbitrary decision vector: u_0 within du of the last command, then
    u_j - u_(j-1) within +/-du, wheel by wheel (kN)."""
    mpc, problem, a, lo, up = loaded_constraints(VehicleModel(vehicle), tuning.mpc)
    z = np.random.default_rng(5).normal(size=mpc.n)
    az = a @ z
    u_prev = np.array(problem.u_previous) / KN
    inc = mpc.rows_inc.start
    assert mpc.rows_inc.stop - inc == NU * mpc.nc
    for j in range(mpc.nc):
        for k in range(NU):
            row = inc + NU * j + k
            before = z[mpc.iu(j - 1) + k] if j else 0.0
            assert az[row] == pytest.approx(z[mpc.iu(j) + k] - before, rel=1e-12)
            centre = u_prev[k] if j == 0 else 0.0
            du = problem.torque_rate * mpc.dt / mpc.radius / KN
            assert (lo[row], up[row]) == pytest.approx((centre - du, centre + du))


def test_the_soft_ltr_rows_are_the_linearised_eq15_minus_the_slack(vehicle, tuning):
    """For an arbitrary decision vector, each LTR row of the soft constraint, less its bound,
    is c_phi phi_j + c_rate phi_dot_j + c_ay (r0 vx_j + vx0 r_j - vx0 r0) -/+ s_j -/+ LTR_max
    (a_y = vx r linearised about x0) at the states stepped by hand, and the slacks >= 0 with
    their weight on P's diagonal."""
    soft = dataclasses.replace(tuning.mpc, ltr_soft_constraint=True)
    mpc, problem, a, lo, up = loaded_constraints(VehicleModel(vehicle), soft)
    z = np.random.default_rng(11).normal(size=mpc.n)
    vx0, r0 = problem.state[0], problem.state[2]
    az = a @ z
    states = euler_states(problem, z, mpc.p, mpc.nc, mpc.dt)
    for j in range(1, mpc.p + 1):
        vx, _, r, phi, rate = states[j - 1]
        slack = z[mpc.islack(j)]
        ltr = mpc.c_phi * phi + mpc.c_rate * rate + mpc.c_ay * (r0 * vx + vx0 * r - vx0 * r0)
        hi, low = mpc.rows_ltr_hi.start + j - 1, mpc.rows_ltr_lo.start + j - 1
        assert az[hi] - up[hi] == pytest.approx(ltr - slack - problem.ltr_max, abs=1e-9)
        assert az[low] - lo[low] == pytest.approx(ltr + slack + problem.ltr_max, abs=1e-9)
        assert az[mpc.rows_slack.start + j - 1] == pytest.approx(slack, rel=1e-12)
    assert np.all(lo[mpc.rows_ltr_hi] == -np.inf) and np.all(up[mpc.rows_ltr_lo] == np.inf)
    assert np.all(lo[mpc.rows_slack] == 0.0) and np.all(up[mpc.rows_slack] == np.inf)
    p_diag = np.diag(mpc.dense()[0])
    assert [p_diag[mpc.islack(j)] for j in range(1, mpc.p + 1)] == pytest.approx(
        [2.0 * soft.ltr_slack_weight] * mpc.p)

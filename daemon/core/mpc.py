"""MPC of eq. (23)-(26) as one condensed QP, set up once, updated in place and solved with
OSQP (``qp_solver``).

Decision vector z = [u_0 .. u_{n_c-1}, s_1 .. s_p] (wheel forces in kN, LTR slacks when the
soft LTR constraint is on); inputs after the control horizon are held at u_{n_c-1}. The states
are not decision variables: the Euler-discretised linearisation of eq. (23),
x_{j+1} = Ad x_j + Bd u_j + e with Ad = I + A dT, Bd = B dT, e = dT (f0 - A x0 - B u0) (exact
to first order around the operating point (x0, u0)), gives every predicted state as its free
response plus its response to the inputs, x_j = F_j + G_j u, stepped once a tick. Cost
(eq. 25): sum_j w_v (vx_j - vx_ref_j)^2 + w_r (r_j - r_ref)^2 (outputs of eq. 24) + w_du
|u_j - u_{j-1}|^2 + w_s |u_j - u_driver|^2 + rho s_j^2, written in u: P's values (its dense
upper triangle) and q change per tick, computed by ``condensed_qp`` (a kernel: compiled by
Numba where the tuning asks). Constraints (eq. 26): force boxes and force increments
(fixed rows), and optionally |LTR_j| <= LTR_max + s_j with LTR linearised from eq. (15) plus
the geometric part (a_y taken as vx r), whose rows follow the dynamics.

Before, the states were decision variables, and the dynamics' equality rows (75, their values
new every tick) made OSQP refactor a KKT system four times the size every tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from fwid.config.kernels import Kernel, select
from fwid.config.vehicle import GRAVITY
from fwid.daemon.core.condensed_qp import KN, NU, NX, condensed_values
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.qp_solver import SparseQpSolver
from fwid.daemon.core.tuning import MpcTuning, SolverTuning
from fwid.daemon.core.vehicle_model import Linearisation, State, VehicleModel
from fwid.dbc.enums import SolverStatus

_OSQP_STATUS = {
    osqp.SolverStatus.OSQP_SOLVED: SolverStatus.SOLVED,
    osqp.SolverStatus.OSQP_SOLVED_INACCURATE: SolverStatus.SOLVED_INACCURATE,
    osqp.SolverStatus.OSQP_MAX_ITER_REACHED: SolverStatus.MAX_ITER,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE: SolverStatus.INFEASIBLE,
    osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE_INACCURATE: SolverStatus.INFEASIBLE,
    osqp.SolverStatus.OSQP_DUAL_INFEASIBLE: SolverStatus.INFEASIBLE,
    osqp.SolverStatus.OSQP_DUAL_INFEASIBLE_INACCURATE: SolverStatus.INFEASIBLE,
}


@dataclass(frozen=True)
class MpcProblem:
    """Everything that changes from tick to tick."""

    state: State                   # x0, also the linearisation point
    linearisation: Linearisation   # at (x0, u0)
    u_operating: Quad              # u0, N
    u_previous: Quad               # last commanded forces, N (increment reference)
    u_driver: Quad                 # the driver's equal split, N
    speed_refs: tuple[float, ...]  # vx reference at steps 1..p, m/s
    yaw_rate_ref: float            # rad/s
    u_min: Quad                    # N
    u_max: Quad                    # N
    ltr_max: float
    torque_rate: float             # N m/s per wheel: eq. (26)'s increment this tick


@dataclass(frozen=True)
class MpcSolution:
    status: SolverStatus
    iterations: int
    plan: tuple[Quad, ...]         # u_0 .. u_{n_c-1}, N (empty unless solved)
    predicted_ltr_peak: float      # max |LTR| over the horizon in the solution
    predicted_vx: tuple[float, ...]


def osqp_settings(s: SolverTuning) -> dict[str, Any]:
    """The OSQP settings the MPC solves with. The adaptive-rho interval is fixed: OSQP's
    default derives it from the measured set-up time, which would make the iterates (and the
    outputs) depend on the wall clock. No Ruiz scaling: OSQP computes it once, at set-up, from
    the matrices it is given there, and the MPC sets up with its sparsity patterns (all ones)
    and updates every value each tick, so the scaling fitted nothing the solver then saw. With
    the torque rate scheduled (10 N m per tick in the holds) it cost iterations: controlled
    fishhook at 65 / 75 km/h (bench_controller.py's closed loop), p99 200 / 200 (max_iter),
    6 / 2 plan-shift fallbacks and 10 / 29 inaccurate solves; without it p99 150 / 170, none /
    none and 0 / 2."""
    return dict(verbose=False, warm_starting=True, polishing=False, max_iter=s.max_iter,
                eps_abs=s.eps_abs, eps_rel=s.eps_rel, rho=s.rho,
                check_termination=s.check_termination, adaptive_rho_interval=25, scaling=0)


def _csc_order(rows: np.ndarray, cols: np.ndarray,
               shape: tuple[int, int]) -> tuple[sp.csc_matrix, np.ndarray, np.ndarray]:
    """The pattern of the entries (rows, cols) as a CSC matrix of ones, and those entries'
    coordinates in its data order (explicit zeros kept: a value may be 0 on one tick)."""
    order = sp.csc_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)), shape=shape)
    index = order.data.astype(int) - 1
    pattern = sp.csc_matrix((np.ones(len(rows)), order.indices, order.indptr), shape=shape)
    return pattern, np.asarray(rows)[index], np.asarray(cols)[index]


class ModelPredictiveController:
    def __init__(self, model: VehicleModel, tuning: MpcTuning,
                 kernel: Kernel = Kernel.PYTHON) -> None:
        """``kernel``: how the QP values are computed (``condensed_qp``); where a compiled
        one cannot be had the source runs and ``kernel_unavailable`` says why."""
        self.tuning = tuning
        self.p, self.nc, self.dt = tuning.horizon, tuning.n_control, tuning.step
        self.step_times = tuple(j * self.dt for j in range(1, self.p + 1))   # x_1 .. x_p, s
        self.soft = tuning.ltr_soft_constraint
        self.radius = model.wheel_radius
        m, g, t = model.params.mass, GRAVITY, model.params.track
        # LTR = c_phi phi + c_rate phi_dot + c_ay a_y (eq. 15 + geometric part).
        self.c_phi = 2.0 * model.params.roll_stiffness / (m * g * t)
        self.c_rate = 2.0 * model.params.roll_damping / (m * g * t)
        self.c_ay = 2.0 * model.params.geometric_height / (g * t)
        self._build()
        example = self._kernel_arguments(np.zeros((NX, NX)), np.zeros((NX, NU)), np.zeros(NX),
                                         np.zeros(NX), np.zeros(NU), np.zeros(NU), np.zeros(NU))
        self.condensed_values, self.kernel_unavailable = select(kernel, condensed_values,
                                                                *example)

    # -- index helpers -------------------------------------------------------------------------
    def iu(self, j: int) -> int:
        """Column of u_j[0], j = 0..n_c-1."""
        return NU * j

    def islack(self, j: int) -> int:
        """Column of s_j, j = 1..p."""
        return NU * self.nc + (j - 1)

    # -- set-up once ---------------------------------------------------------------------------
    def _build(self) -> None:
        p, nc, t = self.p, self.nc, self.tuning
        nu = NU * nc
        n = nu + (p if self.soft else 0)
        self.n, self.nu = n, nu
        # Cost: the tracking part (new each tick) over the dense u block, plus the constant
        # move and driver-split terms and the slacks' weight, upper triangle (as OSQP takes P).
        self.cost_constant = np.zeros((n, n))
        for j in range(nc):
            moves = 2 if j < nc - 1 else 1   # increments j and j+1 touch u_j
            for k in range(NU):
                i = self.iu(j) + k
                self.cost_constant[i, i] = 2.0 * (t.weight_move * moves + t.weight_driver_split)
                if j >= 1:   # -2 w between u_j and u_(j-1), upper triangle only (OSQP's)
                    self.cost_constant[self.iu(j - 1) + k, i] = -2.0 * t.weight_move
        rows, cols = np.triu_indices(nu)
        if self.soft:
            for j in range(1, p + 1):
                self.cost_constant[self.islack(j), self.islack(j)] = 2.0 * t.ltr_slack_weight
            slacks = np.arange(nu, n)
            rows, cols = np.concatenate([rows, slacks]), np.concatenate([cols, slacks])
        p_pattern, self.p_rows, self.p_cols = _csc_order(rows, cols, (n, n))
        # Constraints: force boxes, increments (eq. 26), the soft LTR rows and the slacks.
        self.rows_box = slice(0, nu)
        self.rows_inc = slice(nu, 2 * nu)
        m = 2 * nu + (3 * p if self.soft else 0)
        self.m = m
        self.constraints = np.zeros((m, n))
        mask = np.zeros((m, n), dtype=bool)
        for i in range(nu):
            self.constraints[i, i] = 1.0                  # box
            self.constraints[nu + i, i] = 1.0             # increment from the previous input
            if i >= NU:
                self.constraints[nu + i, i - NU] = -1.0
        mask[self.constraints != 0.0] = True
        if self.soft:
            self.rows_ltr_hi = slice(2 * nu, 2 * nu + p)
            self.rows_ltr_lo = slice(2 * nu + p, 2 * nu + 2 * p)
            self.rows_slack = slice(2 * nu + 2 * p, m)
            mask[2 * nu:2 * nu + 2 * p, :nu] = True       # LTR_j over every input
            for j in range(p):
                self.constraints[self.rows_ltr_hi.start + j, nu + j] = -1.0
                self.constraints[self.rows_ltr_lo.start + j, nu + j] = 1.0
                self.constraints[self.rows_slack.start + j, nu + j] = 1.0
                mask[2 * nu + j, nu + j] = mask[2 * nu + p + j, nu + j] = True
                mask[self.rows_slack.start + j, nu + j] = True
        mask_rows, mask_cols = np.nonzero(mask)
        a_pattern, self.a_rows, self.a_cols = _csc_order(mask_rows, mask_cols, (m, n))
        self.q = np.zeros(n)
        self.lower = np.zeros(m)
        self.upper = np.zeros(m)
        self._preset()
        self.loaded: tuple[np.ndarray, ...] = ()
        # OSQP is set up with the constant cost terms and the constant constraint entries (a
        # positive definite P: the driver split weighs every input).
        self.p_setup = sp.csc_matrix((self.px_constant.copy(), p_pattern.indices,
                                      p_pattern.indptr), shape=(n, n))
        self.a_setup = sp.csc_matrix((self.ax.copy(), a_pattern.indices, a_pattern.indptr),
                                     shape=(m, n))
        self.solver = SparseQpSolver(self.p_setup, self.a_setup, **osqp_settings(t.solver))

    def _preset(self) -> None:
        """Buffers and the entries that do not change from tick to tick."""
        p, nc, nu, t = self.p, self.nc, self.nu, self.tuning
        # W_0 .. W_(p-1), C_0 .. C_(p-1) and a zero slot, each transposed (condensed_qp), and
        # where each entry of the responses (p x NX x (n_u + 1)) is read from in them.
        self.powers = np.zeros(((2 * p + 1) * (NU + 2), NX))
        # W_m .. W_(2m-1) from W_0 .. W_(m-1) and Ad^m, m = 1, 2, 4, ..: (m, how many of them)
        self.doubling = np.array([(m, min(m, p - m)) for m in (2 ** k for k in
                                                              range(p.bit_length())) if m < p],
                                 dtype=np.intp).reshape(-1, 2)
        # Each entry of the responses is a sum of two entries of those (the zero slot 2p where
        # a term is absent).
        zero = 2 * p
        index = np.full((p, NX, nu + 1), zero * NX * (NU + 2), dtype=np.intp)
        free = index.copy()
        flat = np.arange(self.powers.size).reshape(2 * p + 1, NU + 2, NX).transpose(0, 2, 1)
        for j in range(p):
            for c in range(nc):
                since = j - c    # steps since u_c entered (the last input: since it is held)
                slot = zero if since < 0 else since + (p if c == nc - 1 else 0)
                index[j, :, NU * c:NU * c + NU] = flat[slot, :, :NU]
            index[j, :, nu] = flat[p + j, :, NU]
            free[j, :, nu] = flat[j, :, NU + 1]
        self.response_index, self.free_index = index.ravel(), free.ravel()
        self.sensitivity = np.zeros((p, NX, nu + 1))
        # vx and r of every step (eq. 24), in the responses
        self.output_index = np.arange(self.sensitivity.size).reshape(
            self.sensitivity.shape)[:, (0, 2), :].ravel()
        # Eq. (26)'s increments (set each tick from the problem's torque rate) and the box
        # rows, which stay reachable from u_prev within them: (j + 1) du at u_j.
        self.increment_count = np.arange(1.0, nc + 1.0)[:, None]
        self.lo_box = self.lower[self.rows_box].reshape(nc, NU)
        self.up_box = self.upper[self.rows_box].reshape(nc, NU)
        if self.soft:
            self.lower[self.rows_ltr_hi] = -math.inf
            self.upper[self.rows_ltr_lo] = math.inf
            self.lower[self.rows_slack] = 0.0
            self.upper[self.rows_slack] = math.inf
        # The tracked outputs (eq. 24), vx and r of every step, each scaled by sqrt(2 w).
        self.output_scale = np.tile([math.sqrt(2.0 * t.weight_speed),
                                     math.sqrt(2.0 * t.weight_yaw_rate)], p)[:, None]
        self.references = np.zeros(2 * p)
        # P's values: the constant terms, to which the tracking part of the u block (the first
        # entries in CSC order) is added; A's values, of which only the LTR rows change.
        self.px_constant = self.cost_constant[self.p_rows, self.p_cols]
        self.n_triangle = nu * (nu + 1) // 2
        self.tri_index = np.ravel_multi_index(
            (self.p_rows[:self.n_triangle], self.p_cols[:self.n_triangle]), (nu, nu))
        self.ax = self.constraints[self.a_rows, self.a_cols]
        self.q_driver_scale = -2.0 * t.weight_driver_split
        self.q_move_scale = 2.0 * t.weight_move

    # -- per tick ------------------------------------------------------------------------------
    def predicted_states(self, u: np.ndarray) -> np.ndarray:
        """x_1 .. x_p (p x NX) for the inputs u (kN, n_c x NU flattened) of the loaded tick."""
        g = self.sensitivity
        return g[:, :, :self.nu] @ u[:self.nu] + g[:, :, self.nu]

    def _kernel_arguments(self, a: np.ndarray, b: np.ndarray, xdot: np.ndarray,
                          x0: np.ndarray, u0: np.ndarray, u_prev: np.ndarray,
                          u_driver: np.ndarray) -> tuple[Any, ...]:
        """``condensed_values``'s arguments: this tick's (u0 in N, u_prev and u_driver in kN)
        and the set-up's buffers and indices."""
        return (a, b, xdot, x0, u0, u_prev, u_driver, self.references, self.dt, self.doubling,
                self.response_index, self.free_index, self.output_index, self.output_scale,
                self.tri_index, self.px_constant, self.q_driver_scale, self.q_move_scale,
                self.powers)

    def matrices(self, problem: MpcProblem) -> tuple[np.ndarray, ...]:
        """This tick's P values (CSC order of its upper triangle), A values (CSC order), q, l
        and u for ``problem`` (views of this object's buffers)."""
        lin = problem.linearisation
        refs = self.references
        refs[0::2] = problem.speed_refs
        refs[1::2] = problem.yaw_rate_ref
        u_prev = np.array(problem.u_previous) / KN
        sensitivity, px, self.q[:self.nu] = self.condensed_values(*self._kernel_arguments(
            np.array(lin.a), np.array(lin.b), np.array(lin.xdot), np.array(problem.state),
            np.array(problem.u_operating), u_prev, np.array(problem.u_driver) / KN))
        self.sensitivity = g = sensitivity.reshape(self.sensitivity.shape)
        lo, up = self.lower, self.upper
        # Eq. (26): the torque rate the controller sends at this tick (one rate for the plan
        # and the commands), as force over one MPC step, kN.
        du = problem.torque_rate * self.dt / self.radius / KN
        reach = self.increment_count * du
        np.minimum(np.array(problem.u_min) / KN, u_prev + reach, out=self.lo_box)
        np.maximum(np.array(problem.u_max) / KN, u_prev - reach, out=self.up_box)
        inc = self.rows_inc.start
        lo[inc:inc + NU] = u_prev - du
        up[inc:inc + NU] = u_prev + du
        lo[inc + NU:self.rows_inc.stop] = -du
        up[inc + NU:self.rows_inc.stop] = du
        ax, nu = self.ax, self.nu
        if self.soft:
            vx0, r0 = problem.state[0], problem.state[2]
            # LTR_j = L x_j + constant, a_y ~ vx r linearised: vx0 r + r0 vx - vx0 r0
            ltr = np.array((self.c_ay * r0, 0.0, self.c_ay * vx0, self.c_phi, self.c_rate)) @ g
            constant = -self.c_ay * vx0 * r0 + ltr[:, nu]
            self.constraints[self.rows_ltr_hi, :nu] = ltr[:, :nu]
            self.constraints[self.rows_ltr_lo, :nu] = ltr[:, :nu]
            ax = self.constraints[self.a_rows, self.a_cols]
            up[self.rows_ltr_hi] = problem.ltr_max - constant
            lo[self.rows_ltr_lo] = -problem.ltr_max - constant
        return px, ax, self.q, lo, up

    def dense(self) -> tuple[np.ndarray, np.ndarray]:
        """The loaded tick's P (full, symmetric) and A, dense (tests, benchmarks)."""
        px, ax = self.loaded[0], self.loaded[1]
        p_up = sp.csc_matrix((px, self.p_setup.indices, self.p_setup.indptr),
                             shape=(self.n, self.n)).toarray()
        a = sp.csc_matrix((ax, self.a_setup.indices, self.a_setup.indptr),
                          shape=(self.m, self.n)).toarray()
        return p_up + p_up.T - np.diag(np.diag(p_up)), a

    def load(self, problem: MpcProblem) -> None:
        """Compute this tick's QP values (the linearisation stage)."""
        self.loaded = self.matrices(problem)

    def solve(self) -> MpcSolution:
        """Update OSQP with the loaded values and solve, warm-started from the last solution."""
        px, ax, q, lo, up = self.loaded
        # (the arrays' own all()/any(): np.all's Python wrapper cost half of these checks)
        if not (np.isfinite(px).all() and np.isfinite(ax).all() and np.isfinite(q).all()
                and not np.isnan(lo).any() and not np.isnan(up).any()):
            return MpcSolution(SolverStatus.NON_FINITE, 0, (), math.nan, ())
        self.solver.update(px, ax, q, lo, up)
        osqp_status, iterations, z = self.solver.solve()
        status = _OSQP_STATUS.get(osqp_status, SolverStatus.ERROR)
        if status not in (SolverStatus.SOLVED, SolverStatus.SOLVED_INACCURATE):
            return MpcSolution(status, iterations, (), math.nan, ())
        if z is None or not np.isfinite(z).all():
            return MpcSolution(SolverStatus.NON_FINITE, iterations, (), math.nan, ())
        plan = tuple(map(tuple, (z[:self.nu].reshape(self.nc, NU) * KN).tolist()))
        states = self.predicted_states(z)
        vx, r, phi, rate = states[:, 0], states[:, 2], states[:, 3], states[:, 4]
        ltr = self.c_phi * phi + self.c_rate * rate + self.c_ay * vx * r
        ltr_peak = float(np.abs(ltr).max())
        return MpcSolution(status, iterations, plan, ltr_peak, tuple(vx.tolist()))

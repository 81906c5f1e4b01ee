"""MPC of eq. (23)-(26) as one sparse QP, set up once, updated in place and solved with OSQP
(``qp_solver``).

Decision vector z = [x_1 .. x_p, u_0 .. u_{n_c-1}, s_1 .. s_p] (states, wheel forces in kN, LTR
slacks when the soft LTR constraint is on); inputs after the control horizon are held at
u_{n_c-1}. Dynamics: the Euler-discretised linearisation of eq. (23),
x_{j+1} = Ad x_j + Bd u_j + e with Ad = I + A dT, Bd = B dT, e = dT (f0 - A x0 - B u0),
so the prediction is exact to first order around the operating point (x0, u0). Cost (eq. 25):
sum_j w_v (vx_j - vx_ref_j)^2 + w_r (r_j - r_ref)^2 (outputs of eq. 24) + w_du |u_j - u_{j-1}|^2
+ w_s |u_j - u_driver|^2 + rho s_j^2. Constraints (eq. 26): force boxes, force increments, and
optionally |LTR_j| <= LTR_max + s_j with LTR linearised from eq. (15) plus the geometric part
(a_y taken as vx r). The sparsity pattern covers every entry that can be non-zero; only the
values of q, l, u and A change per tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import mul
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp

from fwid.config.vehicle import GRAVITY
from fwid.daemon.core.measurements import Quad
from fwid.daemon.core.qp_solver import SparseQpSolver
from fwid.daemon.core.tuning import MpcTuning, SolverTuning
from fwid.daemon.core.vehicle_model import Linearisation, State, VehicleModel
from fwid.dbc.enums import SolverStatus

NX, NU = 5, 4
KN = 1000.0   # the QP works in kN
# Entries of A = df/dx and B = df/du that can be non-zero (see vehicle_model.linearise).
_A_MASK = [(k, col) for k in (0, 1, 2) for col in (0, 1, 2)] + [(3, 4)] + [
    (4, col) for col in range(NX)]
_AD_MASK = sorted(set(_A_MASK) | {(k, k) for k in range(NX)})
_B_MASK = [(k, col) for k in (0, 1, 2, 4) for col in range(NU)]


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
    outputs) depend on the wall clock."""
    return dict(verbose=False, warm_starting=True, polishing=False, max_iter=s.max_iter,
                eps_abs=s.eps_abs, eps_rel=s.eps_rel, rho=s.rho,
                check_termination=s.check_termination, adaptive_rho_interval=25)


class ModelPredictiveController:
    def __init__(self, model: VehicleModel, tuning: MpcTuning) -> None:
        self.tuning = tuning
        self.p, self.nc, self.dt = tuning.horizon, tuning.n_control, tuning.step
        self.soft = tuning.ltr_soft_constraint
        self.radius = model.wheel_radius
        m, g, t = model.params.mass, GRAVITY, model.params.track
        # LTR = c_phi phi + c_rate phi_dot + c_ay a_y (eq. 15 + geometric part).
        self.c_phi = 2.0 * model.params.roll_stiffness / (m * g * t)
        self.c_rate = 2.0 * model.params.roll_damping / (m * g * t)
        self.c_ay = 2.0 * model.params.geometric_height / (g * t)
        self._build()

    # -- index helpers -------------------------------------------------------------------------
    def ix(self, j: int) -> int:
        """Column of x_j[0], j = 1..p."""
        return (j - 1) * NX

    def iu(self, j: int) -> int:
        """Column of u_j[0], j = 0..n_c-1."""
        return NX * self.p + NU * j

    def islack(self, j: int) -> int:
        return NX * self.p + NU * self.nc + (j - 1)

    # -- set-up once ---------------------------------------------------------------------------
    def _build(self) -> None:
        p, nc = self.p, self.nc
        n = NX * p + NU * nc + (p if self.soft else 0)
        n_ad, n_b = len(_AD_MASK), len(_B_MASK)
        # theta: the values the A matrix entries are drawn from, refreshed each tick.
        self.theta_ad = slice(2, 2 + n_ad)
        self.theta_b = slice(2 + n_ad, 2 + n_ad + n_b)
        self.theta_ltr = slice(2 + n_ad + n_b, 2 + n_ad + n_b + 4)
        self.theta = np.zeros(2 + n_ad + n_b + 4)
        self.theta[0], self.theta[1] = 1.0, -1.0
        rows, cols, src = [], [], []

        def put(r: int, c: int, s: int) -> None:
            rows.append(r)
            cols.append(c)
            src.append(s)

        row = 0
        for j in range(p):   # dynamics rows for x_{j+1}
            for k in range(NX):
                put(row + k, self.ix(j + 1) + k, 0)
            if j >= 1:
                for idx, (k, c) in enumerate(_AD_MASK):
                    put(row + k, self.ix(j) + c, self.theta_ad.start + idx)
            ju = min(j, nc - 1)
            for idx, (k, c) in enumerate(_B_MASK):
                put(row + k, self.iu(ju) + c, self.theta_b.start + idx)
            row += NX
        self.rows_dyn = slice(0, row)
        self.rows_box = slice(row, row + NU * nc)
        for j in range(nc):
            for k in range(NU):
                put(row, self.iu(j) + k, 0)
                row += 1
        self.rows_inc = slice(row, row + NU * nc)
        for j in range(nc):
            for k in range(NU):
                put(row, self.iu(j) + k, 0)
                if j >= 1:
                    put(row, self.iu(j - 1) + k, 1)
                row += 1
        if self.soft:
            self.rows_ltr_hi = slice(row, row + p)
            self.rows_ltr_lo = slice(row + p, row + 2 * p)
            for side, slack_src in ((0, 1), (1, 0)):
                for j in range(1, p + 1):
                    r = row + side * p + (j - 1)
                    for idx, c in enumerate((0, 2, 3, 4)):   # vx, r, phi, phi_dot
                        put(r, self.ix(j) + c, self.theta_ltr.start + idx)
                    put(r, self.islack(j), slack_src)
            row += 2 * p
            self.rows_slack = slice(row, row + p)
            for j in range(1, p + 1):
                put(row, self.islack(j), 0)
                row += 1
        self.m = row
        order = sp.csc_matrix(
            (np.arange(1, len(src) + 1, dtype=float), (rows, cols)), shape=(self.m, n))
        self.src_csc = np.asarray(src)[order.data.astype(int) - 1]
        self.a_matrix = sp.csc_matrix((np.ones(len(src)), order.indices, order.indptr),
                                      shape=(self.m, n))
        self.p_matrix = self._cost_matrix(n)
        self.q = np.zeros(n)
        self.lower = np.zeros(self.m)
        self.upper = np.zeros(self.m)
        self._preset_bounds()
        self.n = n
        self.loaded: tuple[np.ndarray, ...] = ()
        self.solver = SparseQpSolver(self.p_matrix, self.a_matrix,
                                     **osqp_settings(self.tuning.solver))

    def _preset_bounds(self) -> None:
        """Buffers and the bound/cost entries that do not change from tick to tick."""
        p, nc, t = self.p, self.nc, self.tuning
        # Flat indices of the masked entries in the row-major 5x5 Ad and 5x4 Bd.
        self.ad_flat = np.array([k * NX + c for k, c in _AD_MASK])
        self.b_flat = np.array([k * NU + c for k, c in _B_MASK])
        self.eye = np.eye(NX)
        # Per-row views: dynamics rows (p x NX), box rows (nc x NU), first increment rows.
        self.lo_dyn = self.lower[self.rows_dyn].reshape(p, NX)
        self.up_dyn = self.upper[self.rows_dyn].reshape(p, NX)
        self.lo_box = self.lower[self.rows_box].reshape(nc, NU)
        self.up_box = self.upper[self.rows_box].reshape(nc, NU)
        # Box rows stay reachable from u_prev within the increments: (j + 1) du at u_j.
        # Eq. (26)'s increment: the torque rate the controller sends at (one rate limit for
        # the plan and the commands), as force over one MPC step, kN.
        self.du = t.torque_rate_max * self.dt / self.radius / KN
        self.reach = np.array([[(j + 1) * self.du] for j in range(nc)])
        inc = self.rows_inc.start
        self.lower[inc + NU:self.rows_inc.stop] = -self.du
        self.upper[inc + NU:self.rows_inc.stop] = self.du
        if self.soft:
            self.lower[self.rows_ltr_hi] = -math.inf
            self.upper[self.rows_ltr_lo] = math.inf
            self.lower[self.rows_slack] = 0.0
            self.upper[self.rows_slack] = math.inf
        # Cost vector: vx and yaw-rate entries of x_1..x_p, the input entries (nc x NU).
        self.q_vx = self.q[self.ix(1):self.ix(p + 1):NX]
        self.q_r = self.q[self.ix(1) + 2:self.ix(p + 1):NX]
        self.q_u = self.q[self.iu(0):self.iu(nc)].reshape(nc, NU)
        self.q_vx_scale = -2.0 * t.weight_speed
        self.q_r_scale = -2.0 * t.weight_yaw_rate
        self.q_driver_scale = -2.0 * t.weight_driver_split
        self.q_move_scale = 2.0 * t.weight_move

    def _cost_matrix(self, n: int) -> sp.csc_matrix:
        t = self.tuning
        diag = np.zeros(n)
        for j in range(1, self.p + 1):
            diag[self.ix(j)] = 2.0 * t.weight_speed
            diag[self.ix(j) + 2] = 2.0 * t.weight_yaw_rate
        rows, cols, vals = list(range(n)), list(range(n)), [float(d) for d in diag]
        for j in range(self.nc):
            moves = 2 if j < self.nc - 1 else 1   # increments j and j+1 touch u_j
            for k in range(NU):
                i = self.iu(j) + k
                vals[i] += 2.0 * (t.weight_move * moves + t.weight_driver_split)
                if j >= 1:   # -2 w between u_j and u_{j-1}, upper triangle only
                    rows.append(self.iu(j - 1) + k)
                    cols.append(i)
                    vals.append(-2.0 * t.weight_move)
        if self.soft:
            for j in range(1, self.p + 1):
                vals[self.islack(j)] += 2.0 * t.ltr_slack_weight
        return sp.csc_matrix((vals, (rows, cols)), shape=(n, n))

    # -- per tick ------------------------------------------------------------------------------
    def matrices(self, problem: MpcProblem) -> tuple[np.ndarray, ...]:
        """Fill theta, q, l, u for ``problem``; returns (Ax values, q, l, u) (arrays are views
        of this object's buffers). Only the entries that change per tick are written."""
        dt = self.dt
        lin = problem.linearisation
        a, b = lin.a, lin.b
        ad = self.eye + dt * np.array(a)            # Ad = I + A dT
        th = self.theta
        th[self.theta_ad] = -ad.flat[self.ad_flat]
        th[self.theta_b] = (-dt * KN) * np.array(b).flat[self.b_flat]   # -Bd (u in kN)
        x0, u0 = problem.state, problem.u_operating
        vx0, r0 = x0[0], x0[2]
        th[self.theta_ltr] = (self.c_ay * r0, self.c_ay * vx0, self.c_phi, self.c_rate)
        # e = dT (f0 - A x0 - B u0); the first step also carries Ad x0.
        e = [dt * (f0 - sum(map(mul, a_row, x0)) - sum(map(mul, b_row, u0)))
             for f0, a_row, b_row in zip(lin.xdot, a, b, strict=True)]
        first = [sum(map(mul, ad_row, x0)) + e_k
                 for ad_row, e_k in zip(ad.tolist(), e, strict=True)]
        self.lo_dyn[0] = self.up_dyn[0] = first
        self.lo_dyn[1:] = self.up_dyn[1:] = e
        lo, up, du = self.lower, self.upper, self.du
        u_prev = np.array(problem.u_previous) / KN
        np.minimum(np.array(problem.u_min) / KN, u_prev + self.reach, out=self.lo_box)
        np.maximum(np.array(problem.u_max) / KN, u_prev - self.reach, out=self.up_box)
        inc = self.rows_inc.start
        lo[inc:inc + NU] = u_prev - du
        up[inc:inc + NU] = u_prev + du
        if self.soft:
            constant = -self.c_ay * vx0 * r0   # a_y ~ vx r linearised: vx0 r + r0 vx - vx0 r0
            up[self.rows_ltr_hi] = problem.ltr_max - constant
            lo[self.rows_ltr_lo] = -problem.ltr_max - constant
        self.q_vx[:] = self.q_vx_scale * np.array(problem.speed_refs)
        self.q_r[:] = self.q_r_scale * problem.yaw_rate_ref
        self.q_u[:] = self.q_driver_scale * np.array(problem.u_driver) / KN
        self.q_u[0] -= self.q_move_scale * u_prev
        return th[self.src_csc], self.q, lo, up

    def load(self, problem: MpcProblem) -> None:
        """Compute this tick's QP values (the linearisation stage)."""
        self.loaded = self.matrices(problem)

    def solve(self) -> MpcSolution:
        """Update OSQP with the loaded values and solve, warm-started from the last solution."""
        ax, q, lo, up = self.loaded
        # (the arrays' own all()/any(): np.all's Python wrapper cost half of these checks)
        if not (np.isfinite(ax).all() and np.isfinite(q).all()
                and not np.isnan(lo).any() and not np.isnan(up).any()):
            return MpcSolution(SolverStatus.NON_FINITE, 0, (), math.nan, ())
        self.solver.update(ax, q, lo, up)
        osqp_status, iterations, z = self.solver.solve()
        status = _OSQP_STATUS.get(osqp_status, SolverStatus.ERROR)
        if status not in (SolverStatus.SOLVED, SolverStatus.SOLVED_INACCURATE):
            return MpcSolution(status, iterations, (), math.nan, ())
        if z is None or not np.isfinite(z).all():
            return MpcSolution(SolverStatus.NON_FINITE, iterations, (), math.nan, ())
        # x_1..x_p then u_0..u_{n_c-1}, contiguous (ix, iu); numpy's elementwise products and
        # sums are the same IEEE operations, in the same order, as the scalar expressions.
        plan = tuple(map(tuple, (z[self.iu(0):self.iu(self.nc)].reshape(self.nc, NU)
                                 * KN).tolist()))
        states = z[:NX * self.p].reshape(self.p, NX)
        vx, r, phi, rate = states[:, 0], states[:, 2], states[:, 3], states[:, 4]
        ltr = self.c_phi * phi + self.c_rate * rate + self.c_ay * vx * r
        ltr_peak = float(np.abs(ltr).max())
        vxs = vx.tolist()
        return MpcSolution(status, iterations, plan, ltr_peak, tuple(vxs))

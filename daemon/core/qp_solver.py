"""OSQP set up once through its Python interface and then called per tick through the
extension's solver object, the one that interface itself wraps.

Per call the interface clips the bounds to +-OSQP_INFTY (looking the constant up through
importlib twice), files every array in a derivative cache and copies the solver's whole info
record into a fresh namespace: about 50 us of a 0.23 ms update and solve on the `python`
machine kind (`bench/bench_controller.py`). Here the bounds are clipped in place, and only
the status, the iteration count and the primal vector are read. The solver is the same C
object with the same data, so the iterates are bit for bit the interface's
(`tests/daemon/core/test_qp_solver.py` holds them to it along a recorded run).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp


class SparseQpSolver:
    """min 1/2 z'Pz + q'z subject to l <= Az <= u, warm-started from call to call; P (upper
    triangle) and A keep their sparsity pattern, their values and q, l, u change."""

    def __init__(self, p_matrix: sp.csc_matrix, a_matrix: sp.csc_matrix,
                 **settings: Any) -> None:
        m, n = a_matrix.shape
        interface = osqp.OSQP()
        interface.setup(p_matrix, np.zeros(n), a_matrix, -np.ones(m), np.ones(m), **settings)
        self._solver = interface._solver   # the extension's OSQPSolver (pybind11)
        self._infinity = float(interface.constant("OSQP_INFTY"))

    def update(self, px: np.ndarray, ax: np.ndarray, q: np.ndarray, lower: np.ndarray,
               upper: np.ndarray) -> None:
        """New values of P and A (each in its CSC order), q and the bounds; ``lower`` and
        ``upper`` are clipped to +-OSQP_INFTY in place, as the interface clips copies of
        them."""
        np.maximum(lower, -self._infinity, out=lower)
        np.minimum(upper, self._infinity, out=upper)
        self._solver.update_data_vec(q=q, l=lower, u=upper)
        self._solver.update_data_mat(P_x=px, P_i=None, A_x=ax, A_i=None)

    def solve(self) -> tuple[osqp.SolverStatus, int, np.ndarray]:
        """(OSQP's status, iterations, primal vector z: the solver's own buffer, read it
        before the next solve)."""
        self._solver.solve()
        info = self._solver.info
        return info.status_val, info.iter, self._solver.solution.x

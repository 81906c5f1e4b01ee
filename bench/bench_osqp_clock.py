"""Benchmark (not a test): what an OSQP iteration and a clock read cost here.

OSQP as PyPI builds it reads the clock in every ADMM iteration (README "OSQP's clock in
user-mode Linux"); where a clock read is a system call (the UML guest) that read is most of the
iteration. A 20-variable box QP, the size of the MPC's condensed QP, is solved for exactly N
iterations (``max_iter`` N, ``check_termination`` 0, cold start), 50 times each: the median per
solve and per iteration, beside the median cost of one ``time.monotonic()`` and whether this
OSQP build times its solves (``daemon/solver_clock.py``, the daemon's start-up check).

    .venv/bin/python bench/bench_osqp_clock.py                        # the host
    scripts/with-vcan -- .venv/bin/python bench/bench_osqp_clock.py   # inside the rig's guest
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import osqp
import scipy.sparse as sp

from fwid.daemon.solver_clock import clock_read_cost, osqp_times_its_iterations

VARIABLES = 20
SOLVES = 50


def box_qp() -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix, np.ndarray, np.ndarray]:
    """A seeded strictly convex QP whose boxes bind (P upper triangle, q, A = I, l, u)."""
    rng = np.random.default_rng(1)
    m = rng.standard_normal((VARIABLES, VARIABLES))
    p = sp.csc_matrix(np.triu(m @ m.T + VARIABLES * np.eye(VARIABLES)))
    bound = 0.1 * np.ones(VARIABLES)
    return p, rng.standard_normal(VARIABLES), sp.identity(VARIABLES, format="csc"), -bound, bound


def per_solve(iterations: int) -> tuple[float, int]:
    """(median seconds per solve, iterations run) for ``iterations`` ADMM iterations."""
    solver = osqp.OSQP()
    solver.setup(*box_qp(), verbose=False, max_iter=iterations, check_termination=0,
                 warm_starting=False, polishing=False, adaptive_rho=False, scaling=0,
                 eps_abs=1e-12, eps_rel=1e-12)
    times = []
    for _ in range(SOLVES):
        start = time.perf_counter()
        result = solver.solve(raise_error=False)
        times.append(time.perf_counter() - start)
    return statistics.median(times), result.info.iter


def main() -> int:
    print(f"OSQP {osqp.__version__}, times its solves (reads the clock every iteration): "
          f"{osqp_times_its_iterations()}; time.monotonic() {1e6 * clock_read_cost():.2f} us "
          "a read (least of 5 batches of 200)")
    for iterations in (10, 100, 1000):
        solve, ran = per_solve(iterations)
        print(f"  {VARIABLES}-variable box QP, {ran:4d} iterations: {1e6 * solve:8.1f} us a "
              f"solve, {1e6 * solve / ran:6.2f} us an iteration (median of {SOLVES})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

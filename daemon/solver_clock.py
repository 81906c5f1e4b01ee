"""Whether OSQP's timing costs the loop here.

OSQP as PyPI builds it (``OSQP_ENABLE_PROFILING``: it fills ``info.solve_time``) reads the
clock in every ADMM iteration, for its time limit, whether a limit is set or not. With a vDSO
clock a read costs tens of nanoseconds; where it is a system call it costs the whole iteration
and more (the HIL rig's user-mode Linux guest: 17.6 us a read, 19.4 us an iteration against
0.52 us with the timers built out; README "OSQP's clock in user-mode Linux"). The daemon
measures both at start and says so in one line.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
import osqp
import scipy.sparse as sp

SLOW_CLOCK_READ = 2e-6      # s: a vDSO read is below 0.1 us, a system call's above 10 us
TYPICAL_ITERATIONS = 20     # OSQP's median in the controlled fishhook (bench_controller.py)


def clock_read_cost(clock: Callable[[], float] = time.monotonic, reads: int = 200,
                    batches: int = 5) -> float:
    """Seconds per read of ``clock``: the least of ``batches`` batches of ``reads``."""
    best = math.inf
    for _ in range(batches):
        start = clock()
        for _ in range(reads):
            clock()
        best = min(best, (clock() - start) / (reads + 1))
    return best


def osqp_times_its_iterations() -> bool:
    """Whether this OSQP build times its solves (and so reads the clock every iteration)."""
    solver = osqp.OSQP()
    one = sp.csc_matrix(np.ones((1, 1)))
    solver.setup(one, np.zeros(1), one, -np.ones(1), np.ones(1), verbose=False)
    return solver.solve(raise_error=False).info.solve_time > 0.0


def clock_warning(read_cost: float, osqp_timed: bool) -> str | None:
    """The start-up line for an OSQP that reads a slow clock every iteration, else None."""
    if not osqp_timed or read_cost <= SLOW_CLOCK_READ:
        return None
    return (f"OSQP reads the clock in every iteration and a clock read costs "
            f"{1e6 * read_cost:.1f} us here (no vDSO clock?): about "
            f"{1e3 * TYPICAL_ITERATIONS * read_cost:.2f} ms of the tick at "
            f"{TYPICAL_ITERATIONS} iterations; an OSQP built without its timers "
            "(OSQP_ENABLE_PROFILING=OFF) does not (README: OSQP's clock in user-mode Linux)")

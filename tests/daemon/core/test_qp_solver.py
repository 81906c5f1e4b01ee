"""The MPC's direct OSQP calls against OSQP's own Python interface: the same QPs, one after the
other (warm-started along the sequence, as in the loop), must give the same status, the same
iteration count and the same primal vector, bit for bit."""

from __future__ import annotations

import dataclasses
import math
import random

import numpy as np
import osqp
import pytest

from fwid.daemon.core.mpc import ModelPredictiveController, MpcProblem, osqp_settings
from fwid.daemon.core.qp_solver import SparseQpSolver
from fwid.daemon.core.vehicle_model import VehicleModel


def problems(model: VehicleModel, p: int, count: int):
    """A drive through varied states and force limits (seeded)."""
    rng = random.Random(7)
    for _ in range(count):
        x0 = (rng.uniform(10.0, 30.0), rng.uniform(-1.0, 1.0), rng.uniform(-0.6, 0.6),
              rng.uniform(-0.08, 0.08), rng.uniform(-0.3, 0.3))
        u0 = tuple(rng.uniform(-800.0, 800.0) for _ in range(4))
        delta = rng.uniform(-0.1, 0.1)
        fz = model.wheel_loads(x0[3], x0[4], x0[0] * x0[2], 0.0)
        limit = rng.uniform(500.0, 4000.0)
        yield MpcProblem(
            state=x0, linearisation=model.linearise(x0, u0, delta, fz, 1.0), u_operating=u0,
            u_previous=u0, u_driver=(0.0,) * 4,
            speed_refs=tuple(x0[0] - 0.05 * j for j in range(p)),
            yaw_rate_ref=rng.uniform(-0.5, 0.5), u_min=(-limit,) * 4, u_max=(limit,) * 4,
            ltr_max=0.75, torque_rate=rng.uniform(1e3, 1e4))


@pytest.mark.parametrize("soft", [False, True])   # the soft LTR rows carry infinite bounds
def test_direct_calls_give_the_interfaces_iterates_bit_for_bit(vehicle, tuning, soft):
    mt = dataclasses.replace(tuning.mpc, ltr_soft_constraint=soft)
    model = VehicleModel(vehicle)
    mpc = ModelPredictiveController(model, mt)
    reference = osqp.OSQP()
    reference.setup(mpc.p_setup, np.zeros(mpc.n), mpc.a_setup, -np.ones(mpc.m),
                    np.ones(mpc.m), **osqp_settings(mt.solver))
    infinite_bounds = 0
    for problem in problems(model, mpc.p, 40):
        px, ax, q, lo, up = (a.copy() for a in mpc.matrices(problem))
        infinite_bounds += int(np.isinf(lo).sum() + np.isinf(up).sum())
        reference.update(q=q, l=lo, u=up, Px=px, Ax=ax)
        expected = reference.solve(raise_error=False)
        mpc.solver.update(px, ax, q, lo, up)
        status, iterations, z = mpc.solver.solve()
        assert status == expected.info.status_val
        assert iterations == expected.info.iter
        assert np.array_equal(z, expected.x)
    assert (infinite_bounds > 0) == soft   # the clipping was exercised where it exists


def test_bounds_are_clipped_to_osqps_infinity_in_place(vehicle, tuning):
    mpc = ModelPredictiveController(VehicleModel(vehicle), tuning.mpc)
    solver = SparseQpSolver(mpc.p_setup, mpc.a_setup, verbose=False)
    lower, upper = np.full(mpc.m, -math.inf), np.full(mpc.m, math.inf)
    lower[0], upper[0] = -2.0, 3.0
    solver.update(mpc.p_setup.data.copy(), mpc.a_setup.data.copy(), np.zeros(mpc.n), lower,
                  upper)
    infinity = osqp.OSQP().constant("OSQP_INFTY")
    assert lower[0] == -2.0 and upper[0] == 3.0
    assert np.all(lower[1:] == -infinity) and np.all(upper[1:] == infinity)

"""The plant's compiled body step (``kernel: compiled`` in config/plant.yaml) against its own
Python source, bit for bit: on random states across the envelope (lifted wheels, standstill
damping, tyres past their peak), and over a whole closed-loop run; and the fallback to the
source where Numba cannot compile."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fwid.config import kernels
from fwid.config.kernels import Kernel
from fwid.offline.lockstep import Configs, RunSpec, run_lockstep
from fwid.plant_emulator import body as body_module
from fwid.plant_emulator.body import Body
from fwid.plant_emulator.suspension import LOAD, WHEEL_Z


def with_kernel(settings, kernel: Kernel):
    return dataclasses.replace(settings, kernel=kernel)


def random_state(body: Body, rng: np.random.Generator) -> None:
    """Slow (inside the low-speed damping) to fast, straight to sliding, a wheel in the air."""
    body.motion[:6] = (rng.uniform(-50, 50), rng.uniform(-50, 50), rng.uniform(-3, 3),
                       rng.choice([rng.uniform(0.0, 1.0), rng.uniform(-1.0, 40.0)]),
                       rng.uniform(-4, 4), rng.uniform(-1.5, 1.5))
    body.omega = rng.uniform(-5.0, 130.0, 4)
    body.kappa = rng.uniform(-0.4, 0.4, 4)
    body.tan_alpha = rng.uniform(-0.5, 0.5, 4)
    s = body.suspension
    s.sprung[:] = rng.uniform(-0.2, 0.2, 8)
    # A wheel above its static tyre deflection is off the ground.
    s.corners[WHEEL_Z] = rng.uniform(-0.02, 0.03, 4)
    s.corners[1:3] = rng.uniform(-0.5, 0.5, (2, 4))
    s.corners[LOAD] = rng.uniform(0.0, 9000.0, 4)


def test_the_compiled_body_step_is_the_python_step_bit_for_bit(vehicle, settings):
    reference = Body(vehicle, with_kernel(settings, Kernel.PYTHON))
    compiled = Body(vehicle, with_kernel(settings, Kernel.COMPILED))
    assert compiled.kernel is Kernel.COMPILED, compiled.kernel_unavailable
    assert reference.kernel is Kernel.PYTHON
    rng = np.random.default_rng(11)
    lifted = damped = 0
    for _ in range(400):
        random_state(reference, rng)
        for name in ("motion", "wheels"):
            getattr(compiled, name)[:] = getattr(reference, name)
        compiled.suspension.sprung[:] = reference.suspension.sprung
        compiled.suspension.corners[:] = reference.suspension.corners
        steer, torques = float(rng.uniform(-0.4, 0.4)), list(rng.uniform(-1500, 1500, 4))
        reference.step(0.001, steer, torques)
        compiled.step(0.001, steer, torques)
        for name in ("motion", "wheels"):
            assert np.array_equal(getattr(compiled, name), getattr(reference, name)), name
        assert np.array_equal(compiled.suspension.sprung, reference.suspension.sprung)
        assert np.array_equal(compiled.suspension.corners, reference.suspension.corners)
        lifted += bool(min(reference.loads) == 0.0)
        damped += bool(abs(reference.vx) < 1.0)
    assert lifted > 50 and damped > 50   # both branches are exercised


def test_a_closed_loop_run_is_the_same_on_either_kernel():
    """The whole run: the plant's truth at every 1 ms step and every frame on the bus."""
    configs = Configs.load()
    runs = {}
    for kernel in (Kernel.PYTHON, Kernel.COMPILED):
        plant = with_kernel(configs.plant, kernel)
        runs[kernel] = run_lockstep(RunSpec("fishhook", "active", 65.0),
                                    dataclasses.replace(configs, plant=plant))
    python, compiled = runs[Kernel.PYTHON], runs[Kernel.COMPILED]
    for column in ("yaw_rate", "x", "y"):
        assert np.array_equal(getattr(python.truth, column), getattr(compiled.truth, column))
    assert [(f.timestamp, f.arbitration_id, f.data) for f in python.frames] == \
        [(f.timestamp, f.arbitration_id, f.data) for f in compiled.frames]
    assert python.plant_summary == compiled.plant_summary
    assert python.plant_summary["max_abs_ltr"] > 0.6   # a run into rollover prevention


def test_a_body_whose_step_cannot_compile_runs_the_source_and_says_why(vehicle, settings,
                                                                        monkeypatch):
    def absent(fn):
        raise ImportError("No module named 'numba'")

    monkeypatch.setattr(kernels, "_compile", absent)
    monkeypatch.setattr(kernels, "_COMPILED", {})
    monkeypatch.setattr(kernels, "_FAILED", {})
    body = Body(vehicle, with_kernel(settings, Kernel.COMPILED))
    assert body.kernel is Kernel.PYTHON and body._step is body_module.step
    assert body.kernel_unavailable == "ImportError: No module named 'numba'"


@pytest.mark.parametrize("kernel", [Kernel.PYTHON, Kernel.COMPILED])
def test_the_default_plant_compiles_its_step(kernel, settings):
    """config/plant.yaml asks for the compiled step; either kernel can be asked for."""
    assert settings.kernel is Kernel.COMPILED
    assert with_kernel(settings, kernel).kernel is kernel

"""The compiled kernels (the LTR rollout, the linearisation, the condensed QP's values, the
wheels' reference speeds) against
their own Python source (the reference path), bit for bit: on random states across the
envelope, and tick by tick in a controlled fishhook."""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest

from fwid.config import kernels
from fwid.config.kernels import Kernel
from fwid.daemon.core.controller import StabilityController
from fwid.daemon.core.estimation.velocity import LongitudinalVelocityEstimator
from fwid.daemon.core.ltr_prediction import LtrPredictor, rollout
from fwid.daemon.core.mpc import ModelPredictiveController, MpcProblem
from fwid.daemon.core.vehicle_model import VehicleModel, linearisation


def with_kernel(tuning, kernel: Kernel):
    return dataclasses.replace(tuning, kernel=kernel)


def random_cases(rng: np.random.Generator, n: int):
    """Rollout arguments over the envelope: slow to fast, straight to lifting, braking to
    driving past the tyres' peak, ice to dry, steering at rest to ramps at the rate limit."""
    for _ in range(n):
        state = (float(rng.uniform(0.5, 45.0)), float(rng.uniform(-3.0, 3.0)),
                 float(rng.uniform(-1.2, 1.2)), float(rng.uniform(-0.15, 0.15)),
                 float(rng.uniform(-0.8, 0.8)))
        c0, c1, c2 = (float(rng.uniform(-5.0, 5.0)), float(rng.uniform(-17.0, 17.0)),
                      float(rng.uniform(-60.0, 60.0)))
        hold = float(rng.uniform(0.0, 0.4))
        forces = tuple(float(f) for f in rng.uniform(-9000.0, 9000.0, 4))
        yield (int(rng.integers(1, 60)), float(rng.choice([0.005, 0.02, 0.05])), 16.0, state,
               c0, c1, c2, hold, math.radians(540.0), forces, float(rng.uniform(0.15, 1.2)),
               float(rng.uniform(-12.0, 12.0)), float(rng.uniform(-9.0, 6.0)))


def test_the_compiled_rollout_is_the_python_rollout_bit_for_bit(vehicle, tuning):
    model = VehicleModel(vehicle)
    predictor = LtrPredictor(model, tuning.prediction, 16.0, Kernel.COMPILED)
    assert predictor.kernel is Kernel.COMPILED, predictor.kernel_unavailable
    compiled = predictor.rollout
    rng = np.random.default_rng(13)
    lifted = 0
    for args in random_cases(rng, 400):
        expected = rollout(model.params, model.tyre.params, *args)
        got = compiled(model.params, model.tyre.params, *args)
        assert got == expected, args
        lifted += abs(expected[3]) > 1.0
    assert lifted > 10   # the cases reach two-wheel lift (a wheel at the lifted-load floor)


def random_operating_point(rng: np.random.Generator, max_force: float):
    """(state, wheel forces, wheel loads) over the envelope: slow to fast, straight to
    lifting (a wheel's load negative), forces past the tyres' peak."""
    x = (float(rng.uniform(1.0, 45.0)), float(rng.uniform(-3.0, 3.0)),
         float(rng.uniform(-1.2, 1.2)), float(rng.uniform(-0.15, 0.15)),
         float(rng.uniform(-0.8, 0.8)))
    u = tuple(float(f) for f in rng.uniform(-max_force, max_force, 4))
    fz = tuple(float(f) for f in rng.uniform(-500.0, 12000.0, 4))
    return x, u, fz


def test_the_compiled_linearisation_is_the_python_one_bit_for_bit(vehicle):
    """Eq. (23)'s Jacobians and everything else ``linearise`` returns, over states, loads
    (a lifted wheel among them), forces past the tyres' peak and road frictions."""
    reference, compiled = VehicleModel(vehicle), VehicleModel(vehicle, Kernel.COMPILED)
    assert compiled.kernel_unavailable is None, compiled.kernel_unavailable
    assert compiled._linearisation is not linearisation
    rng = np.random.default_rng(7)
    for _ in range(400):
        x, u, fz = random_operating_point(rng, 9000.0)
        args = (x, u, float(rng.uniform(-0.5, 0.5)), fz, float(rng.uniform(0.15, 1.2)))
        assert compiled.linearise(*args) == reference.linearise(*args), args


def test_the_compiled_wheel_reference_speeds_are_the_python_ones_bit_for_bit(vehicle, tuning):
    """The velocity estimator's slip-compensated wheel speeds, over lifted wheels, forces past
    the tyres' peak, steering and yaw."""
    model = VehicleModel(vehicle)
    reference = LongitudinalVelocityEstimator(vehicle, model.tyre, tuning.estimation)
    compiled = LongitudinalVelocityEstimator(vehicle, model.tyre, tuning.estimation,
                                             Kernel.COMPILED)
    assert compiled.kernel_unavailable is None, compiled.kernel_unavailable
    rng = np.random.default_rng(5)
    for _ in range(400):
        x, fx, fz = random_operating_point(rng, 9000.0)
        speeds = tuple(float(w) for w in rng.uniform(0.0, 150.0, 4))
        args = (speeds, fx, fz, float(rng.uniform(0.15, 1.2)), float(rng.uniform(-0.5, 0.5)),
                x[1], x[2])
        assert compiled.wheel_reference_speeds(*args) == reference.wheel_reference_speeds(
            *args), args


@pytest.mark.parametrize("horizon, n_control, soft", [(15, 5, False), (15, 5, True),
                                                     (1, 1, False), (8, 8, False),
                                                     (33, 4, True)])
def test_the_compiled_qp_values_are_the_python_ones_bit_for_bit(vehicle, tuning, horizon,
                                                                 n_control, soft):
    """P, q, the bounds, the LTR rows and the predicted states of the condensed QP, over
    linearisations across the envelope and horizons from one step to past a power of two."""
    mt = dataclasses.replace(tuning.mpc, horizon=horizon, n_control=n_control,
                             ltr_soft_constraint=soft)
    model = VehicleModel(vehicle)
    reference = ModelPredictiveController(model, mt)
    compiled = ModelPredictiveController(model, mt, Kernel.COMPILED)
    assert compiled.kernel_unavailable is None, compiled.kernel_unavailable
    assert reference.condensed_values is not compiled.condensed_values
    rng = np.random.default_rng(horizon)
    for _ in range(60):
        x, u0, fz = random_operating_point(rng, 6000.0)
        lin = model.linearise(x, u0, float(rng.uniform(-0.5, 0.5)), fz, 1.0)
        limit = float(rng.uniform(300.0, 6000.0))
        problem = MpcProblem(
            state=x, linearisation=lin, u_operating=u0,
            u_previous=tuple(float(f) for f in rng.uniform(-6000.0, 6000.0, 4)),
            u_driver=tuple(float(f) for f in rng.uniform(-3000.0, 3000.0, 4)),
            speed_refs=tuple(float(v) for v in x[0] + rng.uniform(-3.0, 1.0, horizon)),
            yaw_rate_ref=float(rng.uniform(-1.0, 1.0)), u_min=(-limit,) * 4,
            u_max=(limit,) * 4, ltr_max=0.75, torque_rate=float(rng.uniform(1e3, 1e4)))
        for mpc in (reference, compiled):
            mpc.load(problem)
        for got, expected in zip(compiled.loaded, reference.loaded, strict=True):
            np.testing.assert_array_equal(got, expected)
        np.testing.assert_array_equal(compiled.sensitivity, reference.sensitivity)


def test_a_controller_on_the_compiled_kernel_sends_what_the_python_one_sends(plant_run,
                                                                           vehicle, tuning):
    """A 65 km/h fishhook through the countersteer, the plant driven by the Python kernel's
    controller; a compiled-kernel controller given the same measurements sends the same
    torques and reports the same predicted LTR on every tick."""
    reference = StabilityController(vehicle, with_kernel(tuning, Kernel.PYTHON))
    steps = plant_run("fishhook", reference, duration=3.5, speed_kph=65.0)
    compiled = StabilityController(vehicle, with_kernel(tuning, Kernel.COMPILED))
    assert compiled.kernel is Kernel.COMPILED and compiled.kernel_unavailable is None
    entered = False
    for sample, commands, status in steps:
        got, got_status = compiled.step(sample.measurements)
        assert got.torques == commands.torques
        assert got_status.ltr_predicted == status.ltr_predicted
        entered |= status.ltr_predicted > tuning.supervisor.ltr_enter
    assert entered   # the run reaches rollover prevention, where the prediction decides


def test_the_cache_is_keyed_by_the_sources_and_the_numba_version(monkeypatch, tmp_path):
    monkeypatch.setenv("FWID_KERNEL_CACHE", str(tmp_path))
    here = kernels.cache_directory(rollout, "0.60.0")
    assert here.parent == tmp_path / "fwid-kernels"
    assert kernels.cache_directory(rollout, "0.61.0") != here
    source = inspect.getsource

    def edited(module_name: str):
        def getsource(obj) -> str:
            text = source(obj)
            return text + "# edited\n" if getattr(obj, "__name__", "") == module_name else text
        return getsource

    import fwid.plant_emulator.tyre  # noqa: F401  (its parts registered beside the daemon's)
    monkeypatch.setattr(kernels.inspect, "getsource", edited("fwid.plant_emulator.tyre"))
    assert kernels.cache_directory(rollout, "0.60.0") == here   # another package's module
    monkeypatch.setattr(kernels.inspect, "getsource", edited("fwid.daemon.core.tyre_model"))
    assert kernels.cache_directory(rollout, "0.60.0") != here   # a part's module changed


@pytest.mark.parametrize("variable", ["CACHE_DIRECTORY", "XDG_CACHE_HOME"])
def test_the_cache_root_follows_systemd_then_xdg(monkeypatch, tmp_path, variable):
    monkeypatch.delenv("FWID_KERNEL_CACHE", raising=False)
    monkeypatch.delenv("CACHE_DIRECTORY", raising=False)
    monkeypatch.setenv(variable, f"{tmp_path}:/elsewhere" if variable == "CACHE_DIRECTORY"
                       else str(tmp_path))
    assert kernels.cache_directory(rollout, "0.60.0").parent == tmp_path / "fwid-kernels"


def test_a_kernel_that_cannot_compile_leaves_the_python_source_and_says_why(vehicle, tuning,
                                                                           monkeypatch):
    """No Numba here (its import fails): the predictor runs the Python source, once per
    process the reason is kept, and the prediction is the reference's."""
    def absent(fn):
        raise ImportError("No module named 'numba'")

    monkeypatch.setattr(kernels, "_compile", absent)
    monkeypatch.setattr(kernels, "_COMPILED", {})
    monkeypatch.setattr(kernels, "_FAILED", {})
    model = VehicleModel(vehicle)
    predictor = LtrPredictor(model, tuning.prediction, 16.0, Kernel.COMPILED)
    assert predictor.kernel is Kernel.PYTHON and predictor.rollout is rollout
    assert predictor.kernel_unavailable == "ImportError: No module named 'numba'"
    monkeypatch.setattr(kernels, "_compile", lambda fn: pytest.fail("compiled again"))
    again = LtrPredictor(model, tuning.prediction, 16.0, Kernel.COMPILED)
    assert again.kernel_unavailable == predictor.kernel_unavailable

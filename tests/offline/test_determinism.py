"""A lockstep run is a function of its RunSpec: same spec, same frames, byte for byte."""

from __future__ import annotations

from fwid.offline.lockstep import Configs, RunSpec, run_lockstep


def _frames(spec):
    result = run_lockstep(spec, Configs.load())
    return [(f.timestamp, f.arbitration_id, bytes(f.data)) for f in result.frames]


def test_same_spec_gives_identical_frames():
    spec = RunSpec("fishhook", "active", 65.0, "left", seed=3)
    first, second = _frames(spec), _frames(spec)
    assert len(first) > 5000
    assert first == second


def test_the_seed_changes_the_sensor_noise():
    spec = RunSpec("straight_braking", "passive", 60.0, seed=1)
    other = RunSpec("straight_braking", "passive", 60.0, seed=2)
    assert _frames(spec) != _frames(other)

"""Shared: lockstep runs cached for the session (each costs 1-2 s), the controller tuning."""

from __future__ import annotations

import functools

import pytest

from fwid.daemon.core.tuning import load_tuning
from fwid.offline.lockstep import RunSpec
from fwid.offline.runner import run_one


@functools.cache
def _cached(spec: RunSpec):
    return run_one(spec)


@pytest.fixture(scope="session")
def lockstep():
    """``lockstep(RunSpec)`` -> (RunResult, BusTrace, RunMetrics), each spec run once."""
    return _cached


@pytest.fixture(scope="session")
def tuning():
    return load_tuning()

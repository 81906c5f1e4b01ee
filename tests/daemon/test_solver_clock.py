"""The start-up check of OSQP's per-iteration clock reads (daemon/solver_clock.py)."""

from __future__ import annotations

import itertools

import pytest

from fwid.daemon.solver_clock import clock_read_cost, clock_warning, osqp_times_its_iterations


def test_the_cost_of_a_read_is_the_clocks_own_step():
    """A clock that advances 17 us at every read costs 17 us a read (the UML guest's)."""
    ticks = itertools.count()
    assert clock_read_cost(lambda: 17e-6 * next(ticks)) == pytest.approx(17e-6, rel=1e-9)


def test_the_warning_needs_both_a_timed_osqp_and_a_slow_clock():
    assert clock_warning(0.07e-6, True) is None           # the host: a vDSO clock
    assert clock_warning(17.6e-6, False) is None          # the guest, OSQP without timers
    text = clock_warning(17.6e-6, True)
    assert text is not None and "17.6 us" in text and "0.35 ms" in text


def test_the_projects_osqp_wheel_times_its_iterations():
    """scripts/bootstrap installs PyPI's OSQP, built with its timers (README: "OSQP's clock in
    user-mode Linux"); the daemon's check reads that from the build itself."""
    assert osqp_times_its_iterations()

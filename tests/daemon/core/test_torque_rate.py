"""The torque rate schedule (daemon/core/torque_rate.py), tick by tick against hand-computed
rates."""

from __future__ import annotations

import dataclasses
import math

import pytest

from fwid.daemon.core.supervisor import ModeSelector
from fwid.daemon.core.torque_rate import torque_rate
from fwid.dbc.enums import ControlMode

NORMAL, STABILITY, ROLLOVER = (ControlMode.NORMAL, ControlMode.LATERAL_STABILITY,
                               ControlMode.ROLLOVER_PREVENTION)
TICK = 0.01   # s


@pytest.mark.parametrize("handwheel_deg_s", [0.0, 50.0, -50.0, 100.0, 200.0, 700.0, -700.0])
def test_the_rate_rises_linearly_with_the_handwheel_rate_to_the_full_rate(
        tuning, handwheel_deg_s):
    t = tuning.mpc
    share = min(1.0, abs(handwheel_deg_s) / t.full_rate_steering_rate_deg)
    expected = t.hold_torque_rate + share * (t.torque_rate_max - t.hold_torque_rate)
    rate = torque_rate(t, 1.0, math.radians(handwheel_deg_s), NORMAL, 0.0, 0.0)
    assert rate == pytest.approx(expected, rel=1e-12)


def test_fifty_deg_per_s_of_handwheel_give_a_quarter_of_the_way_to_the_full_rate(tuning):
    """1000 + (50 / 200) x (10000 - 1000) N m/s, by hand."""
    mpc = dataclasses.replace(tuning.mpc, hold_torque_rate=1000.0, torque_rate_max=10000.0,
                              full_rate_steering_rate_deg=200.0)
    rate = torque_rate(mpc, 1.0, math.radians(50.0), NORMAL, 0.0, 0.0)
    assert rate == pytest.approx(3250.0, rel=1e-12)


def test_an_entry_into_rollover_prevention_gives_the_full_rate_for_the_window_only(tuning):
    t = tuning.mpc
    assert torque_rate(t, 0.0, 0.0, NORMAL, 0.0, 0.0) == t.hold_torque_rate
    window = round(t.full_rate_after_entry / TICK)
    rates = [torque_rate(t, 0.5 + k * TICK, 0.0, ROLLOVER, 0.5, 0.0)
             for k in range(window + 30)]
    assert rates[:window] == [t.torque_rate_max] * window
    assert rates[window:] == [t.hold_torque_rate] * 30   # staying in the mode is no new entry


def test_each_new_entry_the_mode_selector_reports_opens_the_window_again(tuning):
    """The window counts from the supervisor's own entry time (ModeSelector), which a re-entry
    after leaving, and a reset, start afresh."""
    t, sup = tuning.mpc, tuning.supervisor
    modes = ModeSelector(sup)
    rollover, calm = sup.ltr_enter, 0.0

    def rate_at(time: float, ltr: float) -> float:
        mode = modes.update(time, ltr, 0.0, 0.0)
        return torque_rate(t, time, 0.0, mode, modes.entered, 0.0)

    rate_at(0.0, rollover)
    assert rate_at(1.0, rollover) == t.hold_torque_rate
    assert rate_at(1.01, calm) == t.hold_torque_rate   # leaving: slow
    assert rate_at(1.02, rollover) == t.torque_rate_max
    assert rate_at(1.02 + t.full_rate_after_entry - TICK, rollover) == t.torque_rate_max
    modes.reset()   # the daemon's restart: the mode is entered afresh
    rate_at(1.05, calm)
    assert rate_at(1.06, rollover) == t.torque_rate_max


def test_lateral_stability_raises_the_rate_with_the_slip_weight_not_at_entry(tuning):
    """Entering LATERAL_STABILITY at k_beta = 0 changes no reference (eq. 11): no window; the
    rate follows eq. (12)'s weight, the full rate at beta_lim, in that mode only (the other
    modes' references do not use it)."""
    t = tuning.mpc
    assert torque_rate(t, 0.0, 0.0, STABILITY, 0.0, 0.0) == t.hold_torque_rate
    assert torque_rate(t, 0.01, 0.0, STABILITY, 0.0, 0.5) == pytest.approx(
        0.5 * (t.hold_torque_rate + t.torque_rate_max))
    assert torque_rate(t, 0.02, 0.0, STABILITY, 0.0, 1.0) == t.torque_rate_max
    # the larger of the handwheel's and the slip's share, not their sum
    assert torque_rate(t, 0.03, math.radians(0.5 * t.full_rate_steering_rate_deg), STABILITY,
                       0.0, 0.5) == pytest.approx(0.5 * (t.hold_torque_rate + t.torque_rate_max))
    assert torque_rate(t, 0.04, 0.0, NORMAL, 0.0, 1.0) == t.hold_torque_rate
    assert torque_rate(t, 0.05 + t.full_rate_after_entry, 0.0, ROLLOVER, 0.05, 1.0) == (
        t.hold_torque_rate)


def test_a_hold_rate_above_the_full_rate_is_refused(tuning):
    bad = dataclasses.replace(tuning.mpc, hold_torque_rate=tuning.mpc.torque_rate_max + 1.0)
    assert bad.validate() == "hold_torque_rate: must not exceed torque_rate_max"

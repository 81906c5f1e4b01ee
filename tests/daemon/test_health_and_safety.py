"""Degradation state machine and safety limiter, on scripted sequences."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from fwid.daemon.core.measurements import InputValidity
from fwid.daemon.health import HealthMonitor, SystemState
from fwid.daemon.safety import SafetyLimiter

ALL = InputValidity()
HOLD = 0.5


def run(monitor: HealthMonitor, sequence) -> list[SystemState]:
    states = []
    for time, validity, core_fault, bus_up in sequence:
        monitor.update(time, validity, core_fault, bus_up)
        states.append(monitor.state)
    return states


def ticks(start: float, end: float, validity=ALL, core_fault=False, bus_up=True):
    count = round((end - start) / 0.01)
    return [(start + 0.01 * i, validity, core_fault, bus_up) for i in range(count)]


def test_init_needs_every_input_valid_for_the_hold_time():
    m = HealthMonitor(HOLD)
    states = run(m, ticks(0.0, 0.49) + ticks(0.49, 0.52))
    assert states[:49] == [SystemState.INIT] * 49
    assert states[-1] is SystemState.ACTIVE


@pytest.mark.parametrize("group", ["wheel_speeds", "imu", "steering", "driver"])
def test_critical_loss_is_failsafe_and_recovery_waits_for_the_hold(group):
    m = HealthMonitor(HOLD)
    run(m, ticks(0.0, 0.6))
    lost = replace(ALL, **{group: False})
    assert run(m, ticks(0.6, 0.61, lost)) == [SystemState.FAILSAFE]
    states = run(m, ticks(0.61, 1.2))
    assert SystemState.FAILSAFE in states[:49]
    assert states[-1] is SystemState.ACTIVE


@pytest.mark.parametrize("group", ["suspension", "motor_torques"])
def test_non_critical_loss_is_degraded(group):
    m = HealthMonitor(HOLD)
    run(m, ticks(0.0, 0.6))
    assert run(m, ticks(0.6, 0.61, replace(ALL, **{group: False}))) == [SystemState.DEGRADED]
    back = run(m, ticks(0.61, 1.2))
    assert back[0] is SystemState.DEGRADED and back[-1] is SystemState.ACTIVE


def test_bus_down_and_core_fault_are_failsafe():
    m = HealthMonitor(HOLD)
    run(m, ticks(0.0, 0.6))
    assert run(m, ticks(0.6, 0.61, bus_up=False)) == [SystemState.FAILSAFE]
    m = HealthMonitor(HOLD)
    run(m, ticks(0.0, 0.6))
    assert run(m, ticks(0.6, 0.61, core_fault=True)) == [SystemState.FAILSAFE]


def test_each_transition_is_reported_once():
    m = HealthMonitor(HOLD)
    transitions = [m.update(t, v, c, b) for t, v, c, b in ticks(0.0, 1.0)]
    reported = [t for t in transitions if t is not None]
    assert [(t.old, t.new) for t in reported] == [(SystemState.INIT, SystemState.ACTIVE)]


def test_limiter_clips_absolute_and_rate():
    limiter = SafetyLimiter(max_torque=1000.0, max_torque_rate=20000.0)
    out = limiter.limit((5000.0, -5000.0, 100.0, 0.0), dt=0.01)
    assert out == (200.0, -200.0, 100.0, 0.0)           # 200 N m per 10 ms tick
    for _ in range(10):
        out = limiter.limit((5000.0, -5000.0, 100.0, 0.0), dt=0.01)
    assert out == (1000.0, -1000.0, 100.0, 0.0)


def test_limiter_holds_the_last_command_on_non_finite_requests():
    limiter = SafetyLimiter(max_torque=1000.0, max_torque_rate=20000.0)
    limiter.limit((150.0, 150.0, 150.0, 150.0), dt=0.01)
    out = limiter.limit((math.nan, math.inf, -math.inf, 150.0), dt=0.01)
    assert out == (150.0, 150.0, 150.0, 150.0)

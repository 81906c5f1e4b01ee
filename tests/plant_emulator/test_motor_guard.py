"""The motor side's own limits (plant_emulator/motor_guard.py) and the plant endpoint that
puts them between an authenticated command and the motors."""

from __future__ import annotations

import pytest

from fwid.config.keys import published_signers
from fwid.dbc.contract import Contract, FrameEncoder
from fwid.dbc.enums import GuardState
from fwid.plant_emulator.endpoint import PlantEndpoint
from fwid.plant_emulator.motor_guard import MotorGuard
from fwid.plant_emulator.plant import Plant
from fwid.plant_emulator.settings import MotorGuardSettings

SETTINGS = MotorGuardSettings(max_torque=1000.0, max_torque_rate=25_000.0, lockout_failures=3,
                              lockout_window=1.0, lockout_hold=2.0)
ZERO = (0.0, 0.0, 0.0, 0.0)


def guard() -> MotorGuard:
    return MotorGuard(SETTINGS, command_timeout=0.1, command_cycle=0.01)


def test_absolute_limit_and_rate_budget_per_wheel():
    g = guard()
    assert g.limit((100.0, -100.0, 0.0, 0.0), 0.0, ZERO) == (100.0, -100.0, 0.0, 0.0)
    # a held request beyond the peak: clipped to 1000 N m; the first step spends the budget
    # (two cycles' worth, 500 N m), then 250 N m per 10 ms (25,000 N m/s), either sign
    applied = [g.limit((1500.0, -1500.0, 0.0, 30.0), 0.01 * k, ZERO) for k in range(1, 5)]
    assert [a[0] for a in applied] == [600.0, 850.0, 1000.0, 1000.0]
    assert [a[1] for a in applied] == [-600.0, -850.0, -1000.0, -1000.0]
    assert [a[3] for a in applied] == [30.0] * 4                  # within budget: untouched
    assert g.counts.torque_clipped == 4 and g.counts.rate_limited == 2


def test_the_daemons_steps_pass_unclipped_through_delivery_jitter():
    """200 N m per 10 ms tick (twice the daemon's own limit) arriving 2 ms and 18 ms apart."""
    g = guard()
    g.limit(ZERO, 0.0, ZERO)
    now = 0.0
    for k in range(1, 41):
        now += 0.002 if k % 2 else 0.018
        target = 200.0 if k % 2 else 0.0
        assert g.limit((target, -target, target, 0.0), now, ZERO) == (target, -target,
                                                                      target, 0.0)
    assert g.counts.rate_limited == 0


def test_a_sustained_faster_ramp_is_held_to_the_rate():
    g = guard()
    g.limit(ZERO, 0.0, ZERO)
    now, target = 0.0, 0.0
    for _ in range(100):                      # asks 100 N m per 1 ms: 100,000 N m/s
        now += 0.001
        target = min(target + 100.0, 1000.0)
        applied = g.limit((target, 0.0, 0.0, 0.0), now, ZERO)
        assert applied[0] <= 500.0 + 25_000.0 * now + 1e-9       # budget + rate * time
    assert applied[0] == 1000.0


def test_after_a_timeout_the_rate_limit_starts_from_the_actual_torque():
    g = guard()
    g.limit((200.0, 200.0, 200.0, 200.0), 0.0, ZERO)
    actual = (-300.0, 0.0, 0.0, 0.0)                 # the driver-split fallback moved the motors
    assert g.state(0.5, command_timeout=True) is GuardState.TIMEOUT
    # from the actual -300 N m, at most the full budget (500 N m) in one step
    assert g.limit((1000.0, 0.0, 0.0, 0.0), 0.5, actual)[0] == pytest.approx(200.0)
    assert g.counts.timeouts == 1
    assert g.state(0.51, command_timeout=False) is GuardState.NORMAL


def test_repeated_authentication_failures_lock_out_then_recover_after_the_hold():
    g = guard()
    for t in (0.0, 0.3):
        g.authentication_failed(t)
    assert not g.locked_out(0.4)                         # 2 in a second: below the threshold
    g.authentication_failed(0.6)
    assert g.locked_out(0.6) and g.counts.lockouts == 1
    assert g.limit((10.0,) * 4, 0.7, ZERO) is None       # even a genuine command is ignored
    assert g.state(0.7, False) is GuardState.LOCKOUT
    g.authentication_failed(1.5)                         # a failure while locked: hold extends
    assert g.locked_out(3.4) and not g.locked_out(3.5)
    assert g.limit((10.0,) * 4, 3.5, ZERO) == (10.0,) * 4
    assert g.counts.lockouts == 1 and g.counts.auth_failures == 4


def test_failures_spread_wider_than_the_window_never_lock_out():
    g = guard()
    for k in range(20):
        g.authentication_failed(0.6 * k)
    assert g.counts.lockouts == 0


def test_the_endpoint_applies_a_genuine_command_and_ignores_a_forged_one(vehicle, settings):
    plant = Plant(vehicle, settings)
    plant.body.reset(10.0)
    contract = Contract()
    endpoint = PlantEndpoint(plant, contract)
    encoder = FrameEncoder(contract, published_signers())
    values = {"CMD_STATE": 2, **{f"TORQUE_CMD_{w}": 100.0 for w in ("FL", "FR", "RL", "RR")}}
    for _ in range(4):                                    # freshness synchronisation
        endpoint.receive(*encoder.encode("MOTOR_TORQUE_CMD", values), is_fd=True)
        plant.step(0.01)
    assert plant._targets == [100.0] * 4
    frame_id, genuine = encoder.encode("MOTOR_TORQUE_CMD", values)
    forged = bytearray(genuine)
    forged[-2] ^= 0x10
    endpoint.receive(frame_id, bytes(forged), is_fd=True)
    assert endpoint.guard.counts.auth_failures == 1 and plant.rejected["bad_mac"] == 1
    endpoint.receive(frame_id, genuine, is_fd=True)
    assert plant._targets == [100.0] * 4
    signals = endpoint.guard.signals(plant.time, False)
    assert signals["AUTH_FAIL_COUNT"] == 1 and signals["GUARD_STATE"] == GuardState.NORMAL

"""The paper's claims (section 4), measured offline on the plant, passive beside controlled.

Each test prints the passive and the controlled figures (``pytest -s`` shows them), so a
failure carries its numbers. Claims are not loosened here: a failing claim is information.
"""

from __future__ import annotations

import pytest

from fwid.offline.lockstep import RunSpec
from fwid.offline.sweep import SweepSpec, run_sweep
from fwid.offline.table import text_table
from fwid.plant_emulator.settings import Mismatch

FISHHOOK_KPH = 65.0
SINGLE_MISMATCHES = {
    "mass +15%": Mismatch(mass_scale=1.15),
    "CoG +0.1 m": Mismatch(cg_height_offset=0.1),
    "mu -20%": Mismatch(friction_scale=0.8),
    "sensor noise x2": Mismatch(sensor_noise_scale=2.0),
    "motor lag x2": Mismatch(motor_lag_scale=2.0),
}


def _pair(lockstep, manoeuvre, speed, direction, mismatch=None):
    mismatch = mismatch or Mismatch()
    out = {}
    for mode, label in (("passive", "passive"), ("active", "controlled")):
        out[label] = lockstep(RunSpec(manoeuvre, mode, speed, direction, 0, mismatch))[2]
    print(f"\n{manoeuvre} {speed:g} km/h {direction} {mismatch}:\n{text_table(out)}")
    return out


@pytest.mark.parametrize("direction", ["left", "right"])
def test_fishhook_65_controlled_has_no_two_wheel_lift(lockstep, direction):
    runs = _pair(lockstep, "fishhook", FISHHOOK_KPH, direction)
    controlled = runs["controlled"]
    assert controlled.two_wheel_lift_time == 0.0
    assert controlled.verdict == "pass"
    # The comparison is meaningful only if the passive vehicle is in danger at this speed.
    assert runs["passive"].max_true_ltr > controlled.max_true_ltr


@pytest.mark.parametrize("direction", ["left", "right"])
@pytest.mark.parametrize("speed", [FISHHOOK_KPH, 75.0])
def test_fishhook_controlled_keeps_true_ltr_below_ltr_max(lockstep, tuning, speed, direction):
    """At the headline speed and at 75 km/h, the top of issue 13's range for LTR_max (the
    grid holds the speeds between)."""
    ltr_max = tuning.supervisor.ltr_max        # config/controller.yaml supervisor.ltr_max
    controlled = _pair(lockstep, "fishhook", speed, direction)["controlled"]
    print(f"LTR_max (supervisor.ltr_max) = {ltr_max:g}; controlled true max |LTR| = "
          f"{controlled.max_true_ltr:.3f}")
    assert controlled.max_true_ltr < ltr_max


def test_iso3888_2_controlled_completes_at_a_higher_entry_speed(lockstep):
    """Bisection on entry speed, 30..80 km/h to 2 km/h, passive and controlled: the same
    midpoints for both, so 'higher' means at least one bracket higher. Bisection assumes one
    pass -> fail threshold; `fwid-offline sweeps` checks that with a grid."""
    results = {mode: run_sweep(SweepSpec("iso3888_2", "left", 1.0, mode, 30.0, 80.0, 2.0, 0.0))
               for mode in ("passive", "active")}
    for mode, r in results.items():
        print(f"\nISO 3888-2 {mode}: highest pass {r.highest_pass} km/h, first fail "
              f"{r.lowest_fail} km/h; bisection {r.bisection}")
    passive, active = results["passive"].highest_pass, results["active"].highest_pass
    assert passive is not None, "the passive vehicle passes nowhere in 30..80 km/h"
    assert active is not None and active > passive


@pytest.mark.parametrize("direction", ["left", "right"])
@pytest.mark.parametrize("name", list(SINGLE_MISMATCHES))
def test_fishhook_65_wheel_lift_prevented_with_single_mismatch(lockstep, name, direction):
    runs = _pair(lockstep, "fishhook", FISHHOOK_KPH, direction, SINGLE_MISMATCHES[name])
    assert runs["controlled"].two_wheel_lift_time == 0.0, name


HOLD_STEP_LIMIT = 15.0   # N m per tick, issue 13's RMS tick-to-tick change in every hold


@pytest.mark.parametrize("direction", ["left", "right"])
@pytest.mark.parametrize(("manoeuvre", "speed", "factor"), [
    ("fishhook", FISHHOOK_KPH, None), ("fishhook", 75.0, None),
    ("sine_with_dwell", 80.0, 2.5), ("sine_with_dwell", 80.0, 5.0)])
def test_the_torques_move_gently_in_every_handwheel_hold(lockstep, manoeuvre, speed, factor,
                                                         direction):
    """Issue 13: RMS tick-to-tick change of the sent torques at most 15 N m per tick in the
    busiest single hold (offline.metrics.torque_smoothness). At one fixed torque rate the
    65 km/h fishhook's was 30, the sine with dwell's 2.5A 79 and 5A 37-40 N m per tick."""
    metrics = lockstep(RunSpec(manoeuvre, "active", speed, direction, amplitude_factor=factor))[2]
    print(f"\n{manoeuvre} {speed:g} km/h {factor or ''} {direction}: busiest hold "
          f"{metrics.hold_torque_step_rms_worst:.1f}, pooled {metrics.hold_torque_step_rms:.1f}"
          f" N m per tick, above 2 Hz {metrics.hold_torque_rms_above_2hz:.1f} N m")
    assert 0.0 < metrics.hold_torque_step_rms_worst <= HOLD_STEP_LIMIT

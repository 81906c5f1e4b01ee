"""Real time over vcan0 agrees with the offline lockstep run of the same manoeuvre.

The real-time run has two processes, a wall clock, scheduling jitter and the sensor-to-tick
phase of a real bus; the lockstep run has none of these. The key figures must agree within
the stated tolerances, and the verdict must be the same.
"""

from __future__ import annotations

import pytest

from fwid.offline.lockstep import Configs, RunSpec, run_lockstep
from fwid.offline.metrics import compute_metrics
from fwid.offline.trace import BusTrace
from fwid.plant_emulator.manoeuvres import load_manoeuvre
from fwid.rig.demo import run_over_bus

from .conftest import CHANNEL

LTR_TOLERANCE = 0.06          # max |LTR| (true)
SPEED_LOSS_TOLERANCE = 3.0    # km/h


# ISO 3888-2 at 45 km/h: inside the controlled vehicle's passing range. At 55 km/h (cones
# struck in both runners) the speed loss is bimodal in real time (5.0 or 11.4 km/h against
# 4.8 lockstep, seen in two consecutive runs): a mode decision there sits on a knife's edge
# that a tick of timing flips, so agreement is checked where the outcome is not marginal.
@pytest.mark.parametrize(("manoeuvre", "speed_kph"), [("fishhook", 65.0), ("iso3888_2", 45.0)])
def test_real_time_matches_lockstep(rig, tmp_path, manoeuvre, speed_kph):
    configs = Configs.load()
    kind = load_manoeuvre(manoeuvre).spec.kind
    offline = run_lockstep(RunSpec(manoeuvre, "active", speed_kph), configs)
    expected = compute_metrics(BusTrace(offline.frames), offline.plant_summary, configs.vehicle,
                               kind)
    trace, summary, _ = run_over_bus(CHANNEL, tmp_path, manoeuvre, speed_kph, "left", "active")
    measured = compute_metrics(trace, summary, configs.vehicle, kind)
    print(f"\n{manoeuvre} {speed_kph:g} km/h: max LTR {measured.max_true_ltr:.3f} real time vs "
          f"{expected.max_true_ltr:.3f} lockstep; speed loss {measured.speed_loss_kph:.1f} vs "
          f"{expected.speed_loss_kph:.1f} km/h; cones {measured.cones_struck} vs "
          f"{expected.cones_struck}; verdict {measured.verdict} vs {expected.verdict}")
    assert measured.verdict == expected.verdict
    assert measured.max_true_ltr == pytest.approx(expected.max_true_ltr, abs=LTR_TOLERANCE)
    assert measured.speed_loss_kph == pytest.approx(expected.speed_loss_kph,
                                                    abs=SPEED_LOSS_TOLERANCE)
    assert measured.failsafe_time == 0.0

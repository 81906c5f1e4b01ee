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
FISHHOOK_SPEED_LOSS_TOLERANCE = 3.0   # km/h, of about 15 km/h lost
ISO_SPEED_LOSS_TOLERANCE = 1.5        # km/h: issue 13's agreement criterion


# ISO 3888-2 at 45 km/h, inside the controlled vehicle's passing range, and at 52.5 km/h, its
# highest passing speed, where the prediction peaks 0.04 over the rollover entry threshold:
# there real-time runs once lost 2-3 km/h more than lockstep (an extra entry into rollover
# prevention), until the plant sampled each frame at its due time (plant_emulator/node.py) and
# the daemon timed the inputs on their sender's grid (daemon/sender_clock.py). Later a real-time
# run lost 8.5 against 6.9 km/h there: its prediction hovered at ltr_exit for 0.37 s where
# lockstep's crossed it, braking in full all the while, until the speed pull faded out toward
# ltr_exit (controller.yaml supervisor.rollover_speed_release). The benchmark
# (bench/bench_realtime_agreement.py) gives the spread: README, issue 13's real-time bullet.
@pytest.mark.parametrize(("manoeuvre", "speed_kph", "speed_loss_tolerance"),
                         [("fishhook", 65.0, FISHHOOK_SPEED_LOSS_TOLERANCE),
                          ("iso3888_2", 45.0, ISO_SPEED_LOSS_TOLERANCE),
                          ("iso3888_2", 52.5, ISO_SPEED_LOSS_TOLERANCE)])
def test_real_time_matches_lockstep(rig, tmp_path, manoeuvre, speed_kph, speed_loss_tolerance):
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
    # A failure names the rig's own health: a starved host shows as the plant falling behind
    # real time (and the daemon's inputs going stale: FAILSAFE), not as a controller fault.
    rig = (f"the plant fell behind real time {summary['resyncs']} times "
           f"(plant_emulator/node.py MAX_LAG); FAILSAFE for {measured.failsafe_time:.2f} s")
    assert measured.verdict == expected.verdict, rig
    assert measured.max_true_ltr == pytest.approx(expected.max_true_ltr, abs=LTR_TOLERANCE), rig
    assert measured.speed_loss_kph == pytest.approx(expected.speed_loss_kph,
                                                    abs=speed_loss_tolerance), rig
    assert measured.failsafe_time == 0.0, rig

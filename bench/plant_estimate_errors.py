"""Figures (not a test): how well the controller's estimates follow the plant in closed loop.

Runs the controlled (and passive) 65 km/h fishhook both directions in offline lockstep and
compares, at every control tick, the core's estimated wheel loads (eq. 21-22), roll and LTR
with the plant's true values at that instant. Prints RMS and peak errors per wheel. Roll is
compared twice: the estimated roll over the road (suspension and tyres) with the truth frame's
TRUE_ROLL, and the estimated suspension roll (the model's roll state) with the springs' share
of the plant's (what the displacement sensors see). The
lockstep runner is used as it is; two recording subclasses catch the core's status and the
plant's truth as they pass.

    nice -n 15 python bench/plant_estimate_errors.py
"""

from __future__ import annotations

import math

import numpy as np

from fwid.daemon.tick import ControlTick
from fwid.offline import lockstep
from fwid.offline.truth import TruthRecorder

WHEELS = ("FL", "FR", "RL", "RR")
_status: dict[float, tuple] = {}
_truth: dict[float, tuple] = {}


class _RecordingTick(ControlTick):
    def tick(self, now, bus_up=True, shutting_down=False):
        out = super().tick(now, bus_up, shutting_down)
        s = getattr(self, "last_status", None)
        if s is not None:
            _status[round(now, 6)] = (*s.fz, s.roll, s.ltr_now, s.suspension_roll)
        return out


class _RecordingTruth(TruthRecorder):
    def sample(self):
        super().sample()
        body, track = self.plant.body, self.plant.vehicle.body
        travel = body.suspension.travel
        spring_roll = 0.5 * ((travel[1] - travel[0]) / track.track_front
                             + (travel[3] - travel[2]) / track.track_rear)
        _truth[round(self.plant.time, 6)] = (*body.loads, body.body_roll,
                                             body.load_transfer_ratio, body.vx, spring_roll)


def errors(mode: str, direction: str) -> dict[str, tuple[float, float]]:
    _status.clear()
    _truth.clear()
    lockstep.ControlTick = _RecordingTick  # type: ignore[misc]
    lockstep.TruthRecorder = _RecordingTruth  # type: ignore[misc]
    spec = lockstep.RunSpec("fishhook", mode, 65.0, direction)
    lockstep.run_lockstep(spec, lockstep.Configs.load())
    rows = [(_status[t], _truth[t]) for t in sorted(_status) if t in _truth and _truth[t][6] > 5.0]
    est = np.array([r[0] for r in rows])
    true = np.array([r[1] for r in rows])
    out = {}
    for i, w in enumerate(WHEELS):
        e = est[:, i] - true[:, i]
        out[f"Fz {w} N"] = (float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))))
    e = np.degrees(est[:, 4] - true[:, 4])
    out["roll deg"] = (float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))))
    e = np.degrees(est[:, 6] - true[:, 7])
    out["spring roll deg"] = (float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))))
    e = est[:, 5] - true[:, 5]
    out["LTR"] = (float(np.sqrt(np.mean(e * e))), float(np.max(np.abs(e))))
    out["true max |LTR|"] = (float(np.max(np.abs(true[:, 5]))), math.nan)
    return out


def main() -> None:
    for mode in ("active", "passive"):
        for direction in ("left", "right"):
            print(f"\nfishhook 65 km/h {direction}, {mode}: estimate - truth (RMS / peak)")
            for name, (rms, peak) in errors(mode, direction).items():
                print(f"  {name:>15}: {rms:9.4f} / {peak:9.4f}")


if __name__ == "__main__":
    main()

"""The plant's true motion at every integration step (1 ms), read from the plant in lockstep.

What a test rig's reference system logs, at full resolution: unquantised, noise-free and not
clipped (the bus YAW_RATE signal saturates at +/-100 deg/s, which a 270 deg sine with dwell
reaches). FMVSS 126 is scored from it (``offline/fmvss126.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fwid.plant_emulator.plant import Plant


@dataclass(frozen=True)
class TruthTrace:
    time: np.ndarray               # s, the plant's clock (the bus frames carry the same)
    handwheel: np.ndarray          # rad, + left, as the driver/steering robot applies it
    yaw_rate: np.ndarray           # rad/s, + left
    x: np.ndarray                  # m, CoG in the ground frame (x: the initial heading)
    y: np.ndarray                  # m, + left
    amplitude: float = 0.0         # rad, the manoeuvre's handwheel amplitude (0: none)
    reference_angle: float | None = None   # rad, the 0.3 g angle A where the program uses it


class TruthRecorder:
    """``sample()`` after every integration step; ``trace()`` at the end."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        self._rows: list[tuple[float, float, float, float, float]] = []

    def sample(self) -> None:
        plant, body = self.plant, self.plant.body
        self._rows.append((plant.time, plant.driver.steer_wheel_angle, body.yaw_rate,
                           body.x, body.y))

    def trace(self) -> TruthTrace:
        columns = np.asarray(self._rows, dtype=float).reshape(-1, 5).T
        man = self.plant.manoeuvre
        return TruthTrace(*columns, amplitude=man.amplitude if man else 0.0,
                          reference_angle=man.reference_angle if man else None)

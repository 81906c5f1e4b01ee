"""Cone courses (ISO 3888-2, ISO 3888-1): lanes, the driver's reference path, cone strikes.

Course frame: x along the course from the entry gate, y to the left; ``side = -1`` mirrors it.
ISO 3888-2 (REFERENCES.md): sections 12, gap 13.5, 11, gap 12.5, 12 m; widths 1.1b + 0.25,
b + 1, 1.3b + 0.25 (at least 3 m, recalled); the side lane 1 m edge to edge beside lane 1; the
exit lane shares lane 1's outer (right) edge (recalled from the standard's figure). ISO 3888-1:
15 m, gap 30, 25 m offset 3.5 m (centre to centre, recalled), gap 25, 15 m, exit 15 m.
Cones stand on both edges of each section at about 3 m spacing (chosen; the standards give
their own positions). A cone is struck when it lies inside the body's footprint rectangle.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Lane:
    start: float  # m, x of the section's entry
    end: float
    centre: float  # m, y of the centre line
    width: float


class Course:
    """A sequence of lanes; the reference path joins their centre lines by cosine blends."""

    def __init__(self, lanes: list[Lane], exit_length: float, side: float) -> None:
        self.lanes = lanes
        self.side = side
        self.end = lanes[-1].end + exit_length
        self.cones: list[tuple[float, float]] = []
        for lane in lanes:
            count = max(2, round((lane.end - lane.start) / 3.0) + 1)
            for k in range(count):
                x = lane.start + (lane.end - lane.start) * k / (count - 1)
                for edge in (-0.5, 0.5):
                    self.cones.append((x, side * (lane.centre + edge * lane.width)))
        self.struck = [False] * len(self.cones)

    def reference_y(self, x: float) -> float:
        """Centre-line path: lane centres, cosine-blended across the gaps."""
        lanes = self.lanes
        if x <= lanes[0].end:
            return self.side * lanes[0].centre
        for before, after in itertools.pairwise(lanes):
            if x <= after.start:
                share = (x - before.end) / (after.start - before.end)
                blend = 0.5 - 0.5 * math.cos(math.pi * share)
                return self.side * (before.centre + blend * (after.centre - before.centre))
            if x <= after.end:
                return self.side * after.centre
        return self.side * lanes[-1].centre

    def check_cones(
        self, x: float, y: float, yaw: float, front: float, rear: float, half_width: float
    ) -> int:
        """Mark cones inside the footprint (front/rear of the CoG, half width); total struck."""
        cos_y, sin_y = math.cos(yaw), math.sin(yaw)
        for k, (cx, cy) in enumerate(self.cones):
            if self.struck[k] or abs(cx - x) > front + rear:
                continue
            dx, dy = cx - x, cy - y
            along = cos_y * dx + sin_y * dy
            across = -sin_y * dx + cos_y * dy
            if -rear <= along <= front and abs(across) <= half_width:
                self.struck[k] = True
        return sum(self.struck)


def iso3888_2(width: float, side: float) -> Course:
    w1, w2, w3 = 1.1 * width + 0.25, width + 1.0, max(1.3 * width + 0.25, 3.0)
    lanes = [
        Lane(0.0, 12.0, 0.0, w1),
        Lane(25.5, 36.5, 0.5 * w1 + 1.0 + 0.5 * w2, w2),
        Lane(49.0, 61.0, -0.5 * w1 + 0.5 * w3, w3),
    ]
    return Course(lanes, exit_length=10.0, side=side)


def iso3888_1(width: float, side: float) -> Course:
    lanes = [
        Lane(0.0, 15.0, 0.0, 1.1 * width + 0.25),
        Lane(45.0, 70.0, 3.5, 1.2 * width + 0.25),
        Lane(95.0, 110.0, 0.0, 1.3 * width + 0.25),
    ]
    return Course(lanes, exit_length=15.0, side=side)


COURSES = {"iso3888_2": iso3888_2, "iso3888_1": iso3888_1}

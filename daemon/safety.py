"""The safety limiter: after the MPC and independent of it, on every command sent.

In the spirit of the panda safety layer: an absolute torque limit and a torque-rate limit per
wheel, enforced against the last command actually sent.
"""

from __future__ import annotations

import math

from fwid.daemon.core.measurements import Quad


class SafetyLimiter:
    def __init__(self, max_torque: float, max_torque_rate: float) -> None:
        self.max_torque = max_torque
        self.max_torque_rate = max_torque_rate
        self.last: Quad = (0.0, 0.0, 0.0, 0.0)
        self.limited_count = 0   # commands clipped; CTRL_DIAG.TORQUE_LIMITED shows new ones

    def limit(self, requested: Quad, dt: float) -> Quad:
        """Clip ``requested`` to the absolute and rate limits; a non-finite request holds the
        last command for that wheel."""
        max_step = self.max_torque_rate * dt
        out = []
        for want, last in zip(requested, self.last, strict=True):
            target = want if math.isfinite(want) else last
            target = min(max(target, -self.max_torque), self.max_torque)
            target = min(max(target, last - max_step), last + max_step)
            out.append(target)
        result = (out[0], out[1], out[2], out[3])
        if result != tuple(requested):
            self.limited_count += 1
        self.last = result
        return result

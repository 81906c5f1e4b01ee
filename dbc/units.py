"""Conversion between the DBC's engineering units and SI, applied once at the bus edge."""

from __future__ import annotations

import math

# DBC unit -> factor that turns a DBC value into SI (SI = DBC * factor).
_TO_SI = {
    "deg": math.pi / 180.0,
    "deg/s": math.pi / 180.0,
    "mm": 1e-3,
    "%": 1e-2,
    "km/h": 1.0 / 3.6,
    "ms": 1e-3,
}


def si_factor(unit: str | None) -> float:
    """Factor from a DBC unit to SI; 1 for units that already are SI (m/s, Nm, rad/s, ...)."""
    return _TO_SI.get(unit or "", 1.0)

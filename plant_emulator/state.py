"""Named views of the plant's state arrays.

The body, its tyres and its suspension keep their state in small float64 arrays, so that one
compiled step (``fwid.config.kernels``) can advance them in place; these descriptors let the
rest of the plant read and write that state by name, as attributes.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class Scalar:
    """``obj.<array>[index]`` as a float attribute."""

    def __init__(self, array: str, index: int) -> None:
        self.array, self.index = array, index

    def __get__(self, obj: Any, owner: type | None = None) -> float:
        return float(getattr(obj, self.array)[self.index])

    def __set__(self, obj: Any, value: float) -> None:
        getattr(obj, self.array)[self.index] = value


class Row:
    """``obj.<array>[index]``, one value per wheel (FL FR RL RR), as an array attribute that is
    a view of the state (assigning a sequence writes it in place)."""

    def __init__(self, array: str, index: int) -> None:
        self.array, self.index = array, index

    def __get__(self, obj: Any, owner: type | None = None) -> np.ndarray:
        return getattr(obj, self.array)[self.index]

    def __set__(self, obj: Any, value: Any) -> None:
        getattr(obj, self.array)[self.index] = value

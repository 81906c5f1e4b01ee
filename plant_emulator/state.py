"""Named views of the plant's state arrays and parameter tuples.

The body, its tyres and its suspension keep their state in small float64 arrays, so that one
compiled step (``fwid.config.kernels``) can advance them in place, and their constants in the
parameter tuples that step reads; these descriptors let the rest of the plant read and write
that state, and read those constants, by name, as attributes.
"""

from __future__ import annotations

import operator
from typing import Any, Generic, TypeVar

import numpy as np

T = TypeVar("T")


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


class Param(Generic[T]):
    """``obj.<path>`` (dotted, e.g. ``params.suspension.mass``): a constant of the step's
    parameter tuples as a read-only attribute, so it cannot disagree with what the step uses."""

    def __init__(self, path: str) -> None:
        self.path, self._get = path, operator.attrgetter(path)

    def __get__(self, obj: Any, owner: type | None = None) -> T:
        return self._get(obj)

    def __set__(self, obj: Any, value: Any) -> None:
        raise AttributeError(f"read-only: {self.path} of the step's parameters")

"""Argument checks shared by the tactile modules: fractions and non-negative loads.

Each returns the checked value or raises a :class:`~forcesense.errors.ForcesenseError` that
names the argument and its unit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import GeometryError, InputError

__all__ = ["fraction", "non_negative"]


def fraction(value: float, name: str, *, allow_zero: bool) -> float:
    """Return ``value`` [-] as float after checking 0 < value < 1 (0 allowed if ``allow_zero``).

    Raises:
        GeometryError: not a finite number in that range.
    """
    v = positive(value, name, allow_zero=allow_zero, unit="-")
    if v >= 1.0:
        raise GeometryError(f"{name} [-] must be below 1, got {v}", field=name)
    return v


def non_negative(value: ArrayLike, name: str, unit: str) -> FloatArray:
    """Return ``value`` as a finite float array (a copy), refusing negative entries.

    Args:
        value: the array, any shape.
        name: the argument's name, used in the message.
        unit: its unit, shown in brackets in the message.

    Raises:
        NonFiniteError: NaN or Inf. InputError: a negative entry.
    """
    arr = as_float_array(value, name)
    if arr.size and np.min(arr) < 0:
        raise InputError(
            f"{name} [{unit}] must be non-negative, got minimum {np.min(arr):.6g}", field=name
        )
    return arr

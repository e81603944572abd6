"""Argument checks shared by the F/T sensor modules (bridge, ADC, payload).

Each returns the checked value or raises a :class:`~forcesense.errors.ForcesenseError` that
names the argument.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import GeometryError, ShapeError

__all__ = ["broadcast_with_temperature", "finite_number", "motion_arrays"]


def finite_number(value: float, name: str, unit: str) -> float:
    """Return ``value`` as a finite float.

    Args:
        value: the number to check.
        name: the argument's name, used in the message.
        unit: its unit, shown in brackets in the message.

    Raises:
        GeometryError: ``value`` is not a number, or not finite.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GeometryError(
            f"{name} [{unit}] must be a number, got {value!r}", field=name
        ) from None
    if not np.isfinite(v):
        raise GeometryError(f"{name} [{unit}] must be finite, got {v}", field=name)
    return v


def broadcast_with_temperature(
    value: ArrayLike, name: str, delta_temperature: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """Return ``value`` and ``delta_temperature`` [K] as float arrays broadcast to one shape.

    Raises:
        ShapeError: the two shapes do not broadcast.
        NonFiniteError: NaN or Inf in either.
    """
    arr = as_float_array(value, name)
    dt = as_float_array(delta_temperature, "delta_temperature")
    try:
        shape = np.broadcast_shapes(arr.shape, dt.shape)
    except ValueError:
        raise ShapeError(
            f"delta_temperature has shape {dt.shape}, which does not broadcast with {name}'s "
            f"shape {arr.shape}; give a scalar or an array of {name}'s shape",
            field="delta_temperature",
        ) from None
    return np.broadcast_to(arr, shape), np.broadcast_to(dt, shape)


def motion_arrays(n: int, *arrays: ArrayLike | None) -> list[FloatArray | None]:
    """Check the optional motion of ``n`` sensor samples for a payload's dynamics.

    Args:
        n: number of samples.
        *arrays: ``acceleration`` [m/s²], ``angular_velocity`` [rad/s] and
            ``angular_acceleration`` [rad/s²], each (n, 3) in the sensor frame or ``None``.

    Returns:
        The three as float arrays (``None`` stays ``None``).

    Raises:
        ShapeError: an array is not (n, 3). NonFiniteError: NaN or Inf.
    """
    names = ("acceleration", "angular_velocity", "angular_acceleration")
    out: list[FloatArray | None] = []
    for name, arr in zip(names, arrays, strict=True):
        out.append(None if arr is None else as_float_array(arr, name, shape=(n, 3)))
    return out

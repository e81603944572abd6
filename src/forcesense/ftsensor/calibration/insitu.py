"""In-situ calibration from known masses: the reference wrench from gravity.

A user with a robot and a few weights can calibrate a mounted sensor: hang a known mass m with
centre of mass c (in the sensor frame, [m]) and orient the sensor with known R_world_sensor; the
wrench the mass applies to the sensor, in the sensor frame about its origin, is::

    f = m · R_world_sensorᵀ · g_world,     τ = c × f

with g_world = [0, 0, −9.80665] m/s² by default (z up). The same fit as with a load frame then
uses these wrenches as W; the fitted zero offset absorbs the sensor's bias. Masses that stay
mounted in every pose (an adapter plate) must be included in m and c, or their weight appears
as an orientation-dependent error.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, ShapeError
from forcesense.ftsensor.calibration.fit import CalibrationResult, fit_calibration
from forcesense.spatial import check_rotation

__all__ = ["STANDARD_GRAVITY", "fit_insitu", "gravity_wrench_in_sensor"]

STANDARD_GRAVITY = 9.80665
"""Standard acceleration of gravity [m/s²]."""


def gravity_wrench_in_sensor(
    mass: ArrayLike,
    com_in_sensor: ArrayLike,
    R_world_sensor: ArrayLike,
    gravity_in_world: ArrayLike = (0.0, 0.0, -STANDARD_GRAVITY),
) -> FloatArray:
    """Return the wrench (N, 6) a hanging mass applies to the sensor, in the sensor frame.

    Args:
        mass: scalar or (N,) masses [kg].
        com_in_sensor: (3,) or (N, 3) centres of mass in the sensor frame [m].
        R_world_sensor: (3, 3) or (N, 3, 3) orientations of the sensor in the world.
        gravity_in_world: gravity vector in the world frame [m/s²].

    Returns:
        [f; τ] [N, N·m], τ about the sensor origin: (6,) when every input is a single pose,
        mass and centre of mass, else (N, 6).
    """
    R = check_rotation(R_world_sensor, "R_world_sensor")
    single = R.ndim == 2 and np.ndim(mass) == 0 and np.ndim(com_in_sensor) == 1
    R = R.reshape(-1, 3, 3)
    n = len(R)
    m = as_float_array(mass, "mass", ndim=(0, 1)).reshape(-1)
    c = as_float_array(com_in_sensor, "com_in_sensor", ndim=(1, 2)).reshape(-1, 3)
    g = as_float_array(gravity_in_world, "gravity_in_world", shape=(3,))
    n = max(n, len(m), len(c))
    for name, arr in (("R_world_sensor", R), ("mass", m), ("com_in_sensor", c)):
        if len(arr) not in (1, n):
            raise ShapeError(f"{name} has {len(arr)} rows, expected 1 or {n}", field=name)
    if np.any(m < 0):
        raise InputError("mass must be non-negative [kg]", field="mass")
    R = np.broadcast_to(R, (n, 3, 3))
    m = np.broadcast_to(m, (n,))
    c = np.broadcast_to(c, (n, 3))
    f = m[:, None] * np.einsum("nji,j->ni", R, g)
    w = np.hstack([f, np.cross(c, f)])
    return w[0] if single else w


def fit_insitu(
    signals: ArrayLike,
    mass: ArrayLike,
    com_in_sensor: ArrayLike,
    R_world_sensor: ArrayLike,
    *,
    gravity_in_world: ArrayLike = (0.0, 0.0, -STANDARD_GRAVITY),
    **fit_options: Any,
) -> CalibrationResult:
    """Calibrate from signals recorded with known masses at known orientations.

    The reference wrenches come from :func:`gravity_wrench_in_sensor`; everything else is
    :func:`~forcesense.ftsensor.calibration.fit_calibration` (``fit_options`` are passed on).
    """
    wrenches = gravity_wrench_in_sensor(mass, com_in_sensor, R_world_sensor, gravity_in_world)
    return fit_calibration(signals, wrenches, **fit_options)

"""Paired loads seen by a sensor and by a reference frame: their checks and rotation fits.

The pieces that both the axis-sign check (:mod:`.axis_signs`) and the frame alignment
(:mod:`.alignment`) build on: the validation of two wrench streams ``wrench_in_sensor`` and
``wrench_in_ref`` (N, 6) or (N, 3) [N, N·m], the nominal mounting rotation, the orthogonal
Procrustes (Kabsch) fit and the angle of a rotation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, same_length
from forcesense.errors import InputError, ShapeError
from forcesense.spatial import check_rotation

__all__ = [
    "AXIS_NAMES",
    "EXCITATION_SNR",
    "check_wrench_pairs",
    "nominal_rotation",
    "procrustes",
    "rotation_angle",
]

AXIS_NAMES = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
"""Names of a wrench's components, in forcesense's order [f; τ]."""

EXCITATION_SNR = 3.0
"""A direction counts as excited when its spread exceeds this many times the fit residual."""


def rotation_angle(R: FloatArray) -> float:
    """Angle [rad] of the rotation ``R`` (3, 3) from the identity, in [0, π]."""
    from scipy.spatial.transform import Rotation  # scipy.spatial loads only when needed

    return float(np.linalg.norm(Rotation.from_matrix(R).as_rotvec()))


def procrustes(a: FloatArray, b: FloatArray, proper: bool) -> tuple[FloatArray, FloatArray]:
    """Orthogonal Procrustes (Kabsch) fit of the rows of ``b`` (N, 3) to those of ``a`` (N, 3).

    Returns:
        ``(Q, s)``: the orthogonal (3, 3) ``Q`` that minimizes Σ‖b_i − Q a_i‖², a proper
        rotation when ``proper``, and the singular values (3,) of Σ a_i b_iᵀ.
    """
    u, s, vt = np.linalg.svd(a.T @ b)
    d = np.ones(3)
    if proper and np.linalg.det(vt.T @ u.T) < 0:
        d[2] = -1.0
    return (vt.T * d) @ u.T, s


def check_wrench_pairs(
    wrench_in_sensor: ArrayLike, wrench_in_ref: ArrayLike, weights: ArrayLike | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Validated copies of paired loads seen in the sensor and in the reference frame.

    Args:
        wrench_in_sensor: (N, 6) or (N, 3) readings [N, N·m].
        wrench_in_ref: the same loads in the reference frame, the same shape [N, N·m].
        weights: (N,) non-negative sample weights, at least one positive; default all 1.

    Returns:
        ``(wrench_in_sensor, wrench_in_ref, weights)`` as float arrays.

    Raises:
        ShapeError: shapes other than (N, 6) / (N, 3), or the two inputs disagree.
        NonFiniteError: NaN or Inf.
        InputError: negative weights, or none positive.
    """
    ws = as_float_array(wrench_in_sensor, "wrench_in_sensor", ndim=2)
    wr = as_float_array(wrench_in_ref, "wrench_in_ref", ndim=2)
    for name, arr in (("wrench_in_sensor", ws), ("wrench_in_ref", wr)):
        if arr.shape[1] not in (3, 6):
            raise ShapeError(
                f"{name} must have shape (N, 6) as [Fx Fy Fz Mx My Mz] or (N, 3) forces only, "
                f"got {arr.shape}",
                field=name,
            )
    if ws.shape[1] != wr.shape[1]:
        raise ShapeError(
            f"wrench_in_sensor has {ws.shape[1]} columns but wrench_in_ref has {wr.shape[1]}; "
            "give both as full wrenches (N, 6) or both as forces (N, 3)",
            field="wrench_in_ref",
        )
    same_length(ws, "wrench_in_sensor", wr, "wrench_in_ref")
    if weights is None:
        return ws, wr, np.ones(len(ws))
    w = as_float_array(weights, "weights", shape=(len(ws),))
    if np.any(w < 0) or not np.any(w > 0):
        raise InputError("weights must be non-negative with at least one > 0", field="weights")
    return ws, wr, w


def nominal_rotation(nominal_R: ArrayLike | None) -> FloatArray:
    """The checked (3, 3) rotation the mounting should have; the identity for ``None``."""
    R0 = np.eye(3) if nominal_R is None else check_rotation(nominal_R, "nominal_R")
    if R0.shape != (3, 3):
        raise ShapeError(f"nominal_R must have shape (3, 3), got {R0.shape}", field="nominal_R")
    return R0

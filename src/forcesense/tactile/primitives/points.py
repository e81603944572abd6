"""Point clouds for the primitive fits: checks, weighted spread, tangent bases, normals.

Units: SI (length [m]).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from forcesense._validate import FloatArray, as_float_array, same_length
from forcesense.errors import InputError

__all__ = [
    "DEGENERATE",
    "axis_distance",
    "estimate_normals",
    "prepare_points",
    "tangent_basis",
    "weighted_spread",
]

DEGENERATE = 1e-9
"""Relative singular value below which points count as collinear (plane) or coplanar (sphere,
cylinder)."""


def prepare_points(
    points: ArrayLike,
    weights: ArrayLike | None,
    normals: ArrayLike | None,
    min_points: int,
    what: str,
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """Checked copies of a point cloud, its weights and its (normalised) normals.

    Args:
        points: (N, 3) points [m], N ≥ ``min_points``.
        weights: (N,) non-negative weights [-], not all zero; ``None``: all 1.
        normals: (N, 3) normals [-] (normalised here), or ``None``.
        min_points: fewest points the fit of ``what`` needs.
        what: the fit's name, for the message.

    Returns:
        ``(points, weights, normals)``.

    Raises:
        InputError: too few points, bad weights, a zero normal. ShapeError: wrong shapes.
    """
    x = as_float_array(points, "points", shape=(None, 3))
    if x.shape[0] < min_points:
        raise InputError(
            f"a {what} fit needs at least {min_points} points, got {x.shape[0]}", field="points"
        )
    if weights is None:
        w = np.ones(x.shape[0])
    else:
        w = as_float_array(weights, "weights", shape=(None,))
        same_length(x, "points", w, "weights")
        if np.any(w < 0) or not np.any(w > 0):
            raise InputError("weights must be non-negative and not all zero", field="weights")
    nrm = None
    if normals is not None:
        nrm = as_float_array(normals, "normals", shape=(None, 3))
        same_length(x, "points", nrm, "normals")
        length = np.linalg.norm(nrm, axis=1)
        if np.any(length < 1e-12):
            raise InputError("normals holds a zero vector", field="normals")
        nrm = nrm / length[:, None]
    return x, w, nrm


def tangent_basis(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors u, v with (u, v, n) right-handed and orthonormal (deterministic)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def weighted_spread(x: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Weighted centroid, singular values and right singular vectors of the centred points."""
    c = np.sum(w[:, None] * x, axis=0) / np.sum(w)
    _, s, Vt = np.linalg.svd(np.sqrt(w)[:, None] * (x - c), full_matrices=False)
    return c, s, Vt


def axis_distance(x: FloatArray, a: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance ρ [m] of each point to the axis (a, p) and the unit radial direction g (N, 3).

    The axis is the line through ``p`` (3,) [m] along the unit vector ``a`` (3,); ``x`` is
    (N, 3) [m].
    """
    d = x - p
    perp = d - np.outer(d @ a, a)
    rho = np.maximum(np.linalg.norm(perp, axis=1), 1e-300)
    return rho, perp / rho[:, None]


def estimate_normals(x: FloatArray, k: int = 12) -> FloatArray:
    """Unit normals from the PCA of each point's k nearest neighbours (sign arbitrary)."""
    k = min(k, len(x))
    _, idx = cKDTree(x).query(x, k=k)
    nb = x[idx] - x[idx].mean(axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))
    return np.asarray(vecs[:, :, 0])

"""RANSAC for primitive fits to point clouds with gross outliers (MSAC, then a geometric refit).

Units: SI (length [m]).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, positive, readonly
from forcesense.errors import GeometryError, InputError
from forcesense.tactile.lsq import INLIER_SIGMAS, robust_sigma
from forcesense.tactile.primitives.fits import FITTERS
from forcesense.tactile.primitives.points import (
    axis_distance,
    estimate_normals,
    prepare_points,
    tangent_basis,
)
from forcesense.tactile.primitives.results import Primitive, PrimitiveFit, check_primitive

__all__ = ["fit_ransac"]


def _hypothesis(
    kind: str, xs: FloatArray, ns: FloatArray
) -> Callable[[FloatArray], FloatArray] | None:
    """An exact primitive through a minimal sample, as |distance| [m]; None if degenerate."""
    if kind == "plane":
        n = np.cross(xs[1] - xs[0], xs[2] - xs[0])
        nn = np.linalg.norm(n)
        if nn < 1e-12 * max(np.ptp(xs, axis=0).max() ** 2, 1e-300):
            return None
        n = n / nn
        d = n @ xs[0]
        return lambda x: np.abs(x @ n - d)
    if kind == "sphere":
        A = np.column_stack([2.0 * xs, np.ones(4)])
        if abs(np.linalg.det(A)) < 1e-300:
            return None
        sol = np.linalg.solve(A, np.sum(xs * xs, axis=1))
        r2 = sol[3] + sol[:3] @ sol[:3]
        if not r2 > 0:
            return None
        c, radius = sol[:3], np.sqrt(r2)
        return lambda x: np.abs(np.linalg.norm(x - c, axis=1) - radius)
    # Cylinder from two points and their normals: axis = n1 × n2, centre where the normal
    # lines meet in the plane ⟂ axis.
    a = np.cross(ns[0], ns[1])
    if np.linalg.norm(a) < np.sin(np.radians(2.0)):
        return None
    a /= np.linalg.norm(a)
    u, v = tangent_basis(a)
    q = np.column_stack([xs[:2] @ u, xs[:2] @ v])
    e = np.column_stack([ns[:2] @ u, ns[:2] @ v])
    t = np.linalg.solve(np.column_stack([e[0], -e[1]]), q[1] - q[0])
    centre = q[0] + t[0] * e[0]
    radius = 0.5 * (abs(t[0]) + np.linalg.norm(q[1] - centre))
    p = centre[0] * u + centre[1] * v
    return lambda x: np.abs(axis_distance(x, a, p)[0] - radius)


def fit_ransac(
    points: ArrayLike,
    primitive: Primitive,
    *,
    threshold: float,
    n_iter: int = 300,
    rng: int | np.random.Generator = 0,
    weights: ArrayLike | None = None,
    normals: ArrayLike | None = None,
) -> PrimitiveFit:
    """Fit ``primitive`` robustly to points with gross outliers (MSAC, then a geometric refit).

    Minimal samples (3 points for a plane, 4 for a sphere, 2 points with normals for a
    cylinder; normals are estimated from 12 neighbours when not given) give hypotheses scored
    by the truncated squared distance; the best one's inliers (|distance| < ``threshold``) are
    refitted geometrically, and the inliers re-selected (within ``threshold`` and within 3σ of
    the inliers' residuals, σ = 1.4826·MAD) and refitted up to three times more. The result's
    ``residuals`` cover every point; ``inliers`` marks the points used; ``rms`` and
    ``covariance`` are the inliers'.

    Args:
        points: (N, 3) points [m].
        primitive: ``"plane"``, ``"sphere"`` or ``"cylinder"``.
        threshold: inlier distance [m], about 3× the noise standard deviation.
        n_iter: number of hypotheses.
        rng: seed or ``numpy.random.Generator`` (results are reproducible for a given seed).
        weights: (N,) non-negative weights [-].
        normals: (N, 3) normals [-], optional (cylinder hypotheses and initialisation).

    Raises:
        InputError: too few points, bad arguments. GeometryError: no valid hypothesis or too
            few inliers.
    """
    kind = check_primitive(primitive)
    fitter = FITTERS[kind]
    min_points = {"plane": 3, "sphere": 4}.get(kind, 5)
    x, w, nrm = prepare_points(points, weights, normals, min_points, kind)
    thr = positive(threshold, "threshold", unit="m")
    if int(n_iter) < 1:
        raise InputError(f"n_iter must be at least 1, got {n_iter}", field="n_iter")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    ns = (estimate_normals(x) if nrm is None else nrm) if kind == "cylinder" else x
    m = {"plane": 3, "sphere": 4, "cylinder": 2}[kind]
    best_score, best_dist = np.inf, None
    for _ in range(int(n_iter)):
        idx = gen.choice(len(x), size=m, replace=False)
        dist_fn = _hypothesis(kind, x[idx], ns[idx])
        if dist_fn is None:
            continue
        dist = dist_fn(x)
        score = float(np.sum(w * np.minimum(dist, thr) ** 2))
        if score < best_score:
            best_score, best_dist = score, dist
    if best_dist is None:
        raise GeometryError(f"RANSAC found no valid {kind} hypothesis (degenerate points?)")
    mask = best_dist < thr
    fit: PrimitiveFit | None = None
    for _ in range(4):
        if mask.sum() < {"plane": 4, "sphere": 5}.get(kind, 6):
            raise GeometryError(
                f"only {int(mask.sum())} inliers within {thr} m: raise threshold or n_iter"
            )
        fit = fitter(x[mask], weights=w[mask], normals=None if nrm is None else nrm[mask])
        r = fit.distance(x)
        # Tighten to 3σ of the inliers' own residuals: outliers just inside ``threshold`` still
        # pull a partial patch's radius by several σ.
        cut = min(thr, INLIER_SIGMAS * robust_sigma(r[mask]))
        new_mask = np.abs(r) < cut
        if np.array_equal(new_mask, mask):
            break
        mask = new_mask
    if fit is None:  # pragma: no cover - the loop above fits at least once
        raise GeometryError("RANSAC refit failed")
    residuals = readonly(fit.distance(x), copy=True)
    return replace(fit, residuals=residuals, inliers=readonly(mask, copy=True))

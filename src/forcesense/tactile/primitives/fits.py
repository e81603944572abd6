"""Geometric least-squares fits of a plane, a sphere and a cylinder, and the choice by BIC.

Residual = signed distance to the surface [m], analytic Jacobians, a parameter covariance
σ²(JᵀWJ)⁻¹ and robust losses (:mod:`forcesense.tactile.lsq`); :func:`fit_best` fits every
primitive and chooses by BIC. Units: SI (length [m], angle [rad]).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, readonly
from forcesense.errors import GeometryError, InputError
from forcesense.tactile.lsq import (
    Loss,
    check_loss,
    inlier_mask,
    inlier_rms,
    parameter_covariance,
    solve_robust,
)
from forcesense.tactile.primitives.points import (
    DEGENERATE,
    axis_distance,
    estimate_normals,
    prepare_points,
    tangent_basis,
    weighted_spread,
)
from forcesense.tactile.primitives.results import (
    PRIMITIVES,
    CylinderFit,
    ModelSelection,
    PlaneFit,
    Primitive,
    PrimitiveFit,
    SphereFit,
    check_primitive,
)

__all__ = ["FITTERS", "fit_best", "fit_cylinder", "fit_plane", "fit_sphere"]


def fit_plane(
    points: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    loss: Loss = "linear",
    f_scale: float | None = None,
) -> PlaneFit:
    """Fit a plane by total least squares (SVD of the centred points), optionally robust.

    Args:
        points: (N, 3) points [m], N ≥ 3.
        weights: (N,) non-negative weights [-] (e.g. contact force); noise variance ∝ 1/weight.
        normals: (N, 3) measured normals [-], used only to orient the result.
        loss: ``"linear"`` (least squares) or a robust scipy loss (``"soft_l1"``, ``"huber"``,
            ``"cauchy"``, ``"arctan"``) refined by ``scipy.optimize.least_squares``.
        f_scale: residual scale of the robust loss [m]; default 1.4826·MAD of the SVD fit.

    Raises:
        InputError: fewer than 3 points, bad weights or loss. GeometryError: collinear points.
    """
    x, w, nrm = prepare_points(points, weights, normals, 3, "plane")
    c, s, Vt = weighted_spread(x, w)
    if s[0] <= 0 or s[1] <= DEGENERATE * s[0]:
        raise GeometryError("the points are collinear (or identical): no unique plane")
    n0 = Vt[2]
    u, v = tangent_basis(n0)

    def fun(th: FloatArray) -> tuple[FloatArray, FloatArray]:
        m = n0 + th[0] * u + th[1] * v
        nm = np.linalg.norm(m)
        n = m / nm
        P = (np.eye(3) - np.outer(n, n)) / nm
        r = x @ n - th[2]
        return r, np.column_stack([x @ (P @ u), x @ (P @ v), -np.ones(len(x))])

    theta = np.array([0.0, 0.0, float(n0 @ c)])
    if check_loss(loss) != "linear":
        theta, _ = solve_robust(fun, theta, w, loss, f_scale)
    normal = n0 + theta[0] * u + theta[1] * v
    normal /= np.linalg.norm(normal)
    offset = float(theta[2])
    flip = float(np.sum(w[:, None] * nrm) @ normal) < 0 if nrm is not None else offset < 0
    if flip:
        normal, offset = -normal, -offset
    u, v = tangent_basis(normal)
    n0 = normal
    r, J = fun(np.array([0.0, 0.0, offset]))
    mask = inlier_mask(r, loss)
    cov = parameter_covariance(r, J, w, mask)
    return PlaneFit(
        normal=readonly(normal, copy=True),
        offset=offset,
        basis=readonly(np.vstack([u, v]), copy=True),
        residuals=readonly(r, copy=True),
        inliers=readonly(mask, copy=True),
        rms=inlier_rms(r, mask),
        covariance=readonly(cov, copy=True),
        normal_std=float(np.sqrt(cov[0, 0] + cov[1, 1])),
        offset_std=float(np.sqrt(cov[2, 2])),
    )


def _sphere_rj(x: FloatArray, th: FloatArray) -> tuple[FloatArray, FloatArray]:
    d = x - th[:3]
    rho = np.maximum(np.linalg.norm(d, axis=1), 1e-300)
    return rho - th[3], np.column_stack([-d / rho[:, None], -np.ones(len(x))])


def fit_sphere(
    points: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    loss: Loss = "linear",
    f_scale: float | None = None,
) -> SphereFit:
    """Fit a sphere: algebraic linear fit, then geometric Gauss–Newton refinement.

    The algebraic step solves ``|x|² = 2·c·x + (R² − |c|²)`` in least squares; the geometric
    step minimises Σ w·(|x − c| − R)² (or a robust loss) with ``scipy.optimize.least_squares``.

    Args:
        points: (N, 3) points [m], N ≥ 4; a partial cap is enough if it is not flat.
        weights: (N,) non-negative weights [-]; noise variance ∝ 1/weight.
        normals: accepted for a uniform signature; unused.
        loss: ``"linear"`` or a robust scipy loss (see :func:`fit_plane`).
        f_scale: residual scale of the robust loss [m]; default 1.4826·MAD of the first fit.

    Raises:
        InputError: fewer than 4 points. GeometryError: coplanar points.
    """
    x, w, _ = prepare_points(points, weights, normals, 4, "sphere")
    c, s, _ = weighted_spread(x, w)
    if s[0] <= 0 or s[2] <= DEGENERATE * s[0]:
        raise GeometryError("the points are coplanar (or collinear): no unique sphere")
    y = x - c
    sw = np.sqrt(w)
    A = np.column_stack([2.0 * y, np.ones(len(y))])
    sol = np.linalg.lstsq(sw[:, None] * A, sw * np.sum(y * y, axis=1), rcond=None)[0]
    r2 = sol[3] + sol[:3] @ sol[:3]
    if not r2 > 0:
        raise GeometryError("the algebraic sphere fit failed (negative R²); check the points")
    theta0 = np.concatenate([sol[:3] + c, [np.sqrt(r2)]])
    theta, _ = solve_robust(lambda th: _sphere_rj(x, th), theta0, w, check_loss(loss), f_scale)
    theta[3] = abs(theta[3])
    r, J = _sphere_rj(x, theta)
    mask = inlier_mask(r, loss)
    cov = parameter_covariance(r, J, w, mask)
    return SphereFit(
        centre=readonly(theta[:3], copy=True),
        radius=float(theta[3]),
        residuals=readonly(r, copy=True),
        inliers=readonly(mask, copy=True),
        rms=inlier_rms(r, mask),
        covariance=readonly(cov, copy=True),
        centre_std=readonly(np.sqrt(np.diag(cov)[:3]), copy=True),
        radius_std=float(np.sqrt(cov[3, 3])),
    )


def _cylinder_chart(
    x: FloatArray, a0: FloatArray, p0: FloatArray
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    """Residuals and Jacobian in the chart θ = (tilt_u, tilt_v, shift_u, shift_v, R) at (a0, p0).

    ``a = normalise(a0 + θ0·u + θ1·v)``, ``p = p0 + θ2·u + θ3·v``, ``r = ρ − R``;
    ∂ρ/∂a = −(d·a)·gᵀ and ∂ρ/∂p = −gᵀ (g ⟂ a), with d = x − p and g the radial unit vector.
    """
    u, v = tangent_basis(a0)

    def fun(th: FloatArray) -> tuple[FloatArray, FloatArray]:
        m = a0 + th[0] * u + th[1] * v
        nm = np.linalg.norm(m)
        a = m / nm
        p = p0 + th[2] * u + th[3] * v
        rho, g = axis_distance(x, a, p)
        da = (x - p) @ a
        P = np.eye(3) - np.outer(a, a)
        cols = [-da * (g @ (P @ u)) / nm, -da * (g @ (P @ v)) / nm, -(g @ u), -(g @ v)]
        return rho - th[4], np.column_stack([*cols, -np.ones(len(x))])

    return fun


def _circle_init(
    x: FloatArray, w: FloatArray, a: FloatArray, c: FloatArray
) -> tuple[FloatArray, float]:
    """Kåsa circle fit of the points projected on the plane ⟂ a through c: (axis point, R)."""
    u, v = tangent_basis(a)
    q = np.column_stack([(x - c) @ u, (x - c) @ v])
    sw = np.sqrt(w)
    A = np.column_stack([2.0 * q, np.ones(len(q))])
    sol = np.linalg.lstsq(sw[:, None] * A, sw * np.sum(q * q, axis=1), rcond=None)[0]
    r2 = sol[2] + sol[:2] @ sol[:2]
    return c + sol[0] * u + sol[1] * v, float(np.sqrt(max(r2, 1e-30)))


def fit_cylinder(
    points: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    loss: Loss = "linear",
    f_scale: float | None = None,
) -> CylinderFit:
    """Fit an infinite circular cylinder by geometric least squares.

    The axis is initialised from the normals (the axis is ⟂ every normal: the least singular
    vector of the stacked normals; estimated from 12 nearest neighbours when not given) and from
    the three principal directions of the points; for each, a circle fit of the projected points
    gives the axis point and radius, then ``scipy.optimize.least_squares`` minimises
    Σ w·(dist(x, axis) − R)²; the lowest cost wins.

    Args:
        points: (N, 3) points [m], N ≥ 5; a partial patch (e.g. a 90° arc) is enough.
        weights: (N,) non-negative weights [-]; noise variance ∝ 1/weight.
        normals: (N, 3) measured surface normals [-] (better initial axis), optional.
        loss: ``"linear"`` or a robust scipy loss (see :func:`fit_plane`).
        f_scale: residual scale of the robust loss [m]; default 1.4826·MAD of each start.

    Raises:
        InputError: fewer than 5 points. GeometryError: coplanar or collinear points.
    """
    x, w, nrm = prepare_points(points, weights, normals, 5, "cylinder")
    c, s, Vt = weighted_spread(x, w)
    if s[0] <= 0 or s[2] <= DEGENERATE * s[0]:
        raise GeometryError("the points are coplanar (or collinear): no unique cylinder")
    check_loss(loss)
    nn = estimate_normals(x) if nrm is None else nrm
    axis_from_normals = np.linalg.svd(np.sqrt(w)[:, None] * nn, full_matrices=False)[2][2]
    starts = []
    for a0 in (axis_from_normals, *Vt):
        p0, r0 = _circle_init(x, w, a0, c)
        theta, cost = solve_robust(
            _cylinder_chart(x, a0, p0), np.r_[0.0, 0.0, 0.0, 0.0, r0], w, loss, f_scale
        )
        u0, v0 = tangent_basis(a0)
        a = a0 + theta[0] * u0 + theta[1] * v0
        starts.append((cost, a / np.linalg.norm(a), p0 + theta[2] * u0 + theta[3] * v0, theta[4]))
    _, a, p, radius = min(starts, key=lambda item: item[0])
    a = a if a[np.argmax(np.abs(a))] > 0 else -a
    p = p + ((c - p) @ a) * a
    radius = abs(float(radius))
    fun = _cylinder_chart(x, a, p)
    r, J = fun(np.array([0.0, 0.0, 0.0, 0.0, radius]))
    mask = inlier_mask(r, loss)
    cov = parameter_covariance(r, J, w, mask)
    u, v = tangent_basis(a)
    return CylinderFit(
        axis=readonly(a, copy=True),
        axis_point=readonly(p, copy=True),
        radius=radius,
        basis=readonly(np.vstack([u, v]), copy=True),
        residuals=readonly(r, copy=True),
        inliers=readonly(mask, copy=True),
        rms=inlier_rms(r, mask),
        covariance=readonly(cov, copy=True),
        axis_std=float(np.sqrt(cov[0, 0] + cov[1, 1])),
        axis_point_std=float(np.sqrt(cov[2, 2] + cov[3, 3])),
        radius_std=float(np.sqrt(cov[4, 4])),
    )


FITTERS: dict[str, Callable[..., PrimitiveFit]] = {
    "plane": fit_plane,
    "sphere": fit_sphere,
    "cylinder": fit_cylinder,
}
"""The fit of each primitive, by name."""


def fit_best(
    points: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    candidates: Sequence[Primitive] = PRIMITIVES,
) -> ModelSelection:
    """Fit every candidate primitive and choose the one with the lowest BIC.

    ``BIC = n·ln(RSS/n) + k·ln(n)`` with RSS = Σ w̃·r² (weights normalised to mean 1) [m²] and
    k the number of parameters (plane 3, sphere 4, cylinder 5): a richer primitive must lower
    the residuals enough to pay for its parameters, so a flat patch stays a plane. Remove gross
    outliers first (:func:`fit_ransac`, keep its ``inliers``): BIC assumes Gaussian residuals.

    Args:
        points: (N, 3) points [m].
        weights: (N,) non-negative weights [-].
        normals: (N, 3) normals [-], optional (cylinder initialisation).
        candidates: which primitives to try.

    Raises:
        GeometryError: no candidate could be fitted (the reasons are in the message).
    """
    x, w, nrm = prepare_points(points, weights, normals, 3, "primitive")
    w = w / np.mean(w)
    fits: dict[str, PrimitiveFit] = {}
    bic: dict[str, float] = {}
    failed: dict[str, str] = {}
    n = x.shape[0]
    for kind in candidates:
        try:
            fit = FITTERS[check_primitive(kind)](x, weights=w, normals=nrm)
        except GeometryError as exc:
            failed[kind] = str(exc)
            continue
        except InputError as exc:
            if exc.field != "points":
                raise
            failed[kind] = str(exc)
            continue
        rss = max(float(np.sum(w * fit.residuals**2)), 1e-300)
        fits[kind] = fit
        bic[kind] = n * np.log(rss / n) + fit.n_params * np.log(n)
    if not fits:
        raise GeometryError(
            "no primitive could be fitted: " + "; ".join(f"{k}: {m}" for k, m in failed.items())
        )
    best = min(bic, key=bic.__getitem__)
    return ModelSelection(best=fits[best], fits=fits, bic=bic, failed=failed)

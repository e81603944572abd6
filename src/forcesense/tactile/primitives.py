"""Primitive fits to contact point clouds: plane, sphere, cylinder, RANSAC, choice by BIC.

Geometric least squares (residual = signed distance to the surface [m]) with analytic
Jacobians, a parameter covariance σ²(JᵀWJ)⁻¹, robust losses (soft-L1, Huber, Cauchy, arctan)
and RANSAC for outliers; :func:`fit_best` fits every primitive and chooses by BIC. Point
clouds come from :class:`forcesense.tactile.explore.ContactCloud`. Units: SI (length [m],
angle [rad]).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.spatial import cKDTree

from forcesense._validate import FloatArray, as_float_array, positive, same_length
from forcesense.errors import GeometryError, InputError

__all__ = [
    "CylinderFit",
    "ModelSelection",
    "PlaneFit",
    "PrimitiveFit",
    "SphereFit",
    "fit_best",
    "fit_cylinder",
    "fit_plane",
    "fit_ransac",
    "fit_sphere",
]

BoolArray = NDArray[np.bool_]
Loss = Literal["linear", "soft_l1", "huber", "cauchy", "arctan"]
Primitive = Literal["plane", "sphere", "cylinder"]
_LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
_PRIMITIVES: tuple[Primitive, ...] = ("plane", "sphere", "cylinder")
# Relative singular value below which points count as collinear (plane) or coplanar (sphere, ...).
_DEGENERATE = 1e-9
# Robust scale: 1.4826·MAD estimates σ for Gaussian residuals; inliers lie within 3σ.
_MAD_TO_SIGMA = 1.4826
_INLIER_SIGMAS = 3.0


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------
# Fit results
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PlaneFit:
    """A plane ``normal · x = offset`` fitted to points [m].

    Attributes:
        normal: unit normal (3,) [-]; oriented along the given normals, else so that
            ``offset ≥ 0`` (the world origin lies on the negative side).
        offset: signed distance of the plane from the world origin [m].
        basis: (2, 3) unit vectors ``u, v`` ⟂ ``normal`` spanning the covariance's tilts.
        residuals: signed distance of every point to the plane [m], (N,).
        inliers: (N,) bool; all True for a plain fit.
        rms: root mean square of the inliers' residuals [m].
        covariance: (3, 3) over (tilt along u [rad], tilt along v [rad], offset [m]), where
            ``normal' = normalise(normal + tilt_u·u + tilt_v·v)``.
        normal_std: RMS angle between fitted and true normal, sqrt(tilt variances) [rad].
        offset_std: standard deviation of ``offset`` [m].
    """

    normal: FloatArray
    offset: float
    basis: FloatArray
    residuals: FloatArray
    inliers: BoolArray
    rms: float
    covariance: FloatArray
    normal_std: float
    offset_std: float
    kind: ClassVar[str] = "plane"
    n_params: ClassVar[int] = 3

    def distance(self, points: ArrayLike) -> FloatArray:
        """Signed distance [m] of ``points`` (N, 3) [m] to the plane (positive along normal)."""
        x = as_float_array(points, "points", shape=(None, 3))
        return x @ self.normal - self.offset


@dataclass(frozen=True)
class SphereFit:
    """A sphere fitted to points [m].

    Attributes:
        centre: (3,) [m]. radius: [m].
        residuals: ``|x − centre| − radius`` for every point [m], (N,).
        inliers: (N,) bool; all True for a plain fit.
        rms: root mean square of the inliers' residuals [m].
        covariance: (4, 4) over (cx, cy, cz, radius) [m²].
        centre_std: (3,) standard deviations of the centre [m]. radius_std: [m].
    """

    centre: FloatArray
    radius: float
    residuals: FloatArray
    inliers: BoolArray
    rms: float
    covariance: FloatArray
    centre_std: FloatArray
    radius_std: float
    kind: ClassVar[str] = "sphere"
    n_params: ClassVar[int] = 4

    def distance(self, points: ArrayLike) -> FloatArray:
        """Signed distance [m] of ``points`` (N, 3) [m] to the sphere (positive outside)."""
        x = as_float_array(points, "points", shape=(None, 3))
        return np.linalg.norm(x - self.centre, axis=1) - self.radius


@dataclass(frozen=True)
class CylinderFit:
    """An infinite circular cylinder fitted to points [m].

    Attributes:
        axis: unit axis direction (3,) [-] (sign: largest component positive).
        axis_point: the point of the axis closest to the points' weighted centroid (3,) [m].
        radius: [m].
        basis: (2, 3) unit vectors ``u, v`` ⟂ ``axis`` spanning the covariance's directions.
        residuals: distance to the axis minus radius for every point [m], (N,).
        inliers: (N,) bool; all True for a plain fit.
        rms: root mean square of the inliers' residuals [m].
        covariance: (5, 5) over (tilt_u [rad], tilt_v [rad], shift_u [m], shift_v [m],
            radius [m]): ``axis' = normalise(axis + tilt_u·u + tilt_v·v)``, ``axis_point' =
            axis_point + shift_u·u + shift_v·v``.
        axis_std: RMS angle between fitted and true axis [rad].
        axis_point_std: RMS distance of ``axis_point`` from the true axis [m].
        radius_std: [m].
    """

    axis: FloatArray
    axis_point: FloatArray
    radius: float
    basis: FloatArray
    residuals: FloatArray
    inliers: BoolArray
    rms: float
    covariance: FloatArray
    axis_std: float
    axis_point_std: float
    radius_std: float
    kind: ClassVar[str] = "cylinder"
    n_params: ClassVar[int] = 5

    def distance(self, points: ArrayLike) -> FloatArray:
        """Signed distance [m] of ``points`` (N, 3) [m] to the cylinder (positive outside)."""
        x = as_float_array(points, "points", shape=(None, 3))
        return _cylinder_rj(x, self.axis, self.axis_point)[0] - self.radius


PrimitiveFit = PlaneFit | SphereFit | CylinderFit


@dataclass(frozen=True)
class ModelSelection:
    """The outcome of :func:`fit_best`.

    Attributes:
        best: the fit with the lowest BIC.
        fits: every candidate that could be fitted, by kind.
        bic: ``n·ln(RSS/n) + k·ln(n)`` of each fit (RSS weighted, [m²]); lower is better.
        failed: why a candidate could not be fitted (e.g. coplanar points for a sphere).
    """

    best: PrimitiveFit
    fits: Mapping[str, PrimitiveFit]
    bic: Mapping[str, float]
    failed: Mapping[str, str]


# --------------------------------------------------------------------------------------------
# Shared least-squares machinery
# --------------------------------------------------------------------------------------------


def _prepare(
    points: ArrayLike,
    weights: ArrayLike | None,
    normals: ArrayLike | None,
    min_points: int,
    what: str,
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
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


def _check_loss(loss: str) -> str:
    if loss not in _LOSSES:
        raise InputError(f"unknown loss {loss!r}; use one of: {', '.join(_LOSSES)}", field="loss")
    return loss


def _check_primitive(primitive: str) -> str:
    if primitive not in _PRIMITIVES:
        raise InputError(
            f"unknown primitive {primitive!r}; use one of: {', '.join(_PRIMITIVES)}",
            field="primitive",
        )
    return primitive


def _basis(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors u, v with (u, v, n) right-handed and orthonormal (deterministic)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _robust_sigma(r: FloatArray) -> float:
    return float(_MAD_TO_SIGMA * np.median(np.abs(r - np.median(r))))


def _solve(
    fun: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    theta0: FloatArray,
    w: FloatArray,
    loss: str,
    f_scale: float | None,
) -> tuple[FloatArray, float]:
    """Minimise Σ ρ(w_i·r_i²) over theta; ``fun(theta)`` returns (r, J). Returns (theta, cost)."""
    sw = np.sqrt(w)
    if loss != "linear" and f_scale is None:
        f_scale = max(_robust_sigma(fun(theta0)[0]), 1e-12)
    sol = least_squares(
        lambda th: sw * fun(th)[0],
        theta0,
        jac=lambda th: sw[:, None] * fun(th)[1],
        loss=loss,
        f_scale=1.0 if f_scale is None else positive(f_scale, "f_scale", unit="m"),
        method="trf",
        x_scale="jac",
        max_nfev=200,
    )
    return sol.x, float(sol.cost)


def _inliers(r: FloatArray, loss: str) -> BoolArray:
    if loss == "linear":
        return np.ones(r.shape[0], dtype=bool)
    sigma = _robust_sigma(r)
    return np.abs(r - np.median(r)) <= _INLIER_SIGMAS * max(sigma, 1e-15)


def _covariance(r: FloatArray, J: FloatArray, w: FloatArray, mask: BoolArray) -> FloatArray:
    """σ²·(JᵀWJ)⁻¹ over the inliers, σ² = Σ w·r² / (n − k) (noise variance ∝ 1/w)."""
    r, J, w = r[mask], J[mask], w[mask]
    n, k = J.shape
    if n <= k:
        return np.full((k, k), np.nan)
    s2 = float(np.sum(w * r * r)) / (n - k)
    try:
        cov = s2 * np.linalg.inv((J * w[:, None]).T @ J)
    except np.linalg.LinAlgError:
        return np.full((k, k), np.inf)
    return np.asarray(0.5 * (cov + cov.T))


def _rms(r: FloatArray, mask: BoolArray) -> float:
    return float(np.sqrt(np.mean(r[mask] ** 2)))


def _spread(x: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Weighted centroid, singular values and right singular vectors of the centred points."""
    c = np.sum(w[:, None] * x, axis=0) / np.sum(w)
    _, s, Vt = np.linalg.svd(np.sqrt(w)[:, None] * (x - c), full_matrices=False)
    return c, s, Vt


# --------------------------------------------------------------------------------------------
# Plane, sphere, cylinder
# --------------------------------------------------------------------------------------------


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
    x, w, nrm = _prepare(points, weights, normals, 3, "plane")
    c, s, Vt = _spread(x, w)
    if s[0] <= 0 or s[1] <= _DEGENERATE * s[0]:
        raise GeometryError("the points are collinear (or identical): no unique plane")
    n0 = Vt[2]
    u, v = _basis(n0)

    def fun(th: FloatArray) -> tuple[FloatArray, FloatArray]:
        m = n0 + th[0] * u + th[1] * v
        nm = np.linalg.norm(m)
        n = m / nm
        P = (np.eye(3) - np.outer(n, n)) / nm
        r = x @ n - th[2]
        return r, np.column_stack([x @ (P @ u), x @ (P @ v), -np.ones(len(x))])

    theta = np.array([0.0, 0.0, float(n0 @ c)])
    if _check_loss(loss) != "linear":
        theta, _ = _solve(fun, theta, w, loss, f_scale)
    normal = n0 + theta[0] * u + theta[1] * v
    normal /= np.linalg.norm(normal)
    offset = float(theta[2])
    flip = float(np.sum(w[:, None] * nrm) @ normal) < 0 if nrm is not None else offset < 0
    if flip:
        normal, offset = -normal, -offset
    u, v = _basis(normal)
    n0 = normal
    r, J = fun(np.array([0.0, 0.0, offset]))
    mask = _inliers(r, loss)
    cov = _covariance(r, J, w, mask)
    return PlaneFit(
        normal=_ro(normal),
        offset=offset,
        basis=_ro(np.vstack([u, v])),
        residuals=_ro(r),
        inliers=_ro(mask),
        rms=_rms(r, mask),
        covariance=_ro(cov),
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
    x, w, _ = _prepare(points, weights, normals, 4, "sphere")
    c, s, _ = _spread(x, w)
    if s[0] <= 0 or s[2] <= _DEGENERATE * s[0]:
        raise GeometryError("the points are coplanar (or collinear): no unique sphere")
    y = x - c
    sw = np.sqrt(w)
    A = np.column_stack([2.0 * y, np.ones(len(y))])
    sol = np.linalg.lstsq(sw[:, None] * A, sw * np.sum(y * y, axis=1), rcond=None)[0]
    r2 = sol[3] + sol[:3] @ sol[:3]
    if not r2 > 0:
        raise GeometryError("the algebraic sphere fit failed (negative R²); check the points")
    theta0 = np.concatenate([sol[:3] + c, [np.sqrt(r2)]])
    theta, _ = _solve(lambda th: _sphere_rj(x, th), theta0, w, _check_loss(loss), f_scale)
    theta[3] = abs(theta[3])
    r, J = _sphere_rj(x, theta)
    mask = _inliers(r, loss)
    cov = _covariance(r, J, w, mask)
    return SphereFit(
        centre=_ro(theta[:3]),
        radius=float(theta[3]),
        residuals=_ro(r),
        inliers=_ro(mask),
        rms=_rms(r, mask),
        covariance=_ro(cov),
        centre_std=_ro(np.sqrt(np.diag(cov)[:3])),
        radius_std=float(np.sqrt(cov[3, 3])),
    )


def _cylinder_rj(x: FloatArray, a: FloatArray, p: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Distance ρ of each point to the axis (a, p) and the unit radial direction g (N, 3)."""
    d = x - p
    perp = d - np.outer(d @ a, a)
    rho = np.maximum(np.linalg.norm(perp, axis=1), 1e-300)
    return rho, perp / rho[:, None]


def _cylinder_chart(
    x: FloatArray, a0: FloatArray, p0: FloatArray
) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
    """Residuals and Jacobian in the chart θ = (tilt_u, tilt_v, shift_u, shift_v, R) at (a0, p0).

    ``a = normalise(a0 + θ0·u + θ1·v)``, ``p = p0 + θ2·u + θ3·v``, ``r = ρ − R``;
    ∂ρ/∂a = −(d·a)·gᵀ and ∂ρ/∂p = −gᵀ (g ⟂ a), with d = x − p and g the radial unit vector.
    """
    u, v = _basis(a0)

    def fun(th: FloatArray) -> tuple[FloatArray, FloatArray]:
        m = a0 + th[0] * u + th[1] * v
        nm = np.linalg.norm(m)
        a = m / nm
        p = p0 + th[2] * u + th[3] * v
        rho, g = _cylinder_rj(x, a, p)
        da = (x - p) @ a
        P = np.eye(3) - np.outer(a, a)
        cols = [-da * (g @ (P @ u)) / nm, -da * (g @ (P @ v)) / nm, -(g @ u), -(g @ v)]
        return rho - th[4], np.column_stack([*cols, -np.ones(len(x))])

    return fun


def _circle_init(
    x: FloatArray, w: FloatArray, a: FloatArray, c: FloatArray
) -> tuple[FloatArray, float]:
    """Kåsa circle fit of the points projected on the plane ⟂ a through c: (axis point, R)."""
    u, v = _basis(a)
    q = np.column_stack([(x - c) @ u, (x - c) @ v])
    sw = np.sqrt(w)
    A = np.column_stack([2.0 * q, np.ones(len(q))])
    sol = np.linalg.lstsq(sw[:, None] * A, sw * np.sum(q * q, axis=1), rcond=None)[0]
    r2 = sol[2] + sol[:2] @ sol[:2]
    return c + sol[0] * u + sol[1] * v, float(np.sqrt(max(r2, 1e-30)))


def _estimate_normals(x: FloatArray, k: int = 12) -> FloatArray:
    """Unit normals from the PCA of each point's k nearest neighbours (sign arbitrary)."""
    k = min(k, len(x))
    _, idx = cKDTree(x).query(x, k=k)
    nb = x[idx] - x[idx].mean(axis=1, keepdims=True)
    _, vecs = np.linalg.eigh(np.einsum("nki,nkj->nij", nb, nb))
    return np.asarray(vecs[:, :, 0])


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
    x, w, nrm = _prepare(points, weights, normals, 5, "cylinder")
    c, s, Vt = _spread(x, w)
    if s[0] <= 0 or s[2] <= _DEGENERATE * s[0]:
        raise GeometryError("the points are coplanar (or collinear): no unique cylinder")
    _check_loss(loss)
    nn = _estimate_normals(x) if nrm is None else nrm
    axis_from_normals = np.linalg.svd(np.sqrt(w)[:, None] * nn, full_matrices=False)[2][2]
    starts = []
    for a0 in (axis_from_normals, *Vt):
        p0, r0 = _circle_init(x, w, a0, c)
        theta, cost = _solve(
            _cylinder_chart(x, a0, p0), np.r_[0.0, 0.0, 0.0, 0.0, r0], w, loss, f_scale
        )
        u0, v0 = _basis(a0)
        a = a0 + theta[0] * u0 + theta[1] * v0
        starts.append((cost, a / np.linalg.norm(a), p0 + theta[2] * u0 + theta[3] * v0, theta[4]))
    _, a, p, radius = min(starts, key=lambda item: item[0])
    a = a if a[np.argmax(np.abs(a))] > 0 else -a
    p = p + ((c - p) @ a) * a
    radius = abs(float(radius))
    fun = _cylinder_chart(x, a, p)
    r, J = fun(np.array([0.0, 0.0, 0.0, 0.0, radius]))
    mask = _inliers(r, loss)
    cov = _covariance(r, J, w, mask)
    u, v = _basis(a)
    return CylinderFit(
        axis=_ro(a),
        axis_point=_ro(p),
        radius=radius,
        basis=_ro(np.vstack([u, v])),
        residuals=_ro(r),
        inliers=_ro(mask),
        rms=_rms(r, mask),
        covariance=_ro(cov),
        axis_std=float(np.sqrt(cov[0, 0] + cov[1, 1])),
        axis_point_std=float(np.sqrt(cov[2, 2] + cov[3, 3])),
        radius_std=float(np.sqrt(cov[4, 4])),
    )


_FITTERS: dict[str, Callable[..., PrimitiveFit]] = {
    "plane": fit_plane,
    "sphere": fit_sphere,
    "cylinder": fit_cylinder,
}


def fit_best(
    points: ArrayLike,
    *,
    weights: ArrayLike | None = None,
    normals: ArrayLike | None = None,
    candidates: Sequence[Primitive] = _PRIMITIVES,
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
    x, w, nrm = _prepare(points, weights, normals, 3, "primitive")
    w = w / np.mean(w)
    fits: dict[str, PrimitiveFit] = {}
    bic: dict[str, float] = {}
    failed: dict[str, str] = {}
    n = x.shape[0]
    for kind in candidates:
        try:
            fit = _FITTERS[_check_primitive(kind)](x, weights=w, normals=nrm)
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


# --------------------------------------------------------------------------------------------
# RANSAC
# --------------------------------------------------------------------------------------------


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
    u, v = _basis(a)
    q = np.column_stack([xs[:2] @ u, xs[:2] @ v])
    e = np.column_stack([ns[:2] @ u, ns[:2] @ v])
    t = np.linalg.solve(np.column_stack([e[0], -e[1]]), q[1] - q[0])
    centre = q[0] + t[0] * e[0]
    radius = 0.5 * (abs(t[0]) + np.linalg.norm(q[1] - centre))
    p = centre[0] * u + centre[1] * v
    return lambda x: np.abs(_cylinder_rj(x, a, p)[0] - radius)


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
    kind = _check_primitive(primitive)
    fitter = _FITTERS[kind]
    x, w, nrm = _prepare(points, weights, normals, {"plane": 3, "sphere": 4}.get(kind, 5), kind)
    thr = positive(threshold, "threshold", unit="m")
    if int(n_iter) < 1:
        raise InputError(f"n_iter must be at least 1, got {n_iter}", field="n_iter")
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    ns = (_estimate_normals(x) if nrm is None else nrm) if kind == "cylinder" else x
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
        cut = min(thr, _INLIER_SIGMAS * _robust_sigma(r[mask]))
        new_mask = np.abs(r) < cut
        if np.array_equal(new_mask, mask):
            break
        mask = new_mask
    if fit is None:  # pragma: no cover - the loop above fits at least once
        raise GeometryError("RANSAC refit failed")
    return replace(fit, residuals=_ro(fit.distance(x)), inliers=_ro(mask))

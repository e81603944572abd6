"""The results of the primitive fits: plane, sphere, cylinder, and the choice among them.

Units: SI (length [m], angle [rad]).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Literal

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.tactile.lsq import BoolArray
from forcesense.tactile.primitives.points import axis_distance

__all__ = [
    "PRIMITIVES",
    "CylinderFit",
    "ModelSelection",
    "PlaneFit",
    "Primitive",
    "PrimitiveFit",
    "SphereFit",
    "check_primitive",
]

Primitive = Literal["plane", "sphere", "cylinder"]
PRIMITIVES: tuple[Primitive, ...] = ("plane", "sphere", "cylinder")
"""The primitives the fits know."""


def check_primitive(primitive: str) -> str:
    """Return ``primitive`` after checking it is one of :data:`PRIMITIVES`.

    Raises:
        InputError: an unknown primitive (the message lists the valid ones).
    """
    if primitive not in PRIMITIVES:
        raise InputError(
            f"unknown primitive {primitive!r}; use one of: {', '.join(PRIMITIVES)}",
            field="primitive",
        )
    return primitive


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
        return axis_distance(x, self.axis, self.axis_point)[0] - self.radius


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

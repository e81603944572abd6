"""Primitive fits to contact point clouds: plane, sphere, cylinder, RANSAC, choice by BIC.

Geometric least squares (residual = signed distance to the surface [m]) with analytic
Jacobians, a parameter covariance σ²(JᵀWJ)⁻¹, robust losses (soft-L1, Huber, Cauchy, arctan;
:mod:`forcesense.tactile.lsq`) and RANSAC for outliers; :func:`fit_best` fits every primitive
and chooses by BIC. Point clouds come from :class:`forcesense.tactile.explore.ContactCloud`.
Units: SI (length [m], angle [rad]).

* :mod:`.results`: :class:`PlaneFit`, :class:`SphereFit`, :class:`CylinderFit`,
  :class:`ModelSelection`;
* :mod:`.fits`: :func:`fit_plane`, :func:`fit_sphere`, :func:`fit_cylinder`, :func:`fit_best`;
* :mod:`.ransac`: :func:`fit_ransac`;
* :mod:`.points`: the point-cloud checks and geometry the fits share.
"""

from forcesense.tactile.primitives.fits import fit_best, fit_cylinder, fit_plane, fit_sphere
from forcesense.tactile.primitives.ransac import fit_ransac
from forcesense.tactile.primitives.results import (
    CylinderFit,
    ModelSelection,
    PlaneFit,
    PrimitiveFit,
    SphereFit,
)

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

"""Robust least squares with a parameter covariance: shared by the primitive and stiffness fits.

``scipy.optimize.least_squares`` with a robust loss (soft-L1, Huber, Cauchy, arctan) scaled by
the residuals' robust σ (1.4826·MAD), inliers within 3σ, and the covariance σ²(JᵀWJ)⁻¹ of the
parameters over the inliers. Used by :mod:`forcesense.tactile.primitives` (geometric fits,
residuals in [m]) and :func:`forcesense.tactile.explore.estimate_stiffness` (residuals in [N]).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from forcesense._validate import FloatArray, positive
from forcesense.errors import InputError

__all__ = [
    "INLIER_SIGMAS",
    "LOSSES",
    "MAD_TO_SIGMA",
    "BoolArray",
    "Loss",
    "check_loss",
    "inlier_mask",
    "inlier_rms",
    "parameter_covariance",
    "robust_sigma",
    "solve_robust",
]

BoolArray = NDArray[np.bool_]
Loss = Literal["linear", "soft_l1", "huber", "cauchy", "arctan"]
LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
"""The losses :func:`solve_robust` takes (scipy's names; ``"linear"`` is least squares)."""
MAD_TO_SIGMA = 1.4826
"""1.4826·MAD estimates σ for Gaussian residuals."""
INLIER_SIGMAS = 3.0
"""Inliers lie within this many robust σ of the median residual."""


def check_loss(loss: str) -> str:
    """Return ``loss`` after checking it is one of :data:`LOSSES`.

    Raises:
        InputError: an unknown loss (the message lists the valid ones).
    """
    if loss not in LOSSES:
        raise InputError(f"unknown loss {loss!r}; use one of: {', '.join(LOSSES)}", field="loss")
    return loss


def robust_sigma(r: FloatArray) -> float:
    """Robust standard deviation of residuals ``r``: 1.4826 × their median absolute deviation."""
    return float(MAD_TO_SIGMA * np.median(np.abs(r - np.median(r))))


def solve_robust(
    fun: Callable[[FloatArray], tuple[FloatArray, FloatArray]],
    theta0: FloatArray,
    w: FloatArray,
    loss: str,
    f_scale: float | None,
) -> tuple[FloatArray, float]:
    """Minimise Σ ρ(w_i·r_i²) over theta with ``scipy.optimize.least_squares`` (TRF).

    Args:
        fun: ``fun(theta)`` returns the residuals r (N,) and their Jacobian J (N, k).
        theta0: (k,) initial parameters.
        w: (N,) non-negative weights.
        loss: ``"linear"`` or a robust scipy loss (:data:`LOSSES`).
        f_scale: residual scale of the robust loss (in the residuals' unit); ``None``:
            :func:`robust_sigma` of the residuals at ``theta0``.

    Returns:
        ``(theta, cost)``: the minimiser and the final cost.
    """
    sw = np.sqrt(w)
    if loss != "linear" and f_scale is None:
        f_scale = max(robust_sigma(fun(theta0)[0]), 1e-12)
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


def inlier_mask(r: FloatArray, loss: str) -> BoolArray:
    """Residuals within 3 robust σ of their median (all of them for the ``"linear"`` loss)."""
    if loss == "linear":
        return np.ones(r.shape[0], dtype=bool)
    sigma = robust_sigma(r)
    return np.abs(r - np.median(r)) <= INLIER_SIGMAS * max(sigma, 1e-15)


def parameter_covariance(
    r: FloatArray, J: FloatArray, w: FloatArray, mask: BoolArray
) -> FloatArray:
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


def inlier_rms(r: FloatArray, mask: BoolArray) -> float:
    """Root mean square of the residuals ``r`` where ``mask`` holds."""
    return float(np.sqrt(np.mean(r[mask] ** 2)))

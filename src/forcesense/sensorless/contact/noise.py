"""The torque noise model of the contact estimators: a std per joint or a covariance Σ_τ.

Every contact estimator takes ``torque_noise`` as a std [N·m] (a scalar for all joints or nv
values) or an (nv, nv) covariance [N²·m²]. :func:`check_torque_noise` validates it once for
all of them, :func:`noise_cov` turns either form into Σ_τ and :func:`whitening_matrix` gives
L with Lᵀ·L = Σ_τ⁻¹, so that L·τ_ext has unit noise (the whitened fits of
:mod:`.localization`, :mod:`.multicontact` and :mod:`.tracking`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, readonly
from forcesense.errors import InputError, ShapeError

__all__ = ["check_torque_noise", "noise_cov", "whitening_matrix"]


def check_torque_noise(value: ArrayLike | None, nv: int) -> tuple[FloatArray | None, float]:
    """Validate a torque noise: (std (nv,) or covariance (nv, nv), read-only; its largest std).

    Args:
        value: a std [N·m] (scalar or (nv,)), an (nv, nv) covariance [N²·m²] (non-negative
            diagonal, symmetric), or None (no noise model).
        nv: the number of joints.

    Returns:
        The noise ((nv,) or (nv, nv), read-only; None for None) and the square root of Σ_τ's
        largest eigenvalue [N·m] (the largest std along any joint-space direction; NaN for
        None), which bounds the noise criterion of the observability check.

    Raises:
        ShapeError: another shape, a negative std or variance, an asymmetric covariance.
        NonFiniteError: NaN or Inf in it.
    """
    if value is None:
        return None, float("nan")
    a = as_float_array(value, "torque_noise", ndim=(0, 1, 2), readonly=True)
    if a.ndim < 2:
        a = readonly(np.broadcast_to(a, (nv,)).copy()) if a.shape in ((), (nv,)) else a
    bad = a.shape not in ((nv,), (nv, nv)) or np.any(np.diagonal(a) < 0 if a.ndim == 2 else a < 0)
    if bad or (a.ndim == 2 and not np.allclose(a, a.T)):
        raise ShapeError(
            f"torque_noise must be a std (scalar or {nv} values) or a {nv}×{nv} covariance "
            f"[N·m, N²·m²] (non-negative, symmetric), got shape {a.shape}",
            field="torque_noise",
        )
    big = max(float(np.linalg.eigvalsh(a)[-1]), 0.0) ** 0.5 if a.ndim == 2 else float(np.max(a))
    return a, big


def noise_cov(noise: FloatArray | None) -> FloatArray | None:
    """Σ_τ (nv, nv) from a (nv,) std [N·m] or a (nv, nv) covariance [N²·m²]; None stays None."""
    return None if noise is None else (noise if noise.ndim == 2 else np.diag(noise**2))


def whitening_matrix(torque_noise: ArrayLike, nv: int) -> FloatArray:
    """L (nv, nv) with Lᵀ·L = Σ_τ⁻¹: diag(1/σ) for a std, inv(chol(Σ_τ)) for a covariance.

    Args:
        torque_noise: a std [N·m] (scalar or (nv,), all > 0) or an (nv, nv) covariance
            [N²·m²], positive definite (as :func:`check_torque_noise`).
        nv: the number of joints.

    Raises:
        ShapeError, NonFiniteError: as :func:`check_torque_noise`. InputError: no noise, a
            zero std or a covariance that is not positive definite.
    """
    noise, _ = check_torque_noise(torque_noise, nv)
    if noise is None:
        raise InputError("torque_noise is required", field="torque_noise")
    if noise.ndim == 1:
        if np.any(noise <= 0):
            raise InputError(
                f"torque_noise must be > 0 [N·m] on every joint, got {noise}",
                field="torque_noise",
            )
        return np.diag(1.0 / noise)
    try:
        C = np.linalg.cholesky(noise)
    except np.linalg.LinAlgError:
        raise InputError(
            "torque_noise covariance must be positive definite", field="torque_noise"
        ) from None
    return np.linalg.inv(C)

"""Regressors of calibration models: the forward model from load to gauge signals.

A calibration is fitted in the direction the physics runs, from the known load W (and the
temperature T) to the noisy gauge signals u::

    u = b0 + C·W + Q·q(W) + d·ΔT + ΔT·S·W + e,      e ~ N(0, Σ_u)

with b0 the zero offset of the gauges, C (n×a) the sensitivity (the structure's compliance in
signal units), q(W) the quadratic terms w_i·w_j (i ≤ j) of the load scaled per axis
(ridge-regularized), d the temperature zero drift and S the temperature span drift. Stacking the
regressors x(W, T) = [1, W, q(W), ΔT, ΔT·W] gives the linear least-squares problem u = Bᵀ·x.
Fitting this way round is the statistically right choice (the reference loads are exact, the
gauges are noisy), works with any number of redundant gauges, and its inverse gives the seed's
``W = K·(u − u0)`` with ``K = (Cᵀ·D·C)⁻¹·Cᵀ·D``, D the gauge weights (the identity by
default, giving K = pinv(C); or each gauge's inverse residual variance, see
:func:`~forcesense.ftsensor.calibration.solve_calibration`).

A fitted map stores its normalization (per-axis load scale, T_ref) so that it is applied
identically at prediction time and saved with the calibration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import InputError

__all__ = [
    "MODEL_KINDS",
    "TEMPERATURE_TERMS",
    "FeatureMap",
    "ModelKind",
    "TemperatureTerm",
    "check_model",
]

ModelKind = Literal["linear", "quadratic"]
TemperatureTerm = Literal["none", "offset", "offset+span"]
MODEL_KINDS: tuple[str, ...] = ("linear", "quadratic")
TEMPERATURE_TERMS: tuple[str, ...] = ("none", "offset", "offset+span")


def check_model(kind: str, temperature: str) -> None:
    """Raise :class:`InputError` for an unknown model kind or temperature term."""
    if kind not in MODEL_KINDS:
        raise InputError(
            f"unknown calibration model {kind!r}; use one of {MODEL_KINDS}", field="model"
        )
    if temperature not in TEMPERATURE_TERMS:
        raise InputError(
            f"unknown temperature term {temperature!r}; use one of {TEMPERATURE_TERMS}",
            field="temperature",
        )


@dataclass(frozen=True)
class FeatureMap:
    """The fitted regressor map x(W, T) of the forward model (see the module docstring).

    Attributes:
        kind: ``"linear"`` or ``"quadratic"``.
        temperature: ``"none"``, ``"offset"`` or ``"offset+span"``.
        n_axes: number of wrench axes a.
        w_scale: (a,) per-axis load scale of the quadratic terms [N, N·m].
        t_ref: reference temperature [K or °C, as the data].
    """

    kind: str
    temperature: str
    n_axes: int
    w_scale: FloatArray
    t_ref: float

    @classmethod
    def fit(
        cls,
        wrenches: FloatArray,
        kind: str = "linear",
        temperature: str = "none",
        temp: FloatArray | None = None,
    ) -> FeatureMap:
        """Fit the normalization on training loads ``wrenches`` (m, a)."""
        check_model(kind, temperature)
        scale = np.sqrt(np.mean(wrenches**2, axis=0))
        scale = np.where(scale > 0, scale, 1.0)
        t_ref = float(np.mean(temp)) if (temperature != "none" and temp is not None) else 0.0
        return cls(kind, temperature, wrenches.shape[1], scale, t_ref)

    @property
    def n_quadratic(self) -> int:
        """Number of quadratic terms."""
        return self.n_axes * (self.n_axes + 1) // 2 if self.kind == "quadratic" else 0

    @property
    def n_features(self) -> int:
        """Number of regressors p (including the constant)."""
        p = 1 + self.n_axes + self.n_quadratic
        if self.temperature != "none":
            p += 1
        if self.temperature == "offset+span":
            p += self.n_axes
        return p

    @property
    def has_temperature(self) -> bool:
        """Whether the model has a temperature term."""
        return self.temperature != "none"

    def slices(self) -> dict[str, slice]:
        """Column ranges of x: ``offset``, ``linear``, ``quadratic``, ``drift``, ``span``."""
        a, nq = self.n_axes, self.n_quadratic
        nd = 1 if self.has_temperature else 0
        ns = a if self.temperature == "offset+span" else 0
        starts = np.cumsum([0, 1, a, nq, nd, ns])
        keys = ("offset", "linear", "quadratic", "drift", "span")
        return {k: slice(int(starts[i]), int(starts[i + 1])) for i, k in enumerate(keys)}

    def regularized_columns(self) -> FloatArray:
        """Boolean mask of the columns that the ridge penalty applies to (quadratic terms)."""
        mask = np.zeros(self.n_features, dtype=bool)
        mask[self.slices()["quadratic"]] = True
        return mask

    def quadratic(self, w: FloatArray) -> FloatArray:
        """Return q(W) (N, nq): products of the scaled load components, i ≤ j."""
        z = w / self.w_scale
        iu, ju = np.triu_indices(self.n_axes)
        return z[:, iu] * z[:, ju]

    def quadratic_jacobian(self, w: FloatArray) -> FloatArray:
        """Return ∂q/∂W (N, nq, a)."""
        z = w / self.w_scale
        iu, ju = np.triu_indices(self.n_axes)
        jac = np.zeros((len(w), len(iu), self.n_axes))
        rows = np.arange(len(iu))
        jac[:, rows, iu] += z[:, ju] / self.w_scale[iu]
        jac[:, rows, ju] += z[:, iu] / self.w_scale[ju]
        return jac

    def delta_t(self, temp: FloatArray | None, n: int) -> FloatArray | None:
        """Return ΔT (N,) or None when the model has no temperature term."""
        if not self.has_temperature:
            return None
        if temp is None:
            raise InputError(
                "this calibration has a temperature term: give the temperature of each row",
                field="temperature",
            )
        dt = np.asarray(temp, dtype=float).reshape(-1) - self.t_ref
        if len(dt) == 1 and n > 1:
            dt = np.full(n, dt[0])
        if len(dt) != n:
            raise InputError(
                f"temperature has {len(dt)} rows but there are {n}", field="temperature"
            )
        return dt

    def __call__(self, w: FloatArray, temp: FloatArray | None = None) -> FloatArray:
        """Return the regressors x (N, p) for loads ``w`` (N, a) and temperatures (N,)."""
        cols = [np.ones((len(w), 1)), w]
        if self.kind == "quadratic":
            cols.append(self.quadratic(w))
        dt = self.delta_t(temp, len(w))
        if dt is not None:
            cols.append(dt[:, None])
            if self.temperature == "offset+span":
                cols.append(dt[:, None] * w)
        return np.hstack(cols)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-friendly dict."""
        return {
            "kind": self.kind,
            "temperature": self.temperature,
            "n_axes": self.n_axes,
            "w_scale": self.w_scale.tolist(),
            "t_ref": self.t_ref,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FeatureMap:
        """Inverse of :meth:`to_dict`."""
        check_model(str(d["kind"]), str(d["temperature"]))
        return cls(
            str(d["kind"]),
            str(d["temperature"]),
            int(d["n_axes"]),
            np.asarray(d["w_scale"], dtype=float),
            float(d["t_ref"]),
        )

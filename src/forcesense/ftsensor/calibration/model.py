"""A fitted F/T sensor calibration: signals to wrench, with uncertainty.

The calibration holds the forward model ``u = Bᵀ·x(W, T)`` (see :mod:`.features`) and inverts
it for each reading. For the linear model this is the seed's ``W = K·(u − u0)`` with
``K = (Cᵀ·D·C)⁻¹·Cᵀ·D``; with quadratic or span terms the inverse is found by Gauss–Newton from
the linear solution. Uncertainties follow the GUM (first order, k = 1): with Σ_u the covariance
of one reading's gauge noise, G the (local) inverse and h = xᵀ·V·x the leverage of the load in
the fit (V the coefficient covariance factor), the predicted wrench has covariance
``G·Σ_u·Gᵀ`` from the reading's own noise and ``h·G·Σ_u·Gᵀ`` from the calibration's
uncertainty.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import ShapeError
from forcesense.ftsensor.calibration.features import FeatureMap

__all__ = ["Calibration", "WrenchPrediction"]

_GN_ITERATIONS = 30


@dataclass(frozen=True)
class WrenchPrediction:
    """Wrenches predicted from signals, with standard uncertainties (k = 1).

    Attributes:
        wrench: (N, a) predicted wrenches [N, N·m].
        std: (N, a) total standard uncertainty per axis: calibration and reading noise.
        std_calibration: (N, a) standard uncertainty from the calibration's coefficients alone.
        cov: (N, a, a) total covariance [N², N²·m, N²·m²].
        axis_names: names of the a axes.
    """

    wrench: FloatArray
    std: FloatArray
    std_calibration: FloatArray
    cov: FloatArray
    axis_names: tuple[str, ...]


@dataclass(frozen=True)
class Calibration:
    """A fitted calibration (immutable; arrays are read-only).

    Attributes:
        feature_map: the regressor map x(W, T) with its stored normalization.
        coefficients: (p, n) B of the forward model u = Bᵀ·x [signal units per regressor].
        coefficient_cov: (p, p) V, covariance factor of each gauge's coefficients.
        signal_cov: (n, n) Σ_u, covariance of one reading's gauge residuals [signal units²].
        signal_weights: (n,) D, the per-gauge weights of the inverse: 1 (``"ols"``), or
            mean(σ²)/σ_i² (``"gls"``).
        dof: residual degrees of freedom of the fit.
        axis_names: wrench axis names.
        gauge_names: gauge signal names.
        full_scale: (a,) full scale per axis used for % FS figures [N, N·m].
        metadata: free-form provenance (sensor, date, units of the signals, ...).
    """

    feature_map: FeatureMap
    coefficients: FloatArray
    coefficient_cov: FloatArray
    signal_cov: FloatArray
    signal_weights: FloatArray
    dof: float
    axis_names: tuple[str, ...]
    gauge_names: tuple[str, ...]
    full_scale: FloatArray
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("coefficients", "coefficient_cov", "signal_cov", "signal_weights"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        fs = np.array(self.full_scale, dtype=float)
        fs.setflags(write=False)
        object.__setattr__(self, "full_scale", fs)
        p, n = self.coefficients.shape
        if p != self.feature_map.n_features or len(self.gauge_names) != n:
            raise ShapeError(
                f"coefficients have shape {self.coefficients.shape} but the model has "
                f"{self.feature_map.n_features} regressors and {len(self.gauge_names)} gauges",
                field="coefficients",
            )
        # Derived, read-only: the linear inverse K (the seed's W = K·u).
        c, d = self.C, self.signal_weights
        k = np.linalg.solve(c.T @ (d[:, None] * c), c.T * d)
        k.setflags(write=False)
        object.__setattr__(self, "_K", k)

    @property
    def model(self) -> str:
        """Model kind: ``"linear"`` or ``"quadratic"``."""
        return self.feature_map.kind

    @property
    def n_gauges(self) -> int:
        """Number of gauge signals n."""
        return int(self.coefficients.shape[1])

    @property
    def n_axes(self) -> int:
        """Number of wrench axes a."""
        return self.feature_map.n_axes

    def _block(self, key: str) -> FloatArray:
        return self.coefficients[self.feature_map.slices()[key]]

    @property
    def C(self) -> FloatArray:
        """(n, a) fitted sensitivity: gauge signal per unit load [signal units per N, N·m]."""
        return self._block("linear").T.copy()

    @property
    def K(self) -> FloatArray:
        """(a, n) calibration matrix K of W = K·(u − u0) [N, N·m per signal unit]."""
        return self._K.copy()  # type: ignore[attr-defined]

    @property
    def signal_offset(self) -> FloatArray:
        """(n,) u0: the gauge signals at zero load (and T = T_ref)."""
        return self._block("offset")[0].copy()

    @property
    def offset(self) -> FloatArray:
        """(a,) the wrench that zero signals read as, −K·u0 [N, N·m]."""
        return -self.K @ self.signal_offset

    @property
    def K_std(self) -> FloatArray:
        """(a, n) standard uncertainty of each element of K.

        First-order propagation of the covariance of C through K = (CᵀDC)⁻¹CᵀD, with the gauge
        weights D taken as fixed (exact for ``weighting="ols"``).
        """
        c, d, k = self.C, self.signal_weights, self.K
        n, a = c.shape
        a_inv = np.linalg.inv(c.T @ (d[:, None] * c))
        proj = d[:, None] * (np.eye(n) - c @ k)  # (n, n): D-weighted residual projector
        jac = np.empty((a, n, n, a))
        for i in range(n):
            for j in range(a):
                # dK = −K·dC·K + (CᵀDC)⁻¹·dCᵀ·D·(I − C·K), with dC = e_i e_jᵀ.
                jac[:, :, i, j] = -np.outer(k[:, i], k[j]) + np.outer(a_inv[:, j], proj[i])
        lin = self.feature_map.slices()["linear"]
        cov_c = np.kron(self.signal_cov, self.coefficient_cov[lin, lin])  # vec(C) row-major
        jf = jac.reshape(a * n, n * a)
        return np.sqrt(np.einsum("ij,jk,ik->i", jf, cov_c, jf)).reshape(a, n)

    def _signals(self, signals: ArrayLike) -> FloatArray:
        u = as_float_array(signals, "signals", ndim=(1, 2))
        u2 = u.reshape(1, -1) if u.ndim == 1 else u
        if u2.shape[1] != self.n_gauges:
            raise ShapeError(
                f"signals must have {self.n_gauges} columns ({', '.join(self.gauge_names)}), "
                f"got {u2.shape[1]}",
                field="signals",
            )
        return u2

    def _jacobian(self, w: FloatArray, dt: FloatArray | None) -> FloatArray:
        """∂u/∂W (N, n, a) of the forward model at loads ``w``."""
        jac = np.broadcast_to(self.C, (len(w), *self.C.shape)).copy()
        if self.feature_map.kind == "quadratic":
            q_block = self._block("quadratic").T  # (n, nq)
            jac += np.einsum("nq,Nqa->Nna", q_block, self.feature_map.quadratic_jacobian(w))
        if self.feature_map.temperature == "offset+span" and dt is not None:
            jac += dt[:, None, None] * self._block("span").T[None]
        return jac

    def _solve(
        self, u: FloatArray, temperature: ArrayLike | None
    ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        fmap = self.feature_map
        temp = None
        if temperature is not None:
            temp = as_float_array(temperature, "temperature", ndim=(0, 1)).reshape(-1)
        dt = fmap.delta_t(temp, len(u))
        r = u - self.signal_offset
        if dt is not None:
            r = r - dt[:, None] * self._block("drift")[0]
        w = r @ self.K.T
        d = self.signal_weights
        nonlinear = fmap.kind == "quadratic" or fmap.temperature == "offset+span"
        if nonlinear:
            for _ in range(_GN_ITERATIONS):
                f = fmap(w, None if dt is None else dt + fmap.t_ref) @ self.coefficients
                jac = self._jacobian(w, dt)
                jtd = np.swapaxes(jac, 1, 2) * d[None, None, :]
                step = np.linalg.solve(jtd @ jac, np.einsum("Nan,Nn->Na", jtd, u - f)[..., None])
                w = w + step[..., 0]
                if np.max(np.abs(step[..., 0]) / fmap.w_scale, initial=0.0) < 1e-13:
                    break
        jac = self._jacobian(w, dt) if nonlinear else self.C[None]
        jtd = np.swapaxes(jac, 1, 2) * d[None, None, :]
        g = np.asarray(np.linalg.solve(jtd @ jac, jtd), dtype=np.float64)  # (N or 1, a, n)
        return w, g, dt

    def predict(self, signals: ArrayLike, temperature: ArrayLike | None = None) -> FloatArray:
        """Return wrenches W (a,) or (N, a) [N, N·m] for signals u (n,) or (N, n).

        Args:
            signals: gauge signals in the units of the calibration data.
            temperature: (N,) or scalar temperature, needed when the model has a temperature
                term [same unit as the calibration data].
        """
        w, _, _ = self._solve(self._signals(signals), temperature)
        return w[0] if np.ndim(signals) == 1 else w

    def predict_with_uncertainty(
        self, signals: ArrayLike, temperature: ArrayLike | None = None
    ) -> WrenchPrediction:
        """Return wrenches (N, a) with their uncertainties (see the module docstring)."""
        u = self._signals(signals)
        w, g, dt = self._solve(u, temperature)
        cov_read = g @ self.signal_cov @ np.swapaxes(g, 1, 2)
        x = self.feature_map(w, None if dt is None else dt + self.feature_map.t_ref)
        h = np.einsum("ij,jk,ik->i", x, self.coefficient_cov, x)
        cov_read = np.broadcast_to(cov_read, (len(w), self.n_axes, self.n_axes))
        cov_cal = h[:, None, None] * cov_read
        cov = cov_read + cov_cal
        std = np.sqrt(np.diagonal(cov, axis1=1, axis2=2))
        std_cal = np.sqrt(np.diagonal(cov_cal, axis1=1, axis2=2))
        return WrenchPrediction(w, std, std_cal, cov, self.axis_names)

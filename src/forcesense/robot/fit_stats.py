"""Statistics of a drive identification: per-joint fits, base parameters, torque comparisons.

:class:`JointFit` holds one joint's estimates [k, f_c, f_v, f_s] with standard uncertainties
(GUM, k = 1) and diagnostics; :class:`BaseParameters` the identified base inertial parameters;
:class:`TorqueComparison` a held-out comparison of predicted and model joint torques.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from forcesense._validate import FloatArray, readonly
from forcesense.robot._lsq import LsqResult

__all__ = ["FRICTION_MODELS", "BaseParameters", "JointFit", "TorqueComparison", "compare_torques"]

FRICTION_MODELS = ("none", "viscous", "stribeck")
_FRICTION_NAMES = {"none": (), "viscous": ("f_c", "f_v"), "stribeck": ("f_c", "f_v", "f_s")}


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def _delta_to_fs(est: FloatArray, cov: FloatArray, friction: str) -> tuple[FloatArray, FloatArray]:
    """[k, f_c, f_v, Δ] → [k, f_c, f_v, f_s = f_c + Δ] with the covariance."""
    if friction != "stribeck":
        return est, cov
    J = np.eye(len(est))
    J[3, 1] = 1.0
    return J @ est, J @ cov @ J.T


@dataclass(frozen=True, eq=False)
class JointFit:
    """One joint's estimates and diagnostics.

    Attributes:
        name: the joint.
        identified: False for joints left out (nominal gain, no friction).
        gain_free: whether the gain was estimated (False: fixed).
        parameter_names: ``("k", "f_c", "f_v", "f_s")`` or the subset the model has.
        estimates: values [N·m/A, N·m, N·m·s/rad, N·m].
        std: standard uncertainties (k = 1), 0 for fixed values.
        covariance: of ``estimates``.
        residual_rms: RMS of τ_model − τ_predicted on the samples used [N·m].
        model_torque_rms: RMS of τ_model on the samples used [N·m].
        condition_number: of the column-scaled regressor (stacked one for inertial fits).
        inflation: variance inflation for correlated residuals (see :mod:`._lsq`).
        n_samples: samples used.
        v_stribeck: the searched Stribeck velocity [rad/s], or None.
    """

    name: str
    identified: bool
    gain_free: bool
    parameter_names: tuple[str, ...]
    estimates: FloatArray
    std: FloatArray
    covariance: FloatArray
    residual_rms: float
    model_torque_rms: float
    condition_number: float
    inflation: float
    n_samples: int
    v_stribeck: float | None = None

    def value(self, parameter: str) -> float:
        """One estimate by name (0 when the model lacks it)."""
        return (
            float(self.estimates[self.parameter_names.index(parameter)])
            if parameter in self.parameter_names
            else 0.0
        )

    @classmethod
    def from_lsq(
        cls,
        name: str,
        identified: bool,
        gain: float | None,
        friction: str,
        res: LsqResult | None,
        i: FloatArray,
        dq: FloatArray,
        tau: FloatArray,
        vs: float | None,
        v_eps: float,
    ) -> JointFit:
        """Build from a per-joint least-squares result (internal)."""
        pnames = ("k", *_FRICTION_NAMES[friction])
        p = len(pnames)
        est, cov = np.zeros(p), np.zeros((p, p))
        if res is None:
            est[0] = float(gain)  # type: ignore[arg-type]
            resid, cond, nu = est[0] * i - tau, float("nan"), 1.0
        elif gain is None:
            # x = [a, θ'] with a = 1/k, θ' = θ/k: k = 1/a, θ = θ'/a.
            a, th = res.x[0], res.x[1:]
            est[0], est[1:] = 1.0 / a, th / a
            J = np.zeros((p, p))
            J[0, 0] = -1.0 / a**2
            J[1:, 0] = -th / a**2
            J[1:, 1:] = np.eye(p - 1) / a
            cov = J @ res.cov @ J.T
            resid, cond, nu = res.residual / a, res.condition_number, res.inflation
        else:
            est[0], est[1:], cov[1:, 1:] = gain, res.x, res.cov
            resid, cond, nu = res.residual, res.condition_number, res.inflation
        est, cov = _delta_to_fs(est, cov, friction)
        return cls(
            name,
            identified,
            gain is None,
            pnames,
            readonly(est, copy=True),
            readonly(np.sqrt(np.clip(np.diag(cov), 0, None))),
            readonly(cov, copy=True),
            _rms(resid),
            _rms(tau),
            cond,
            nu,
            len(tau),
            vs,
        )

    @classmethod
    def from_inertial(cls, fit: JointFit, sol: Any, j: int, rows: np.ndarray) -> JointFit:
        """Replace the estimates by those of the joint inertial solve (internal)."""
        p = len(fit.parameter_names)
        est, cov = np.zeros(p), np.zeros((p, p))
        est[0], cov[0, 0] = sol.gains[j], sol.gains_std[j] ** 2
        est[1:], cov[1:, 1:] = sol.theta[j], sol.theta_cov[j]
        cov[0, 1:] = cov[1:, 0] = sol.gain_theta_cov[j]
        friction = "stribeck" if "f_s" in fit.parameter_names else "viscous"
        est, cov = _delta_to_fs(est, cov, friction)
        return cls(
            fit.name,
            fit.identified,
            fit.gain_free,
            fit.parameter_names,
            readonly(est, copy=True),
            readonly(np.sqrt(np.clip(np.diag(cov), 0, None))),
            readonly(cov, copy=True),
            _rms(sol.residuals[j][rows]),
            fit.model_torque_rms,
            sol.condition_number,
            sol.inflation,
            int(rows.sum()),
            fit.v_stribeck,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "name": self.name,
            "identified": self.identified,
            "gain_free": self.gain_free,
            "parameter_names": list(self.parameter_names),
            "estimates": self.estimates.tolist(),
            "std": self.std.tolist(),
            "covariance": self.covariance.tolist(),
            "residual_rms": self.residual_rms,
            "model_torque_rms": self.model_torque_rms,
            "condition_number": self.condition_number,
            "inflation": self.inflation,
            "n_samples": self.n_samples,
            "v_stribeck": self.v_stribeck,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> JointFit:
        """Inverse of :meth:`to_dict`."""
        return cls(
            d["name"],
            d["identified"],
            d["gain_free"],
            tuple(d["parameter_names"]),
            readonly(np.array(d["estimates"], dtype=float)),
            readonly(np.array(d["std"], dtype=float)),
            readonly(np.array(d["covariance"], dtype=float)),
            float(d["residual_rms"]),
            float(d["model_torque_rms"]),
            float(d["condition_number"] if d["condition_number"] is not None else "nan"),
            float(d["inflation"]),
            int(d["n_samples"]),
            d.get("v_stribeck"),
        )


@dataclass(frozen=True, eq=False)
class BaseParameters:
    """Identified base inertial parameters β (see :mod:`.base_params`).

    Attributes:
        names: (r,) leading standard parameter of each β (``"<joint>.<m|mcx|...|Izz>"``).
        expressions: (r,) each β as a combination of standard parameters.
        estimates: (r,) β̂ [kg, kg·m, kg·m²]. std: (r,) standard uncertainties.
        nominal: (r,) β of the nominal model.
        independent: (r,) regressor columns of the base parameters.
        condition_number: of the stacked, column-scaled joint regressor.
        scale_reference: how the torque scale was fixed.
    """

    names: tuple[str, ...]
    expressions: tuple[str, ...]
    estimates: FloatArray
    std: FloatArray
    nominal: FloatArray
    independent: np.ndarray
    condition_number: float
    scale_reference: str

    @property
    def poorly_determined(self) -> tuple[str, ...]:
        """Base parameters whose estimate is not at least twice its uncertainty."""
        return tuple(
            n
            for n, e, s in zip(self.names, self.estimates, self.std, strict=True)
            if abs(e) < 2 * s
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "names": list(self.names),
            "expressions": list(self.expressions),
            "estimates": self.estimates.tolist(),
            "std": self.std.tolist(),
            "nominal": self.nominal.tolist(),
            "independent": self.independent.tolist(),
            "condition_number": self.condition_number,
            "scale_reference": self.scale_reference,
            "poorly_determined": list(self.poorly_determined),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> BaseParameters:
        """Inverse of :meth:`to_dict`."""
        return cls(
            tuple(d["names"]),
            tuple(d["expressions"]),
            readonly(np.array(d["estimates"], dtype=float)),
            readonly(np.array(d["std"], dtype=float)),
            readonly(np.array(d["nominal"], dtype=float)),
            np.array(d["independent"], dtype=int),
            float(d["condition_number"]),
            str(d["scale_reference"]),
        )


@dataclass(frozen=True, eq=False)
class TorqueComparison:
    """Predicted vs model joint torque on one recording (edge samples excluded).

    Attributes:
        joint_names: the joints.
        rmse: (nv,) RMS of prediction − model over all samples [N·m].
        model_rms: (nv,) RMS of the model torque (the error of predicting zero) [N·m].
        rmse_moving, model_rms_moving: the same over each joint's moving samples
            (|q̇_j| ≥ the identification's ``min_speed``; at standstill friction is set-valued
            and no velocity model predicts it) [N·m].
        moving_fraction: (nv,) share of moving samples.
        n_samples: samples compared.
    """

    joint_names: tuple[str, ...]
    rmse: FloatArray
    model_rms: FloatArray
    rmse_moving: FloatArray
    model_rms_moving: FloatArray
    moving_fraction: FloatArray
    n_samples: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return {
            "joint_names": list(self.joint_names),
            "rmse": self.rmse.tolist(),
            "model_rms": self.model_rms.tolist(),
            "rmse_moving": self.rmse_moving.tolist(),
            "model_rms_moving": self.model_rms_moving.tolist(),
            "moving_fraction": self.moving_fraction.tolist(),
            "n_samples": self.n_samples,
        }


def compare_torques(
    joint_names: tuple[str, ...],
    pred: FloatArray,
    model: FloatArray,
    dq: FloatArray,
    min_speed: float,
) -> TorqueComparison:
    """Build a :class:`TorqueComparison` from (N, nv) arrays of the samples to compare."""
    moving = np.abs(dq) >= min_speed
    err = pred - model
    rms_m = lambda x: np.array([_rms(x[moving[:, j], j]) for j in range(x.shape[1])])  # noqa: E731
    return TorqueComparison(
        joint_names,
        readonly(np.sqrt(np.mean(err**2, axis=0))),
        readonly(np.sqrt(np.mean(model**2, axis=0))),
        readonly(rms_m(err)),
        readonly(rms_m(model)),
        readonly(np.mean(moving, axis=0)),
        len(pred),
    )

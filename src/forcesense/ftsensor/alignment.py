"""Sensor frame alignment: the rotation (and offset) between an F/T sensor and a reference frame.

Users rarely know exactly how a sensor is turned and offset on the flange. Given the same loads
seen by the sensor and by a reference (a known weight in the base expressed in the flange with
the robot's kinematics, or the robot's own wrench estimate), :func:`estimate_alignment` finds
``T_ref_sensor`` such that, with ``b`` an optional constant bias of the sensor::

    wrench_in_ref ≈ wrench_adjoint(T_ref_sensor) · (wrench_in_sensor − b)
    f_ref = R (f_s − b_f),    τ_ref = R (τ_s − b_τ) + p × R (f_s − b_f)

The rotation starts from the orthogonal Procrustes (Kabsch) fit of the forces and is refined by
Gauss–Newton on SO(3) × R³ over forces and torques. Residuals are weighted by the inverse of
their own estimated covariance (feasible generalized least squares: N and N·m made comparable,
and the force noise that leaks into the torques through p × f accounted for), or torques are
divided by a fixed length. :func:`check_axis_signs` tells reversed axes and mirrored frames
(det −1) from rotations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive, readonly
from forcesense.errors import InputError, ObservabilityError, ShapeError
from forcesense.ftsensor.axis_signs import SignReport, check_axis_signs
from forcesense.ftsensor.describe import describe_direction
from forcesense.ftsensor.wrench_pairs import (
    AXIS_NAMES,
    EXCITATION_SNR,
    check_wrench_pairs,
    procrustes,
    rotation_angle,
)
from forcesense.spatial import make_transform, shift_wrench, skew, transform_wrench

__all__ = ["AlignmentResult", "estimate_alignment"]

_MAX_ITER = 50


@dataclass(frozen=True, eq=False)
class AlignmentResult:
    """The fitted pose of the sensor in the reference frame (read-only arrays).

    Attributes:
        R_ref_sensor: (3, 3) rotation; its columns are the sensor's axes in the reference.
        p_ref_sensor: (3,) sensor origin in the reference [m]: estimated, given, or zero
            (assumed for full wrenches); None for forces-only data without a given one.
        T_ref_sensor: (4, 4) pose of the sensor in the reference, as
            :func:`~forcesense.spatial.transform_wrench` takes it (zero translation when
            ``p_ref_sensor`` is None).
        bias: (k,) constant sensor offset in the sensor frame [N, N·m], or None.
        residual_rms: (k,) weighted RMS of ``wrench_in_ref`` minus the model [N, N·m].
        residuals: (N, k) ``wrench_in_ref`` minus the model [N, N·m].
        rotation_cov: (3, 3) covariance of the rotation error e, R_true = exp(S(e))·R_ref_sensor,
            e in the reference frame [rad²].
        covariance: (n, n) covariance of every fitted parameter in ``parameter_names`` order
            (rotation [rad], translation [m], bias [N, N·m]).
        parameter_names: names of the fitted parameters.
        force_singular_values: (3,) singular values of the weighted force cross-covariance
            Σ f_s f_refᵀ (centred when a bias is fitted) [N²]; a small second one means the
            force directions barely vary.
        residual_cov: (k, k) covariance of one sample's residual at unit weight, estimated
            from the fit [N², N²·m, N²·m²]: the noise the uncertainties rest on.
        n_samples: samples with a positive weight.
        sign_report: :func:`check_axis_signs` of the data (the reference torques moved to the
            sensor origin with ``p_ref_sensor``).
    """

    R_ref_sensor: FloatArray
    p_ref_sensor: FloatArray | None
    T_ref_sensor: FloatArray
    bias: FloatArray | None
    residual_rms: FloatArray
    residuals: FloatArray
    rotation_cov: FloatArray
    covariance: FloatArray
    parameter_names: tuple[str, ...]
    force_singular_values: FloatArray
    residual_cov: FloatArray
    n_samples: int
    sign_report: SignReport

    def _std(self, prefix: str) -> FloatArray | None:
        idx = [i for i, n in enumerate(self.parameter_names) if n.startswith(prefix)]
        return readonly(np.sqrt(np.diag(self.covariance)[idx])) if idx else None

    @property
    def rotation_std(self) -> FloatArray:
        """(3,) standard deviation of the rotation error about the reference axes [rad]."""
        return readonly(np.sqrt(np.diag(self.rotation_cov)))

    @property
    def translation_std(self) -> FloatArray | None:
        """(3,) standard deviation of the estimated translation [m], or None."""
        return self._std("p_")

    @property
    def bias_std(self) -> FloatArray | None:
        """(k,) standard deviation of the estimated bias [N, N·m], or None."""
        return self._std("bias_")

    @property
    def angle(self) -> float:
        """Rotation angle of ``R_ref_sensor`` from the identity [rad], in [0, π]."""
        return rotation_angle(self.R_ref_sensor)

    @property
    def rpy(self) -> FloatArray:
        """(3,) roll, pitch, yaw [rad] with R = Rz(yaw)·Ry(pitch)·Rx(roll) (URDF)."""
        R = self.R_ref_sensor
        pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
        return readonly([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])

    def apply(self, wrench_in_sensor: ArrayLike) -> FloatArray:
        """Map sensor readings (N, k) or (k,) to the reference frame, the bias removed."""
        k = len(self.residual_rms)
        w = as_float_array(wrench_in_sensor, "wrench_in_sensor", ndim=(1, 2))
        if w.shape[-1] != k:
            raise ShapeError(
                f"wrench_in_sensor must have {k} columns like the fitted data, got {w.shape}",
                field="wrench_in_sensor",
            )
        return _apply(self.T_ref_sensor, self.bias, w)


def _apply(T: FloatArray, bias: FloatArray | None, w: FloatArray) -> FloatArray:
    w = w if bias is None else w - bias
    return w @ T[:3, :3].T if w.shape[-1] == 3 else transform_wrench(T, w)


@dataclass(frozen=True)
class _Problem:
    """Forces f and torques t (s: sensor, r: reference), weights, and what is estimated."""

    fs: FloatArray
    fr: FloatArray
    ts: FloatArray | None
    tr: FloatArray | None
    w: FloatArray
    est_p: bool
    est_b: bool

    @property
    def names(self) -> tuple[str, ...]:
        k = 3 if self.ts is None else 6
        out = ["rotation_x", "rotation_y", "rotation_z"] + ["p_x", "p_y", "p_z"] * self.est_p
        return tuple(out + [f"bias_{n}" for n in AXIS_NAMES[:k]] * self.est_b)

    def mean(self, x: FloatArray) -> FloatArray:
        """Weighted mean of x when a bias is fitted (data are centred then), else zero."""
        return (self.w @ x) / self.w.sum() if self.est_b else np.zeros(x.shape[1])

    def centred(self, x: FloatArray) -> FloatArray:
        return x - self.mean(x)


_State = tuple[FloatArray, FloatArray, FloatArray, FloatArray]  # R, p, b_f, b_τ


def _model(pb: _Problem, st: _State) -> tuple[FloatArray, FloatArray]:
    """Residuals (N, k) and their Jacobian (N, k, n); rotation error e on the left."""
    R, p, bf, bt = st
    ib = 6 if pb.est_p else 3
    g = (pb.fs - bf) @ R.T
    Sg = skew(g)
    J = np.zeros((len(g), 3 if pb.ts is None else 6, len(pb.names)))
    J[:, :3, :3] = Sg
    if pb.est_b:
        J[:, :3, ib : ib + 3] = R
    if pb.ts is None or pb.tr is None:
        return pb.fr - g, J
    h = (pb.ts - bt) @ R.T
    J[:, 3:, :3] = skew(h) + skew(p) @ Sg
    if pb.est_p:
        J[:, 3:, 3:6] = Sg
    if pb.est_b:
        J[:, 3:, ib : ib + 3] = skew(p) @ R
        J[:, 3:, ib + 3 : ib + 6] = R
    return np.hstack([pb.fr - g, pb.tr - h - np.cross(p, g)]), J


def _whiten(pb: _Problem, st: _State, M: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Weighted residuals √w·M·r (N·k,) and their Jacobian (N·k, n)."""
    r, J = _model(pb, st)
    sw = np.sqrt(pb.w)
    J = sw[:, None, None] * np.einsum("ij,njc->nic", M, J)
    return (sw[:, None] * (r @ M.T)).reshape(-1), J.reshape(-1, J.shape[-1])


def _update(pb: _Problem, st: _State, step: FloatArray) -> _State:
    from scipy.spatial.transform import Rotation  # scipy.spatial loads only when needed

    R, p, bf, bt = st
    R = Rotation.from_rotvec(step[:3]).as_matrix() @ R
    i = 6 if pb.est_p else 3
    p = p + step[3:6] if pb.est_p else p
    if pb.est_b:
        bf = bf + step[i : i + 3]
        bt = bt + step[i + 3 : i + 6] if pb.ts is not None else bt
    return R, p, bf, bt


def _gauss_newton(pb: _Problem, st: _State, M: FloatArray) -> _State:
    if len(pb.names) > 3:  # first the parameters that are linear given the rotation
        r, J = _whiten(pb, st, M)
        linear = np.zeros(J.shape[1])
        linear[3:] = np.linalg.lstsq(J[:, 3:], -r, rcond=None)[0]
        st = _update(pb, st, linear)
    for _ in range(_MAX_ITER):
        r, J = _whiten(pb, st, M)
        step: FloatArray = np.asarray(np.linalg.lstsq(J, -r, rcond=None)[0], dtype=np.float64)
        st = _update(pb, st, step)
        size = 1.0 + max(float(np.abs(x).max()) for x in st[1:])
        if np.abs(step[:3]).max() < 1e-13 and np.max(np.abs(step[3:]), initial=0) < 1e-13 * size:
            break
    return st


def _residual_cov(pb: _Problem, st: _State) -> FloatArray:
    r = _model(pb, st)[0]
    dof = np.count_nonzero(pb.w > 0) - len(pb.names) / r.shape[1]
    return (pb.w[:, None] * r).T @ r / max(dof, 1.0)


def _gls_metric(cov: FloatArray, full: bool) -> FloatArray | None:
    """Return M with M·cov·Mᵀ ≈ I (or only its diagonal); None when cov is degenerate."""
    d = np.sqrt(np.diag(cov))
    if not np.all(d > 1e-12 * d.max()):
        return None
    if not full:
        return np.diag(1.0 / d)
    corr = cov / np.outer(d, d) + 1e-9 * np.eye(len(d))
    return np.linalg.inv(np.linalg.cholesky(corr)) / d


def _snr2(a: FloatArray, b: FloatArray, w: FloatArray) -> FloatArray:
    """Second moment of the vectors a over the variance of the residual of b ≈ Q·a [-]."""
    aw, bw = a * np.sqrt(w)[:, None], b * np.sqrt(w)[:, None]
    Q, _ = procrustes(aw, bw, proper=False)
    var = ((bw - aw @ Q.T) ** 2).sum() / (3 * w.sum())
    moment = aw.T @ aw / w.sum()
    return moment / max(var, 1e-18 * np.trace(moment), 1e-300)


def _check_observable(pb: _Problem, p: FloatArray) -> None:
    """Raise ObservabilityError when the vectors the rotation acts on span one direction.

    Forces, and torques when the offset is not estimated, are each measured against their own
    fit residual, so a misfit of one (a wrong offset) does not hide what the other shows.
    """
    G = _snr2(pb.centred(pb.fs), pb.centred(pb.fr), pb.w)
    use_t = pb.ts is not None and pb.tr is not None and not pb.est_p
    if use_t and pb.ts is not None and pb.tr is not None:
        G = G + _snr2(pb.centred(pb.ts), pb.centred(pb.tr - np.cross(p, pb.fr)), pb.w)
    lam, vec = np.linalg.eigh(G)
    snr = np.sqrt(np.clip(lam[::-1], 0.0, None))
    what = "forces and torques" if use_t else "forces"
    centring = " after removing their mean (estimate_bias=True)" if pb.est_b else ""
    if snr[0] <= EXCITATION_SNR:
        raise ObservabilityError(
            f"the {what} in wrench_in_sensor are all (nearly) zero{centring}: their spread is "
            f"{snr[0]:.2f}× the fit residual, so the rotation is unobservable; record loads "
            "of several directions",
            unobservable=["rotation"],
        )
    if snr[1] <= EXCITATION_SNR:
        d = vec[:, -1]
        unobs = [f"rotation about {describe_direction(d, 'sensor')}"]
        if pb.est_p:
            Q = procrustes(pb.fs * np.sqrt(pb.w)[:, None], pb.fr * np.sqrt(pb.w)[:, None], True)
            unobs.append(f"translation along {describe_direction(Q[0] @ d, 'reference')}")
        need = "three values not on one line" if pb.est_b else "two non-parallel directions"
        raise ObservabilityError(
            f"the {what} in wrench_in_sensor all point along (nearly) one direction{centring}, "
            f"{describe_direction(d, 'sensor')}: the spread across it is {snr[1]:.2f}× the fit "
            f"residual. Unobservable: {'; '.join(unobs)}. Record loads in at least {need} "
            "(for example a weight held in several orientations)",
            unobservable=unobs,
        )


def _fit(pb: _Problem, st: _State, L: float, fixed: bool) -> tuple[_State, FloatArray, float]:
    """Gauss–Newton, then feasible GLS unless ``fixed``; returns (state, metric, inflation)."""
    k = 3 if pb.ts is None else 6
    M = np.diag([1.0] * 3 + [1.0 / L] * (k - 3))
    st = _gauss_newton(pb, st, M)
    n_eff = np.count_nonzero(pb.w > 0)
    full = bool(n_eff >= 4 * k)  # enough samples for the k×k residual covariance
    for _ in range(0 if fixed else 2):
        M_new = _gls_metric(_residual_cov(pb, st), full)
        if M_new is None:
            return st, M, 1.0
        M = M_new
        st = _gauss_newton(pb, st, M)
    if fixed or not full:
        return st, M, 1.0
    # The weights come from the same residuals: the normal matrix overstates the information
    # (E[Σ̂⁻¹] > Σ⁻¹) and noisy weights cost efficiency. Charging half of the k(k+1)/2
    # covariance entries as lost degrees of freedom matches simulations from N = 4k up.
    nu = n_eff - len(pb.names) / k
    return st, M, nu / (nu - k * (k + 1) / 4)


def _covariance(pb: _Problem, st: _State, M: FloatArray, inflation: float) -> FloatArray:
    """Sandwich covariance of the parameters, with the residual covariance at the solution."""
    J = _whiten(pb, st, M)[1]
    A = J.T @ J
    d = np.sqrt(np.diag(A))
    bad = [n for n, di in zip(pb.names, d, strict=True) if di == 0]
    if not bad:
        lam, vec = np.linalg.eigh(A / np.outer(d, d))
        bad = [pb.names[i] for i in np.flatnonzero(vec[:, 0] ** 2 > 0.04)] if lam[0] < 1e-12 else []
    if bad:
        raise ObservabilityError(
            f"the data do not determine {', '.join(bad)}; record loads of more varied directions",
            unobservable=bad,
        )
    Jn = J.reshape(len(pb.fs), -1, J.shape[1])
    B = np.einsum("nic,ij,njd->cd", Jn, M @ _residual_cov(pb, st) @ M.T, Jn)
    A_inv = np.linalg.inv(A)
    return inflation * A_inv @ B @ A_inv


def estimate_alignment(
    wrench_in_sensor: ArrayLike,
    wrench_in_ref: ArrayLike,
    *,
    estimate_translation: bool = False,
    estimate_bias: bool = False,
    weights: ArrayLike | None = None,
    p_ref_sensor: ArrayLike | None = None,
    torque_scale: float | None = None,
    nominal_R: ArrayLike | None = None,
) -> AlignmentResult:
    """Estimate the pose ``T_ref_sensor`` that maps the sensor's wrenches onto the reference's.

    Model: ``wrench_in_ref ≈ transform_wrench(T_ref_sensor, wrench_in_sensor − bias)``.

    Args:
        wrench_in_sensor: (N, 6) sensor readings [N, N·m], torque about the sensor origin; or
            (N, 3) forces only (rotation only).
        wrench_in_ref: (N, 6) or (N, 3) the same loads in the reference frame, torque about
            its origin [N, N·m].
        estimate_translation: also fit ``p_ref_sensor`` from the torques (needs (N, 6) data
            with forces in at least two non-parallel directions).
        estimate_bias: also fit a constant sensor offset (in the sensor frame).
        weights: (N,) non-negative sample weights (inverse relative variances) [-].
        p_ref_sensor: (3,) known sensor origin in the reference [m] when not estimated;
            default zero (a common origin). If the origins differ by an unknown offset,
            estimate it or give forces only: a wrong offset biases the rotation.
        torque_scale: fixed length [m] the torque residuals are divided by. By default the
            residuals are weighted by the inverse of their estimated covariance (a full one
            from 4k samples on, else per axis).
        nominal_R: (3, 3) the rotation the mounting should have, for the sign check.

    Returns:
        An :class:`AlignmentResult`; check ``sign_report.ok`` and ``residual_rms``.

    Raises:
        ShapeError: wrong shapes, or the two inputs disagree.
        NonFiniteError: NaN or Inf in the inputs.
        InputError: translation requested from forces only, or bad weights.
        ObservabilityError: too few samples, or forces (and torques) along one direction only.
    """
    ws, wr, w = check_wrench_pairs(wrench_in_sensor, wrench_in_ref, weights)
    k = ws.shape[1]
    if estimate_translation and k == 3:
        raise InputError(
            "estimate_translation needs torques: give (N, 6) wrenches", field="wrench_in_sensor"
        )
    n_eff, need = int(np.count_nonzero(w > 0)), 3 if estimate_bias else 2
    if n_eff < need:
        raise ObservabilityError(
            f"need at least {need} samples with positive weight"
            f"{' with estimate_bias' if estimate_bias else ''}, got {n_eff}; record more loads",
            unobservable=["rotation"],
        )
    p0 = np.zeros(3)
    if p_ref_sensor is not None:
        p0 = as_float_array(p_ref_sensor, "p_ref_sensor", shape=(3,))
    ts, tr = (ws[:, 3:], wr[:, 3:]) if k == 6 else (None, None)
    pb = _Problem(ws[:, :3], wr[:, :3], ts, tr, w, estimate_translation, estimate_bias)
    L = 1.0  # first-pass torque scale: the ratio of torque to force magnitudes [m]
    if torque_scale is not None:
        L = positive(torque_scale, "torque_scale", unit="m")
    elif tr is not None:
        ratio = np.linalg.norm(pb.centred(tr) * np.sqrt(w)[:, None]) / np.linalg.norm(
            pb.centred(pb.fr) * np.sqrt(w)[:, None]
        )
        L = float(ratio) if np.isfinite(ratio) and ratio > 0 else 1.0
    _check_observable(pb, p0)
    sw = np.sqrt(w)[:, None]
    R, s = procrustes(pb.centred(pb.fs) * sw, pb.centred(pb.fr) * sw, proper=True)
    bf = pb.mean(pb.fs) - R.T @ pb.mean(pb.fr)
    st, M, inflation = _fit(pb, (R, p0, bf, np.zeros(3)), L, torque_scale is not None)
    cov = _covariance(pb, st, M, inflation)
    R, p, bf, bt = st
    bias = (np.concatenate([bf, bt]) if k == 6 else bf) if estimate_bias else None
    T = make_transform(R, p)
    res = wr - _apply(T, bias, ws)
    return AlignmentResult(
        R_ref_sensor=readonly(R, copy=True),
        p_ref_sensor=readonly(p, copy=True) if k == 6 or p_ref_sensor is not None else None,
        T_ref_sensor=readonly(T, copy=True),
        bias=None if bias is None else readonly(bias, copy=True),
        residual_rms=readonly(np.sqrt((w @ res**2) / w.sum())),
        residuals=readonly(res, copy=True),
        rotation_cov=readonly(cov[:3, :3], copy=True),
        covariance=readonly(cov, copy=True),
        parameter_names=pb.names,
        force_singular_values=readonly(s, copy=True),
        residual_cov=readonly(_residual_cov(pb, st)),
        n_samples=n_eff,
        sign_report=check_axis_signs(
            ws, shift_wrench(wr, p) if k == 6 else wr, nominal_R=nominal_R, threshold=0.5
        ),
    )

"""Calibrating collision thresholds on free motion: noise levels and the model-error envelope.

:func:`calibrate_thresholds` takes the estimates of a contact-free recording (free motion that
should include pauses at a few poses) and returns
:class:`~forcesense.sensorless.events.thresholds.CollisionThresholds`. ``"static"`` gives
θ_j = |mean_j| + k·σ_j, no motion terms (the fixed-threshold baseline). ``"dynamic"`` takes
the noise σ_j as the part of τ̂_j a 41-sample moving average removes, and the tightest envelope
of the smoothed |τ̂| by a linear programme, min Σ_j Σ_t φ_tj·c_j / max_t|τ̂_tj| subject to
φ_tj·c_j ≥ |τ̂_tj|, c ≥ 0, with ε and δ shared by all joints (they are properties of the model,
so every joint's data constrains them); then θ_j = k·σ_j + margin·c_j·φ_j (default k = 4,
margin = 2). The estimates may come from any
:class:`~forcesense.sensorless.estimation.protocol.TorqueEstimator`: its
:class:`~forcesense.sensorless.estimation.samples.ExternalTorqueSeries` (``run(recording)``)
with the recording, or per-sample estimates with their samples.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError, ShapeError
from forcesense.recording import Recording
from forcesense.robot.model import RobotModel
from forcesense.sensorless.estimation.samples import (
    ExternalTorqueEstimate,
    ExternalTorqueSeries,
    JointSample,
    joint_state,
    samples_of,
)
from forcesense.sensorless.events.thresholds import CollisionThresholds, ThresholdFeatures

__all__ = ["calibrate_thresholds"]


def _envelope(phi: FloatArray, y: FloatArray, per_joint: int, rows: int = 1500) -> FloatArray:
    """Tightest c ≥ 0 with φ_tj·c_j ≥ y_tj for all t, j (a linear programme, cutting planes).

    The first ``per_joint`` features have a coefficient per joint; the others one shared by
    all joints (the model's parameter errors). Each joint's mean threshold is weighed by
    1/max_t y_tj, so that all joints are fitted equally tightly.
    """
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n, nv, nf = phi.shape
    w = np.maximum(y.max(axis=0), 1e-12)
    col = np.empty((nv, nf), dtype=int)  # variable index of (joint, feature)
    col[:, :per_joint] = np.arange(nv * per_joint).reshape(nv, per_joint)
    col[:, per_joint:] = nv * per_joint + np.arange(nf - per_joint)
    nx = nv * per_joint + nf - per_joint
    scale = np.zeros(nx)
    np.maximum.at(scale, col.ravel(), phi.max(axis=0).ravel())
    used = scale > 1e-12
    scale[~used] = 1.0
    a = phi / w[None, :, None] / scale[col][None]  # (n, nv, nf), the rows of the programme
    b = y / w
    cost = np.zeros(nx)
    np.add.at(cost, col.ravel(), a.mean(axis=0).ravel())
    order = np.argsort(b, axis=0)
    sel = [np.unique(np.concatenate([order[-rows // 2 :, j], np.linspace(0, n - 1, rows // 2)
                                     .astype(int)])) for j in range(nv)]  # fmt: skip
    bounds = [(0.0, None) if u else (0.0, 0.0) for u in used]
    for _ in range(30):
        tj = np.concatenate([np.stack([r, np.full(len(r), j)], 1) for j, r in enumerate(sel)])
        vals = a[tj[:, 0], tj[:, 1]]  # (m, nf)
        m = len(tj)
        A = coo_matrix((-vals.ravel(), (np.repeat(np.arange(m), nf), col[tj[:, 1]].ravel())),
                       shape=(m, nx))  # fmt: skip
        res = linprog(cost, A_ub=A.tocsr(), b_ub=-b[tj[:, 0], tj[:, 1]], bounds=bounds)
        if res.status != 0:  # pragma: no cover - the constant column keeps it feasible
            raise InputError(f"threshold calibration failed: {res.message}", field="estimates")
        gap = b - np.einsum("njf,jf->nj", a, res.x[col])
        bad = gap > 1e-9
        if not bad.any():
            break
        for j in range(nv):
            idx = np.flatnonzero(bad[:, j])
            sel[j] = np.union1d(sel[j], idx[np.argsort(gap[idx, j])[-rows:]])
    return res.x[col] / scale[col]


def _moving_average(x: FloatArray, width: int) -> FloatArray:
    """Centred moving average of each column over ``width`` (odd) samples, edges held."""
    kernel, h = np.ones(width) / width, width // 2
    return np.stack([np.convolve(np.pad(c, h, mode="edge"), kernel, "valid") for c in x.T], 1)


def _event_noise(tau: FloatArray, average: float = 0.005, dt: float = 1e-3) -> FloatArray:
    """Robust std of τ̂, averaged over ``average`` [s], about its 0.5 s moving average."""
    from scipy.signal import lfilter

    a = np.exp(-dt / average) if average > 0 else 0.0
    smooth = lfilter([1 - a], [1, -a], tau - tau[0], axis=0) + tau[0]
    dev = smooth - _moving_average(smooth, 501)
    return np.asarray(1.4826 * np.median(np.abs(dev - np.median(dev, 0)), axis=0))


def calibrate_thresholds(
    estimates: ExternalTorqueSeries | Sequence[ExternalTorqueEstimate] | ArrayLike,
    samples: Recording | Sequence[JointSample] | None = None,
    robot: RobotModel | None = None,
    *,
    kind: str = "dynamic",
    k_sigma: float = 4.0,
    margin: float = 2.0,
    release_time: float = 0.05,
    joint_names: Sequence[str] | None = None,
) -> CollisionThresholds:
    """Calibrate thresholds from estimates recorded in free motion (no contact at all).

    Args:
        estimates: an estimator's series (``run(recording)``) or per-sample estimates
            (invalid ones are dropped), or (N, nv) τ̂ [N·m].
        samples: the recording or the joint samples they came from, one per estimate
            (``"dynamic"`` only; a recording's columns are matched to the joints by name).
        robot: nominal model for the model terms (and the joint names); None: base, |q̇|,
            |q̈| only.
        kind: ``"static"`` (|mean| + k_sigma·std) or ``"dynamic"`` (module docstring).
        k_sigma: noise multiplier [-].
        margin: factor (≥ 1) on the model-error envelope [-].
        release_time: the feature envelope's decay time [s].
        joint_names: names when no robot is given (default ``joint0, joint1, ...``).

    Raises:
        InputError: unknown kind, fewer than 100 samples, margin < 1, samples missing or of
            another length. ShapeError, NonFiniteError: bad arrays.
    """
    keep: list[bool] | np.ndarray | None = None
    if isinstance(estimates, ExternalTorqueSeries):
        keep = np.asarray(estimates.valid, dtype=bool)
        if robot is not None and estimates.joint_names != robot.joint_names:
            raise InputError(f"the estimates are of joints {estimates.joint_names}, the robot "
                             f"has {robot.joint_names}; run an estimator of this robot",
                             field="estimates")  # fmt: skip
        joint_names = joint_names or estimates.joint_names
        raw: object = np.where(keep[:, None], estimates.tau_ext, 0.0)  # invalid rows: unused
    else:
        objs = isinstance(estimates, Sequence) and len(estimates) > 0 and isinstance(
            estimates[0], ExternalTorqueEstimate)  # fmt: skip
        keep = [bool(e.valid) for e in estimates] if objs else None  # type: ignore[union-attr]
        raw = [e.tau_ext for e in estimates] if objs else estimates  # type: ignore[union-attr]
    tau = as_float_array(raw, "estimates", ndim=2)  # type: ignore[arg-type]
    nv = tau.shape[1]
    names = robot.joint_names if robot is not None else tuple(
        joint_names or (f"joint{i}" for i in range(nv)))  # fmt: skip
    if len(names) != nv:
        raise ShapeError(f"estimates have {nv} joints, the robot {len(names)}", field="estimates")
    if isinstance(samples, Recording):
        rec = samples if samples.joint_names == names else samples.reordered(names)
        samples = list(samples_of(rec))
    mask = np.ones(len(tau), dtype=bool) if keep is None else np.array(keep)
    if mask.sum() < 100:
        msg = f"calibration needs ≥ 100 valid free-motion samples, got {int(mask.sum())}"
        raise InputError(msg + "; record longer (seconds at 1 kHz)", field="estimates")
    k = positive(k_sigma, "k_sigma")
    noise, smooth_noise = _event_noise(tau[mask], 0.0), _event_noise(tau[mask])
    if kind == "static":
        base = np.abs(tau[mask].mean(0)) + k * tau[mask].std(0)
        return CollisionThresholds(names, np.maximum(base, 1e-9), kind="static", noise=noise,
                                   smooth_noise=smooth_noise)  # fmt: skip
    if kind != "dynamic":
        raise InputError(f"kind must be 'static' or 'dynamic', got {kind!r}", field="kind")
    if samples is None or len(samples) != len(tau):
        msg = "dynamic thresholds need the joint samples of the estimates, one per estimate"
        raise InputError(msg + " (the recording, or list(samples_of(recording)))",
                         field="samples")  # fmt: skip
    if positive(margin, "margin") < 1:
        raise InputError(f"margin must be ≥ 1, got {margin}", field="margin")
    feats = ThresholdFeatures(robot, positive(release_time, "release_time", unit="s"))
    phi = np.stack([feats(float(s.t), *joint_state(s, nv)).T.copy() for s in samples])[mask]
    tau = tau[mask]
    smooth = _moving_average(tau, 41)
    sigma = 1.4826 * np.median(np.abs(tau - smooth), axis=0) / np.sqrt(1 - 1 / 41)
    c = _envelope(phi, np.abs(smooth), per_joint=3)
    c *= margin  # the model-error bound must generalise to unseen speeds and poses
    c[:, 0] = np.maximum(c[:, 0] + k * sigma, 1e-9)
    return CollisionThresholds(names, c[:, 0], c[:, 1], c[:, 2], c[:, 3], c[:, 4],
                               release_time=release_time, kind="dynamic", noise=noise,
                               smooth_noise=smooth_noise)  # fmt: skip

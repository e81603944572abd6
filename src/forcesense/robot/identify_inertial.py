"""Joint identification of gains, friction and base inertial parameters (internal).

All joints are solved together. For every sample n and joint j the drive equation
``k_j·i_nj = Y_B(q_n, q̇_n, q̈_n)_j·β + F_j(q̇_nj)·θ_j`` is written with the measured current
as the output,

    i_nj = a_j·(Y_B,nj·β + F_nj·θ_j),      a_j = 1 / k_j,

and solved by weighted non-linear least squares (Levenberg–Marquardt, started from the convex
linear solve of the torque form ``k·i − F·θ − Y_B·β = 0``), so that the current noise sits in
the residual and not in a regressor (noise in a regressor biases least squares toward zero, an
error that the near-ambiguity between a joint's gain and its own inertials amplifies). Joint
rows are weighted by 1 / σ_j, σ_j the current residual scatter of joint j in a first pass.

The problem has a scale ambiguity: multiplying every k, θ and β by one factor changes nothing,
so currents alone cannot fix the torque scale. One reference fixes it: the gain of
``scale_joint`` is held at a known value (its nominal gain, or the value identified against the
nominal model's inertials, which ties the scale to the nominal model's mass distribution on
that joint); gains that are fixed anyway (torque signals) fix it already.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from forcesense._validate import FloatArray
from forcesense.errors import ObservabilityError
from forcesense.robot._lsq import LsqResult, solve

__all__ = ["InertialSolution", "JointBlock", "solve_inertial"]


@dataclass(frozen=True)
class JointBlock:
    """One joint's data for the joint solve.

    Attributes:
        signal: (n,) current [A] (or torque) of the joint.
        friction: (n, m) friction regressors F_j (columns s, q̇, Stribeck).
        rows: (n,) bool, samples used for this joint.
        gain: the fixed gain, or None when the gain is free.
        weight: 1 / σ_j [1/A].
        gain0, theta0: starting values (per-joint fit).
    """

    signal: FloatArray
    friction: FloatArray
    rows: np.ndarray
    gain: float | None
    weight: float
    gain0: float
    theta0: FloatArray


@dataclass(frozen=True)
class InertialSolution:
    """Gains (nv,), friction θ per joint, β, their covariance blocks and the joint residuals."""

    gains: FloatArray
    gains_std: FloatArray
    theta: tuple[FloatArray, ...]
    theta_cov: tuple[FloatArray, ...]
    gain_theta_cov: tuple[FloatArray, ...]
    beta: FloatArray
    beta_cov: FloatArray
    residuals: tuple[FloatArray, ...]
    condition_number: float
    inflation: float


def solve_inertial(
    blocks: Sequence[JointBlock],
    Yb: FloatArray,
    joint_names: Sequence[str],
    beta_names: Sequence[str],
    beta0: FloatArray,
) -> InertialSolution:
    """Solve the stacked problem (see the module docstring); Yb is (N, nv, r).

    Raises:
        ObservabilityError: the data leave some combination undetermined; the message names
            the parameters involved.
    """
    nv, r = len(blocks), Yb.shape[2]
    free = [j for j, b in enumerate(blocks) if b.gain is None]
    m = [b.friction.shape[1] for b in blocks]
    off = len(free) + np.concatenate([[0], np.cumsum(m)]).astype(int)
    p = len(free) + int(sum(m)) + r
    names = [f"gain[{joint_names[j]}]" for j in free]
    for j in range(nv):
        names += [f"friction{c}[{joint_names[j]}]" for c in range(m[j])]
    names += list(beta_names)
    rows = [b.rows for b in blocks]
    n_rows = [int(rw.sum()) for rw in rows]
    start = np.concatenate([[0], np.cumsum(n_rows)]).astype(int)
    w = np.array([b.weight for b in blocks])

    def unpack(x: FloatArray) -> tuple[FloatArray, list[FloatArray], FloatArray]:
        a = np.array([1.0 / b.gain if b.gain is not None else 0.0 for b in blocks])
        for idx, j in enumerate(free):
            a[j] = x[idx]
        return a, [x[off[j] : off[j] + m[j]] for j in range(nv)], x[p - r :]

    def residual(x: FloatArray) -> FloatArray:
        a, th, beta = unpack(x)
        out = np.empty(start[-1])
        for j, b in enumerate(blocks):
            model = Yb[rows[j], j, :] @ beta + b.friction[rows[j]] @ th[j]
            out[start[j] : start[j + 1]] = w[j] * (b.signal[rows[j]] - a[j] * model)
        return out

    def jacobian(x: FloatArray) -> FloatArray:
        a, th, beta = unpack(x)
        J = np.zeros((start[-1], p))
        for j, b in enumerate(blocks):
            sl = slice(start[j], start[j + 1])
            Yj, Fj = Yb[rows[j], j, :], b.friction[rows[j]]
            if b.gain is None:
                J[sl, free.index(j)] = -w[j] * (Yj @ beta + Fj @ th[j])
            J[sl, off[j] : off[j] + m[j]] = -w[j] * a[j] * Fj
            J[sl, p - r :] = -w[j] * a[j] * Yj
        return J

    # Start from the convex linear solve; the per-joint estimates only when it fails (they can
    # be far off when the nominal inertials are wrong, and Levenberg–Marquardt then crawls).
    x0 = _linear_start(blocks, Yb, free, off, m, p, r)
    if x0 is None:
        x0 = np.concatenate(
            [
                [1.0 / blocks[j].gain0 for j in free],
                *[np.asarray(b.theta0, float) for b in blocks],
                beta0,
            ]
        )
    _check_rank(jacobian(x0), residual(x0), names, p)
    x = least_squares(residual, x0, jac=jacobian, method="lm", x_scale="jac", max_nfev=500).x
    # Second pass: weight each joint by its own current residual scatter (weighted LS).
    res1 = residual(x)
    w = np.array([1.0 / max(_rms(res1[start[j] : start[j + 1]] / w[j]), 1e-12) for j in range(nv)])
    x = least_squares(residual, x, jac=jacobian, method="lm", x_scale="jac", max_nfev=500).x
    lin = _check_rank(jacobian(x), residual(x), names, p)
    cov = lin.cov
    a, th, beta = unpack(x)
    gains = 1.0 / a
    # k = 1/a: dk/da = −k²; θ and β are parameters themselves.
    gains_std = np.zeros(nv)
    theta_cov, cross, resid = [], [], []
    for j, b in enumerate(blocks):
        sl = slice(int(off[j]), int(off[j] + m[j]))
        theta_cov.append(cov[sl, sl])
        if b.gain is None:
            idx = free.index(j)
            gains_std[j] = gains[j] ** 2 * np.sqrt(cov[idx, idx])
            cross.append(-(gains[j] ** 2) * cov[idx, sl])
        else:
            cross.append(np.zeros(m[j]))
        # prediction − model in torque units: k·i − F·θ − Y·β
        resid.append(gains[j] * b.signal - b.friction @ th[j] - Yb[:, j, :] @ beta)
    return InertialSolution(
        gains,
        gains_std,
        tuple(th),
        tuple(theta_cov),
        tuple(cross),
        beta,
        cov[p - r :, p - r :],
        tuple(resid),
        lin.condition_number,
        lin.inflation,
    )


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else 0.0


def _linear_start(
    blocks: Sequence[JointBlock],
    Yb: FloatArray,
    free: list[int],
    off: np.ndarray,
    m: list[int],
    p: int,
    r: int,
) -> FloatArray | None:
    """Start values from the linear torque-form solve k·i − F·θ − Y·β = 0 (convex, unique).

    Noise in the current biases it slightly (the current is a regressor there), which the
    output-error refinement then removes; returns None when a gain comes out zero or non-finite.
    """
    A_parts, b_parts = [], []
    for j, blk in enumerate(blocks):
        rows = blk.rows
        w = blk.weight / abs(blk.gain0)  # 1 / torque residual scatter
        A = np.zeros((int(rows.sum()), p))
        if blk.gain is None:
            A[:, free.index(j)] = blk.signal[rows]
            rhs = np.zeros(len(A))
        else:
            rhs = -blk.gain * blk.signal[rows]
        A[:, off[j] : off[j] + m[j]] = -blk.friction[rows]
        A[:, p - r :] = -Yb[rows, j, :]
        A_parts.append(w * A)
        b_parts.append(w * rhs)
    x = solve(np.vstack(A_parts), np.concatenate(b_parts), inflate=False).x.copy()
    k = x[: len(free)]
    if not np.all(np.isfinite(k)) or np.any(k == 0):
        return None
    x[: len(free)] = 1.0 / k
    return x


def _check_rank(J: FloatArray, res: FloatArray, names: list[str], p: int) -> LsqResult:
    lin = solve(-J, res)
    if lin.rank < p:
        weight = np.sqrt(np.sum(lin.null_directions**2, axis=0))
        involved = [names[i] for i in np.flatnonzero(weight > 0.2 * weight.max())]
        raise ObservabilityError(
            "the recordings cannot separate "
            + ", ".join(involved[:12])
            + (" ..." if len(involved) > 12 else "")
            + f" ({p - lin.rank} undetermined "
            "combination(s)): record more varied motion (all joints, several speeds and "
            "postures), or identify without inertial parameters",
            unobservable=involved,
        )
    return lin

"""Paths of contact points: running median, local-linear smoothing, arc-length resampling.

The filters of a stroke (:class:`.strokes.Stroke`): :func:`running_median` removes outliers,
:func:`robust_smooth` (LOWESS over :func:`local_linear`) low-passes the points in time, and
:func:`resample_by_length` spaces them evenly along the path (also the $1 recognizer's
resampling, :mod:`.recognition`).
"""

from __future__ import annotations

import math

import numpy as np

from forcesense._validate import FloatArray

__all__ = ["local_linear", "resample_by_length", "robust_smooth", "running_median"]


def running_median(x: FloatArray, window: int) -> FloatArray:
    """Running median of (N, d) points over ``window`` samples (odd; ≤ 1: a copy).

    The window shrinks symmetrically at the ends, so the first and last points stay unbiased.
    """
    if window <= 1 or len(x) < 3:
        return x.copy()
    h = min(window // 2, (len(x) - 1) // 2)
    if h < 1:
        return x.copy()
    pad = np.concatenate([np.repeat(x[:1], h, 0), x, np.repeat(x[-1:], h, 0)])
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * h + 1, axis=0)  # (n, 3, w)
    med = np.median(win, axis=-1)
    # the ends: shrink the window symmetrically so the first/last points stay unbiased
    for i in range(h):
        med[i] = np.median(x[: 2 * i + 1], axis=0)
        med[-1 - i] = np.median(x[len(x) - 2 * i - 1 :], axis=0)
    return med


def local_linear(t: FloatArray, x: FloatArray, bandwidth: float,
                 weights: FloatArray | None = None) -> FloatArray:  # fmt: skip
    """Gaussian-kernel local-linear regression of x(t) evaluated at the sample times.

    A zero-phase low-pass for irregular sample times that does not pull the ends inwards.

    Args:
        t: (N,) increasing times [s].
        x: (N, d) the values.
        bandwidth: the kernel's std [s] (≤ 0, or fewer than 3 samples: a copy of x).
        weights: (N,) sample weights, or None.
    """
    if bandwidth <= 0 or len(t) < 3:
        return x.copy()
    out = np.empty_like(x)
    for s in range(0, len(t), 512):
        dt = t[None, :] - t[s : s + 512, None]  # (k, n)
        w = np.exp(-0.5 * (dt / bandwidth) ** 2)
        if weights is not None:
            w = w * weights[None, :]
        s0 = w.sum(1)
        s1 = (w * dt).sum(1)
        s2 = (w * dt * dt).sum(1)
        wx = w @ x
        wtx = (w * dt) @ x
        det = s0 * s2 - s1 * s1
        good = det > 1e-12 * np.maximum(s0 * s2, 1e-300)
        lin = (s2[:, None] * wx - s1[:, None] * wtx) / np.where(good, det, 1.0)[:, None]
        out[s : s + 512] = np.where(good[:, None], lin, wx / np.maximum(s0, 1e-300)[:, None])
    return out


def robust_smooth(t: FloatArray, x: FloatArray, bandwidth: float, iterations: int) -> FloatArray:
    """Local-linear smoothing with bisquare robustness iterations (Cleveland's LOWESS).

    After each pass, a sample whose distance from the smoothed path exceeds 4.685 robust
    standard deviations (s = 1.4826 × the median distance, at least 0.1 mm) gets weight 0,
    nearer ones (1 − u²)², u the distance over that bound; the smoother is rerun with these
    weights, so bursts of wrong points (a tracker briefly on another near-equal fit) stop
    dragging the path.

    Args:
        t: (N,) increasing times [s].
        x: (N, d) the points.
        bandwidth: the smoother's bandwidth [s] (:func:`local_linear`).
        iterations: the number of reweighting passes (0: plain local-linear).
    """
    S = local_linear(t, x, bandwidth)
    if bandwidth <= 0 or len(t) < 3:
        return S
    for _ in range(iterations):
        r = np.linalg.norm(x - S, axis=1)
        bound = 4.685 * max(1.4826 * float(np.median(r)), 1e-4)
        u = np.minimum(r / bound, 1.0)
        S = local_linear(t, x, bandwidth, (1.0 - u * u) ** 2 + 1e-12)
    return S


def resample_by_length(P: FloatArray, spacing: float | None, n: int | None = None) -> FloatArray:
    """Points equidistant along the polyline P (N, d): every ``spacing`` or ``n`` in all.

    Args:
        P: (N, d) the polyline's vertices.
        spacing: the step along the length (used when ``n`` is None; None: 1).
        n: the number of points, or None.

    A polyline of zero length gives its first point (``n`` times).
    """
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    L = float(s[-1])
    if L <= 0:
        return np.repeat(P[:1], n or 1, 0)
    if n is None:
        n = max(2, math.ceil(L / (spacing or 1.0)) + 1)
    keep = np.concatenate([[True], seg > 0])
    s, Q = s[keep], P[keep]
    si = np.linspace(0.0, L, n)
    return np.stack([np.interp(si, s, Q[:, k]) for k in range(P.shape[1])], axis=1)

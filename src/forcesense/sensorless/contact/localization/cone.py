"""The friction cone of a point contact: the cone-constrained least-squares force.

The force pushes into the surface (f·n_out ≤ 0) inside a friction cone |f_t| ≤ μ·|f_n|.
Where the unconstrained optimum f* of a point's fit (:mod:`.pointfit`) leaves the cone, the
constrained one minimizes (f − f*)ᵀ·A·(f − f*) over a polyhedral cone of 8 generators that
circumscribes the circular one, found exactly by enumerating its faces and edges
(:func:`cone_project`); :func:`cone_solve` is the whole fit at N points.
"""

from __future__ import annotations

import math

import numpy as np

from forcesense._validate import FloatArray
from forcesense.sensorless.contact.localization.pointfit import (
    LinkProblem,
    normal_equations,
    solve_sym3,
)

__all__ = ["CONE_EDGES", "cone_project", "cone_solve"]

CONE_EDGES = 8
"""Generators of the polyhedral friction cone."""


def cone_solve(
    P: LinkProblem, r: FloatArray, n: FloatArray, t: FloatArray, mu: float
) -> tuple[FloatArray, FloatArray]:
    """Cone-constrained least squares at N points: (χ² (N,), f (N, 3) [N]).

    Args:
        P: the link.
        r: (N, 3) offsets from the link origin, world [m].
        n: (N, 3) outward unit normals, world.
        t: (N, 2, 3) unit tangents, world.
        mu: friction coefficient [-].
    """
    A, b = normal_equations(P, r)
    f = solve_sym3(A, b)
    chi2 = float(P.tw @ P.tw) - np.einsum("ni,ni->n", b, f)
    fn = np.einsum("ni,ni->n", f, n)
    ft2 = np.einsum("ni,ni->n", f, f) - fn**2
    out = np.flatnonzero((fn > 0) | (ft2 > (mu * fn) ** 2))
    if len(out):
        fc, extra = cone_project(A[out], f[out], n[out], t[out], mu)
        f[out] = fc
        chi2[out] += extra
    return np.maximum(chi2, 0.0), f


def cone_project(
    A: FloatArray, fs: FloatArray, n: FloatArray, t: FloatArray, mu: float
) -> tuple[FloatArray, FloatArray]:
    """Minimize (f − f*)ᵀ·A·(f − f*) over the friction cone: (f (N, 3), its cost (N,)).

    The cone is spanned by g_k = −n + μ'·(cos θ_k·t1 + sin θ_k·t2), θ_k = 2πk/m, μ' =
    μ/cos(π/m) (its faces touch the circular cone). Outside the cone the optimum lies on a
    face (two adjacent generators, both coefficients ≥ 0), on an edge (one generator) or at
    the apex; all are evaluated and the lowest cost kept. ``A`` holds the (N, 6) upper
    triangles of the symmetric matrices.
    """
    m = CONE_EDGES if mu > 0 else 1
    theta = 2 * np.pi * np.arange(m) / m
    mu_c = mu / math.cos(math.pi / m) if mu > 0 else 0.0
    cs = mu_c * np.stack([np.cos(theta), np.sin(theta)], axis=1)  # (m, 2)
    g = -n[:, None, :] + np.matmul(cs, t)  # (N, m, 3)
    gx, gy, gz = g[..., 0], g[..., 1], g[..., 2]
    a00, a01, a02, a11, a12, a22 = (A[:, k, None] for k in range(6))
    Agx = a00 * gx + a01 * gy + a02 * gz
    Agy = a01 * gx + a11 * gy + a12 * gz
    Agz = a02 * gx + a12 * gy + a22 * gz
    gAg = gx * Agx + gy * Agy + gz * Agz
    fx, fy, fz = fs[:, 0, None], fs[:, 1, None], fs[:, 2, None]
    gAf = Agx * fx + Agy * fy + Agz * fz
    fAf = (a00 * fx * fx + a11 * fy * fy + a22 * fz * fz
           + 2 * (a01 * fx * fy + a02 * fx * fz + a12 * fy * fz))[:, 0]  # fmt: skip
    lam = np.maximum(gAf, 0.0) / gAg  # edges (λ = 0: the apex)
    gain = lam * gAf
    rows = np.arange(len(fs))
    best = np.argmax(gain, axis=1)
    f_best = lam[rows, best, None] * g[rows, best]
    gain_best = gain[rows, best]
    if m > 1:
        k2 = np.roll(np.arange(m), -1)
        h11, h22 = gAg, gAg[:, k2]
        h12 = gx * Agx[:, k2] + gy * Agy[:, k2] + gz * Agz[:, k2]
        gAf2 = gAf[:, k2]
        det = h11 * h22 - h12**2
        ok = det > 1e-12 * h11 * h22
        det = np.where(ok, det, 1.0)
        l1 = (h22 * gAf - h12 * gAf2) / det
        l2 = (h11 * gAf2 - h12 * gAf) / det
        face_gain = np.where(ok & (l1 >= 0) & (l2 >= 0), l1 * gAf + l2 * gAf2, -1.0)
        fb = np.argmax(face_gain, axis=1)
        use = face_gain[rows, fb] > gain_best
        ff = l1[rows, fb, None] * g[rows, fb] + l2[rows, fb, None] * g[rows, k2[fb]]
        f_best = np.where(use[:, None], ff, f_best)
        gain_best = np.where(use, face_gain[rows, fb], gain_best)
    return f_best, np.maximum(fAf - gain_best, 0.0)

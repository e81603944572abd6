"""The search over pairs of surface points behind :func:`.multicontact.localize_two_contacts`.

Per pair of candidate links (proximal a, distal b; :class:`CandidateLink` from
:func:`candidate_links`): seeds on the distal link from the joints beyond the proximal one
(:func:`distal_seeds`), joint scans of every sample of one link against fixed points of the
other (:class:`PairSearch`: a lower bound screens, the best pairs get both friction cones
exactly by block coordinate descent) and a Levenberg–Marquardt refinement of the best pair on
the mesh triangles (:func:`refine_pair`). The method is described in
:mod:`.multicontact`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forcesense._validate import FloatArray
from forcesense.sensorless.contact.localization.cone import cone_project
from forcesense.sensorless.contact.localization.localizer import ContactLocalizer
from forcesense.sensorless.contact.localization.pointfit import (
    link_kinematics,
    link_problems,
    solve_sym3,
)
from forcesense.sensorless.contact.localization.refine import clamp_to_triangle
from forcesense.sensorless.contact.localization.surface import surface_tangents
from forcesense.spatial import skew

__all__ = ["CandidateLink", "PairSearch", "candidate_links", "distal_seeds", "refine_pair"]

_SCREEN = 48  # pairs per scan made exact (both cones) after the lower-bound screening
_LM_ITERATIONS = 6  # joint refinement steps
_CONE_SWEEPS = 8  # block coordinate descent sweeps over (f1, f2)
_COARSE = 0.03  # spacing of the coarse cover of the distal link among the seeds [m]
_UT = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))  # 3 × 3 upper triangle


@dataclass(frozen=True, eq=False)
class CandidateLink:
    """One candidate link at this configuration: its samples, world axes.

    Built by :func:`candidate_links`; m is the number of equations (nv torques, + 6 with a
    base wrench).
    """

    name: str
    depth: int  # joints moving it (1..nv)
    B: FloatArray  # (m, 6) whitened [J_v; J_ω]ᵀ (base rows included)
    J0: FloatArray  # (6, nv)
    R: FloatArray
    o: FloatArray
    points: FloatArray  # (N, 3) link frame
    r: FloatArray  # (N, 3) offsets from the link origin, world
    n: FloatArray  # (N, 3) outward normals, world
    t: FloatArray  # (N, 2, 3) tangents, world
    M: FloatArray  # (N, m, 3) M(r) = B_v + B_ω·S(r)
    ok: np.ndarray  # (N,) touchable


def _upper(A: FloatArray) -> FloatArray:
    return A[(slice(None), *_UT)]


def _in_cone(f: FloatArray, n: FloatArray, mu: float) -> np.ndarray:
    fn = np.einsum("ni,ni->n", f, n)
    ft2 = np.einsum("ni,ni->n", f, f) - fn**2
    return (fn <= 0) & (ft2 <= (mu * fn) ** 2 + 1e-18)


def _cone_min(A: FloatArray, g: FloatArray, n: FloatArray, t: FloatArray, mu: float) -> FloatArray:
    """Minimum over the cone of (f − g)ᵀ·A·(f − g) for (N, 3, 3) A; g itself where inside."""
    out = ~_in_cone(g, n, mu)
    f = g.copy()
    if out.any():
        f[out] = cone_project(_upper(A[out]), g[out], n[out], t[out], mu)[0]
    return f


def _pair_fit(
    M1: FloatArray, M2: FloatArray, tw: FloatArray, n1: FloatArray, t1: FloatArray,
    n2: FloatArray, t2: FloatArray, mu: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Both cones exactly for K pairs: (χ² (K,), f (K, 6) [N]) by block coordinate descent."""
    M = np.concatenate([M1, M2], axis=2)
    A = np.matmul(M.transpose(0, 2, 1), M)
    A += 1e-10 * np.trace(A, axis1=1, axis2=2)[:, None, None] * np.eye(6)
    b = np.einsum("kvi,v->ki", M, tw)
    A11, A12, A22 = A[:, :3, :3], A[:, :3, 3:], A[:, 3:, 3:]
    f = np.linalg.solve(A, b[:, :, None])[:, :, 0]
    f1, f2 = f[:, :3], f[:, 3:]
    inside = _in_cone(f1, n1, mu) & _in_cone(f2, n2, mu)
    if not inside.all():
        o = ~inside
        a11, a12, a22 = A11[o], A12[o], A22[o]
        b1, b2 = b[o, :3], b[o, 3:]
        g2 = f2[o]
        g1 = f1[o]
        for _ in range(_CONE_SWEEPS):
            r1 = b1 - np.einsum("kij,kj->ki", a12, g2)
            g1 = _cone_min(a11, np.linalg.solve(a11, r1[:, :, None])[:, :, 0], n1[o], t1[o], mu)
            r2 = b2 - np.einsum("kji,kj->ki", a12, g1)
            g2 = _cone_min(a22, np.linalg.solve(a22, r2[:, :, None])[:, :, 0], n2[o], t2[o], mu)
        f = f.copy()
        f[o, :3], f[o, 3:] = g1, g2
    e = tw[None] - np.einsum("kvi,ki->kv", M, f)
    return np.einsum("kv,kv->k", e, e), f


def _lower_bounds(M_fixed: FloatArray, M: FloatArray, MtM: FloatArray, Mtw: FloatArray,
                  tw: FloatArray) -> FloatArray:  # fmt: skip
    """Unconstrained joint χ² (F, N) of F fixed points with N others each (a lower bound).

    It bounds the cone-constrained χ² from below.

    With Q an orthonormal basis of a fixed contact's M_f (P = I − Q·Qᵀ projects its force
    out), each pair is a 3-unknown fit: min over f of |P·τ_w − P·M·f|², normal matrix
    MᵀM − (QᵀM)ᵀ(QᵀM) and right side Mᵀτ_w − (QᵀM)ᵀ·Qᵀτ_w (``MtM``, ``Mtw`` precomputed).
    """
    Q = np.linalg.qr(M_fixed)[0]  # (F, m, 3)
    QM = np.matmul(Q.transpose(0, 2, 1)[:, None], M[None])  # (F, N, 3, 3)
    Qt = np.einsum("fvi,v->fi", Q, tw)
    A = MtM[None] - np.matmul(QM.transpose(0, 1, 3, 2), QM)
    b = Mtw[None] - np.einsum("fnki,fk->fni", QM, Qt)
    A = A[(slice(None), slice(None), *_UT)]
    A[..., [0, 3, 5]] += 1e-10 * np.maximum(A[..., [0, 3, 5]].sum(axis=-1), 1e-30)[..., None]
    F, N = A.shape[:2]
    f = solve_sym3(A.reshape(F * N, 6), b.reshape(F * N, 3)).reshape(F, N, 3)
    chi2 = float(tw @ tw) - np.einsum("fi,fi->f", Qt, Qt)[:, None] - np.einsum("fni,fni->fn", b, f)
    return np.maximum(chi2, 0.0)


def _spread_pick(score: FloatArray, points: FloatArray, k: int, radius: float) -> list[int]:
    """Up to k lowest-score finite indices at least ``radius`` [m] apart."""
    picked: list[int] = []
    for i in np.argsort(score):
        if not math.isfinite(score[i]) or len(picked) == k:
            break
        if all(np.linalg.norm(points[i] - points[j]) >= radius for j in picked):
            picked.append(int(i))
    return picked


def _coarse(points: FloatArray, ok: np.ndarray, cell: float) -> list[int]:
    """One touchable sample per cube of edge ``cell`` [m] (the first in each)."""
    idx = np.flatnonzero(ok)
    if not len(idx):
        return []
    key = np.floor((points[idx] - points[idx].min(axis=0)) / cell).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    return [int(i) for i in idx[np.sort(first)]]


class PairSearch:
    """The search over the samples of one (proximal, distal) pair of links."""

    def __init__(self, a: CandidateLink, b: CandidateLink, tw: FloatArray, mu: float) -> None:
        self.a, self.b, self.tw, self.mu = a, b, tw, mu
        self.seen: dict[tuple[int, int], tuple[float, FloatArray]] = {}

    def scan(self, fixed: list[int], fixed_is_a: bool) -> None:
        """Score every touchable sample of the other link against each fixed point."""
        a, b = self.a, self.b
        other = b if fixed_is_a else a
        cand = np.flatnonzero(other.ok)
        if not len(cand) or not fixed:
            return
        M_other = other.M[cand]
        M_fix = a.M if fixed_is_a else b.M
        MtM = np.matmul(M_other.transpose(0, 2, 1), M_other)
        Mtw = np.einsum("nvi,v->ni", M_other, self.tw)
        lb = np.concatenate([
            _lower_bounds(M_fix[fixed[k : k + 32]], M_other, MtM, Mtw, self.tw).ravel()
            for k in range(0, len(fixed), 32)])  # fmt: skip
        fi = np.repeat(np.asarray(fixed), len(cand))
        oi = np.tile(cand, len(fixed))
        n_top = min(len(lb), _SCREEN + 4 * len(fixed))
        top = np.argpartition(lb, n_top - 1)[:n_top]
        ia, ib = (fi[top], oi[top]) if fixed_is_a else (oi[top], fi[top])
        chi2, f = _pair_fit(a.M[ia], b.M[ib], self.tw, a.n[ia], a.t[ia], b.n[ib], b.t[ib],
                            self.mu)  # fmt: skip
        for i, j, c, ff in zip(ia, ib, chi2, f, strict=True):
            self.seen[(int(i), int(j))] = (float(c), ff)

    def best(self, k: int) -> list[tuple[int, int]]:
        """The k pairs (sample of a, sample of b) with the lowest χ² seen so far."""
        return sorted(self.seen, key=lambda key: self.seen[key][0])[:k]


def candidate_links(
    localizer: ContactLocalizer, names: list[str], q: FloatArray, L: FloatArray,
    tau: FloatArray, base: tuple[FloatArray, FloatArray] | None,
) -> tuple[list[CandidateLink], FloatArray]:  # fmt: skip
    """The candidate links at q with their samples in world axes, and the whitened τ_w (m,).

    Args:
        localizer: its sampling and clearance.
        names: the candidate links.
        q: (nv,) configuration [rad].
        L: (nv, nv) the whitening (Lᵀ·L = Σ_τ⁻¹).
        tau: (nv,) external torques [N·m].
        base: (D, D·W_base) of a base F/T wrench (:func:`.localization.pointfit.base_equations`)
            or None.
    """
    robot = localizer.robot
    ids = [robot.frame_id(name) for name in names]
    J0, R, o = link_kinematics(robot.model, robot.model.createData(), q, ids)
    probs = link_problems(names, J0, L, L @ tau, R, o, base)
    out = []
    for k, (name, P) in enumerate(zip(names, probs, strict=True)):
        s = localizer.sampling[name]
        cols = np.flatnonzero(np.linalg.norm(J0[k], axis=0) > 1e-12)
        depth = int(cols.max()) + 1 if len(cols) else 0
        r = s.points @ R[k].T
        M = P.B[None, :, :3] + np.matmul(P.B[None, :, 3:], skew(r))
        ok = (np.ones(len(r), dtype=bool) if localizer.clearance is None
              else robot.touchable(q, name, s.points, localizer.clearance))  # fmt: skip
        out.append(CandidateLink(name, depth, P.B, J0[k], R[k], o[k], s.points, r,
                                 s.normals @ R[k].T, s.tangents @ R[k].T, M, ok))  # fmt: skip
    return out, probs[0].tw


def distal_seeds(a: CandidateLink, b: CandidateLink, L: FloatArray, tau: FloatArray, mu: float,
                 k: int, radius: float) -> list[int]:  # fmt: skip
    """Link b's samples that best fit the joints beyond link a alone, plus a coarse cover.

    Args:
        a: the proximal link.
        b: the distal link.
        L: (nv, nv) the whitening.
        tau: (nv,) external torques [N·m].
        mu: friction coefficient [-].
        k: best samples kept, at least ``radius`` [m] apart.
        radius: their spacing [m].
    """
    nv = len(tau)
    rows = np.arange(a.depth, nv)
    cov = np.linalg.inv(L.T @ L)[np.ix_(rows, rows)]
    Ls = np.linalg.inv(np.linalg.cholesky(cov))
    Bs = Ls @ b.J0[:, rows].T  # (|rows|, 6)
    tws = Ls @ tau[rows]
    M = Bs[None, :, :3] + np.matmul(Bs[None, :, 3:], skew(b.r))  # (N, |rows|, 3)
    A = np.matmul(M.transpose(0, 2, 1), M)
    A += (1e-9 * max(float(np.trace(Bs.T @ Bs)), 1e-30)) * np.eye(3)
    g = np.linalg.solve(A, np.einsum("nvi,v->ni", M, tws)[:, :, None])[:, :, 0]
    f = _cone_min(A, g, b.n, b.t, mu)
    e = tws[None] - np.einsum("nvi,ni->nv", M, f)
    chi2 = np.where(b.ok, np.einsum("nv,nv->n", e, e), np.inf)
    seeds = _spread_pick(chi2, b.points, k, radius)
    return list(dict.fromkeys(seeds + _coarse(b.points, b.ok, _COARSE)))


def _triangle_starts(localizer: ContactLocalizer, link: CandidateLink, i: int) -> tuple:
    """The sample's triangle and those sharing a vertex with it, near the sample.

    Returns (faces, origins, axes, b2, c2, uv) of the triangles (link frame).
    """
    s = localizer.sampling[link.name]
    tri = s.triangles
    j = int(s.faces[i])
    nb = tri.index[tri.ptr[j] : tri.ptr[j + 1]]
    a0, E, b2, c2 = tri.origin[nb], tri.axes[nb], tri.b2[nb], tri.c2[nb]
    uv = clamp_to_triangle(np.einsum("kmi,ki->km", E, link.points[i] - a0), b2, c2)
    keep = np.linalg.norm(a0 + np.einsum("km,kmi->ki", uv, E) - link.points[i], axis=1)
    k = keep <= localizer.sampling.spacing
    return nb[k], a0[k], E[k], b2[k], c2[k], uv[k]


def refine_pair(
    localizer: ContactLocalizer, q: FloatArray, a: CandidateLink, b: CandidateLink, i: int,
    j: int, f: FloatArray, tw: FloatArray,
) -> tuple[float, tuple, tuple] | None:  # fmt: skip
    """Levenberg–Marquardt on (f1, point 1, f2, point 2), the points on the mesh triangles.

    Each point moves on a triangle near its sample (every pair of such triangles at once);
    at the result both cones and the clearance decide.

    Args:
        localizer: its sampling, friction and clearance.
        q: (nv,) configuration [rad].
        a: the proximal link.
        b: the distal link.
        i: the sample of a.
        j: the sample of b.
        f: (6,) the pair's forces [f1; f2] [N].
        tw: (m,) the whitened equations' right side.

    Returns:
        (χ², (p_a, n_a, f1), (p_b, n_b, f2)): link-frame points, world normals, forces; None
        when no refined pair is touchable.
    """
    fa, a0, Ea, ba, ca, uva = _triangle_starts(localizer, a, i)
    fb, b0, Eb, bb, cb, uvb = _triangle_starts(localizer, b, j)
    if not (len(fa) and len(fb)):
        return None
    ka, kb = np.repeat(np.arange(len(fa)), len(fb)), np.tile(np.arange(len(fb)), len(fa))
    Ta, Tb = Ea[ka] @ a.R.T, Eb[kb] @ b.R.T  # (K, 2, 3) in-plane axes, world
    ra0, rb0 = a0[ka] @ a.R.T, b0[kb] @ b.R.T
    u1, u2 = uva[ka], uvb[kb]
    f1, f2 = np.tile(f[:3], (len(ka), 1)), np.tile(f[3:], (len(ka), 1))
    Bva, Bwa, Bvb, Bwb = a.B[:, :3], a.B[:, 3:], b.B[:, :3], b.B[:, 3:]

    def model(f1: FloatArray, u1: FloatArray, f2: FloatArray, u2: FloatArray) -> tuple:
        M1 = Bva + np.matmul(Bwa, skew(ra0 + np.einsum("km,kmi->ki", u1, Ta)))
        M2 = Bvb + np.matmul(Bwb, skew(rb0 + np.einsum("km,kmi->ki", u2, Tb)))
        e = tw - np.einsum("kvi,ki->kv", M1, f1) - np.einsum("kvi,ki->kv", M2, f2)
        return e, M1, M2

    e, M1, M2 = model(f1, u1, f2, u2)
    cost = np.einsum("kv,kv->k", e, e)
    lm = np.full(len(ka), 1e-3)
    for _ in range(_LM_ITERATIONS):
        D1 = np.einsum("vi,kmi->kvm", Bwa, np.cross(Ta, f1[:, None, :]))
        D2 = np.einsum("vi,kmi->kvm", Bwb, np.cross(Tb, f2[:, None, :]))
        J = np.concatenate([M1, D1, M2, D2], axis=2)  # (K, m, 10): −de/dx
        H = np.matmul(J.transpose(0, 2, 1), J)
        g = np.einsum("kvi,kv->ki", J, e)
        diag = np.diagonal(H, axis1=1, axis2=2) + 1e-12
        step = np.linalg.solve(H + lm[:, None, None] * diag[:, None, :] * np.eye(10),
                               g[:, :, None])[:, :, 0]  # fmt: skip
        n1, n2 = f1 + step[:, :3], f2 + step[:, 5:8]
        v1 = clamp_to_triangle(u1 + step[:, 3:5], ba[ka], ca[ka])
        v2 = clamp_to_triangle(u2 + step[:, 8:], bb[kb], cb[kb])
        ne, nM1, nM2 = model(n1, v1, n2, v2)
        new = np.einsum("kv,kv->k", ne, ne)
        ok = new < cost
        f1, f2 = np.where(ok[:, None], n1, f1), np.where(ok[:, None], n2, f2)
        u1, u2 = np.where(ok[:, None], v1, u1), np.where(ok[:, None], v2, u2)
        e = np.where(ok[:, None], ne, e)
        M1, M2 = np.where(ok[:, None, None], nM1, M1), np.where(ok[:, None, None], nM2, M2)
        cost, lm = np.where(ok, new, cost), np.where(ok, lm * 0.3, lm * 10.0)
    pa = a0[ka] + np.einsum("km,kmi->ki", u1, Ea[ka])
    pb = b0[kb] + np.einsum("km,kmi->ki", u2, Eb[kb])
    na = localizer.sampling[a.name].mesh.normals[fa[ka]] @ a.R.T
    nb = localizer.sampling[b.name].mesh.normals[fb[kb]] @ b.R.T
    chi2, fc = _pair_fit(M1, M2, tw, na, surface_tangents(na), nb, surface_tangents(nb),
                         localizer.friction)  # fmt: skip
    if localizer.clearance is not None:
        robot = localizer.robot
        hidden = ~(robot.touchable(q, a.name, pa, localizer.clearance)
                   & robot.touchable(q, b.name, pb, localizer.clearance))  # fmt: skip
        chi2[hidden] = np.inf
    k = int(np.argmin(chi2))
    if not math.isfinite(chi2[k]):
        return None
    return float(chi2[k]), (pa[k], na[k], fc[k, :3]), (pb[k], nb[k], fc[k, 3:])

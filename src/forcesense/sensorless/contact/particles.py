"""The particles of the contact tracker: points on mesh triangles and their batched score.

:class:`LinkSurfaces` holds the candidate links' surface samples and mesh triangles as one
indexed set and puts points back on them (:meth:`LinkSurfaces.snap`: the nearest sample of
the same link, then the closest point of that sample's triangle, :class:`TriangleSet`);
:func:`score_particles` scores every contact hypothesis (link, point, normal) at once: the
whitened least-squares force of a point contact, projected onto the friction cone, and its
χ² (:mod:`.tracking` explains how they are used).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from forcesense._validate import FloatArray
from forcesense.sensorless.contact.localization.surface import SurfaceSampling
from forcesense.spatial import cross, skew

__all__ = ["LinkSurfaces", "TriangleSet", "score_particles"]

IntArray = NDArray[np.int64]
_OFFSET = 1000.0  # [m] x shift between links in the joint k-d tree of all samples


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.einsum("...i,...i->...", a, b)


class TriangleSet:
    """Triangles (F, 3, 3) with what :meth:`closest` needs, precomputed.

    Attributes:
        a: (F, 3) first vertices. ab, ac, bc: (F, 3) edge vectors [m].
        n: (F, 3) unit normals ab × ac (not oriented). G: (F, 2, 2) the inverse Gram
            matrices of (ab, ac).
    """

    def __init__(self, tri: FloatArray) -> None:
        self.a = tri[:, 0]
        self.ab, self.ac = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
        self.bc = tri[:, 2] - tri[:, 1]
        n = cross(self.ab, self.ac)
        self.n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        d00, d01, d11 = _dot(self.ab, self.ab), _dot(self.ab, self.ac), _dot(self.ac, self.ac)
        den = np.maximum(d00 * d11 - d01 * d01, 1e-300)
        # barycentric (v, w) of a point x in the plane: [v, w] = G·[(x − a)·ab, (x − a)·ac]
        self.G = (
            np.stack([np.stack([d11, -d01], 1), np.stack([-d01, d00], 1)], 1) / den[:, None, None]
        )

    def closest(self, face: IntArray, p: FloatArray) -> FloatArray:
        """Closest points (N, 3) of triangles ``face`` (N,) to points p (N, 3)."""
        a, ab, ac, n = self.a[face], self.ab[face], self.ac[face], self.n[face]
        d = p - a
        d -= _dot(d, n)[:, None] * n
        vw = np.einsum("nij,nj->ni", self.G[face], np.stack([_dot(d, ab), _dot(d, ac)], 1))
        # outside: clamp the barycentric coordinates (a point of the triangle near the
        # projection; the particles are within a sample spacing of the triangle)
        vw = np.maximum(vw, 0.0)
        total = np.maximum(vw.sum(axis=1), 1.0)
        vw /= total[:, None]
        return a + vw[:, :1] * ab + vw[:, 1:] * ac


class LinkSurfaces:
    """Every candidate link's samples and mesh triangles, concatenated (global indices).

    Args:
        sampling: the surface samples.
        links: the candidate links (their order gives the link indices).

    Attributes:
        points: (S, 3) the samples, each in its link's frame [m].
        link: (S,) each sample's link index.
        face: (S,) each sample's triangle (global index).
        triangles: the :class:`TriangleSet` of all links' triangles (link frames).
        face_normals: (F, 3) the triangles' unit normals, oriented like the samples' outward
            normals (link frames).
    """

    def __init__(self, sampling: SurfaceSampling, links: Sequence[str]) -> None:
        pts, nrm, lk, tri, faces = [], [], [], [], []
        face_base = 0
        for i, name in enumerate(links):
            s = sampling[name]
            pts.append(s.points)
            nrm.append(s.normals)
            lk.append(np.full(len(s), i))
            faces.append(s.faces + face_base)
            V, F = s.mesh.vertices, s.mesh.faces
            tri.append(np.stack([V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]], axis=1))
            face_base += len(F)
        self.points = np.vstack(pts)
        normals = np.vstack(nrm)
        self.link = np.concatenate(lk).astype(np.int64)
        self.face = np.concatenate(faces).astype(np.int64)
        self.triangles = TriangleSet(np.vstack(tri))  # (total faces, 3, 3)
        self.face_normals = self.triangles.n.copy()
        # orient triangle normals like the samples' (outward) normals
        flip = np.zeros(len(self.face_normals), dtype=bool)
        flip[self.face] = _dot(self.face_normals[self.face], normals) < 0
        self.face_normals[flip] *= -1.0
        shifted = self.points.copy()
        shifted[:, 0] += _OFFSET * self.link
        self._tree = cKDTree(shifted)

    def snap(self, link: IntArray, p: FloatArray) -> tuple[FloatArray, IntArray]:
        """Put link-frame points back on their link's mesh: (points (N, 3) [m], triangles (N,)).

        Args:
            link: (N,) each point's link index.
            p: (N, 3) the points, each in its link's frame [m].
        """
        shifted = p.copy()
        shifted[:, 0] += _OFFSET * link
        _, k = self._tree.query(shifted)
        face = self.face[np.asarray(k, dtype=np.int64)]
        return self.triangles.closest(face, p), face


def score_particles(
    B: FloatArray, R: FloatArray, tw: FloatArray, link: IntArray, points: FloatArray,
    normals: FloatArray, friction: float,
) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Per-particle χ² (P,) and cone-projected forces (P, 3) [N, world], one batch.

    With r the particle's offset from its link origin (world axes) and M(r) = B_v + B_ω·S(r),
    f* = argmin_f |τ_w − M·f|² (a damped 3 × 3 normal equation) is projected onto the cone
    {−f·n = s ≥ 0, |f_t| ≤ μ·s}; χ² = |τ_w − M·f|² at the projected force (an upper bound of
    the cone-constrained optimum, exact where f* lies in the cone).

    Args:
        B: (nl, nv, 6) L·J0ᵀ of each candidate link (whitened [J_v; J_ω]ᵀ).
        R: (nl, 3, 3) R_world_link of each candidate link.
        tw: (nv,) the whitened torques τ_w = L·τ_ext.
        link: (P,) each particle's link index into ``B`` and ``R``.
        points: (P, 3) the particles' points, link frame [m].
        normals: (P, 3) their outward unit normals, link frame.
        friction: friction coefficient μ ≥ 0 [-].
    """
    Rp = R[link]
    r = np.einsum("pij,pj->pi", Rp, points)
    n = np.einsum("pij,pj->pi", Rp, normals)
    Bp = B[link]
    Bv, Bw = Bp[:, :, :3], Bp[:, :, 3:]
    M = Bv + np.matmul(Bw, skew(r))  # (P, nv, 3)
    Mt = M.transpose(0, 2, 1)
    A = np.matmul(Mt, M)
    A += (1e-12 * np.trace(A, axis1=1, axis2=2) + 1e-300)[:, None, None] * np.eye(3)
    b = np.matmul(Mt, tw)
    f = np.linalg.solve(A, b[:, :, None])[:, :, 0]
    # project onto the cone {−f·n = s ≥ 0, |f_t| ≤ μ·s}
    s = -_dot(f, n)
    ft = f + s[:, None] * n
    tt = np.linalg.norm(ft, axis=1)
    mu = friction
    out = tt > mu * s
    if out.any():
        ca = 1.0 / math.sqrt(1.0 + mu * mu)
        sa = mu * ca
        length = np.maximum(s * ca + tt * sa, 0.0)
        unit = ft / np.maximum(tt, 1e-300)[:, None]
        fc = -(length * ca)[:, None] * n + (length * sa)[:, None] * unit
        f = np.where(out[:, None], fc, f)
    e = tw - np.matmul(M, f[:, :, None])[:, :, 0]
    return _dot(e, e), f

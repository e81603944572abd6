"""Collision surface meshes of a robot's links, in the link frame, and queries on them.

:class:`LinkMesh` (triangles, outward normals, areas), :func:`convex_hull`, and the distance
queries every level shares: :func:`point_mesh_distance` (is a contact point on its link?),
:func:`closest_points_on_mesh` (snap points onto the surface) and :func:`outward_normal`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError

__all__ = [
    "ConvexHull",
    "LinkMesh",
    "closest_points_on_mesh",
    "convex_hull",
    "load_mesh_file",
    "merge_meshes",
    "outward_normal",
    "point_mesh_distance",
]


@dataclass(frozen=True)
class LinkMesh:
    """A triangle mesh of a link's collision surface, expressed in the link frame.

    Attributes:
        link: the link (Pinocchio body frame) name.
        vertices: (V, 3) vertex positions in the link frame [m].
        faces: (F, 3) vertex indices of each triangle.
        normals: (F, 3) outward unit normals of the triangles, in the link frame.
        areas: (F,) triangle areas [m²].
    """

    link: str
    vertices: FloatArray
    faces: np.ndarray
    normals: FloatArray
    areas: FloatArray

    @property
    def area(self) -> float:
        """Total surface area [m²]."""
        return float(self.areas.sum())

    def sample_surface(self, n: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """Return ``n`` points uniformly on the surface and their normals (link frame)."""
        if not len(self.faces):
            raise InputError(f"link {self.link} has an empty mesh", field="link")
        tri = rng.choice(len(self.faces), size=n, p=self.areas / self.areas.sum())
        u, v = rng.random(n), rng.random(n)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        a, b, c = (self.vertices[self.faces[tri, k]] for k in range(3))
        return a + u[:, None] * (b - a) + v[:, None] * (c - a), self.normals[tri]


@dataclass(frozen=True, eq=False)
class ConvexHull:
    """A link's convex hull in its frame: planes n·x + d ≤ 0 inside, and a bounding sphere.

    Attributes:
        normals: (H, 3) outward unit normals of the hull's planes (link frame).
        offsets: (H,) their offsets d [m].
        center: (3,) bounding-sphere centre [m]. radius: its radius [m].
    """

    normals: FloatArray
    offsets: FloatArray
    center: FloatArray
    radius: float

    def outside_distance(self, points: FloatArray) -> FloatArray:
        """Return max_k (n_k·x + d_k) of (N, 3) points (link frame), (N,) [m].

        Negative inside the hull; outside, at most the Euclidean distance to it.
        """
        return np.asarray(np.max(points @ self.normals.T + self.offsets, axis=1))


def convex_hull(mesh: LinkMesh) -> ConvexHull | None:
    """The convex hull of a mesh, or None for a flat or degenerate one."""
    from scipy.spatial import ConvexHull as _Qhull
    from scipy.spatial import QhullError

    try:
        eq = _Qhull(mesh.vertices).equations
    except QhullError:
        return None
    center = 0.5 * (mesh.vertices.min(axis=0) + mesh.vertices.max(axis=0))
    radius = float(np.linalg.norm(mesh.vertices - center, axis=1).max())
    arrays = [np.ascontiguousarray(a) for a in (eq[:, :3], eq[:, 3], center)]
    for a in arrays:
        a.setflags(write=False)
    return ConvexHull(arrays[0], arrays[1], arrays[2], radius)


def merge_meshes(link: str, parts: list[tuple[FloatArray, np.ndarray]]) -> LinkMesh:
    """Merge (vertices, faces) parts into one :class:`LinkMesh` with normals and areas."""
    verts, faces, offset = [], [], 0
    for v, f in parts:
        verts.append(v)
        faces.append(f + offset)
        offset += len(v)
    vertices = np.vstack(verts) if verts else np.zeros((0, 3))
    tris = np.vstack(faces).astype(np.int64) if faces else np.zeros((0, 3), dtype=np.int64)
    if len(tris):
        a, b, c = (vertices[tris[:, k]] for k in range(3))
        cross = np.cross(b - a, c - a)
        norm = np.linalg.norm(cross, axis=1)
        keep = norm > 1e-16
        tris, cross, norm = tris[keep], cross[keep], norm[keep]
        normals = cross / norm[:, None]
        areas = 0.5 * norm
    else:
        normals, areas = np.zeros((0, 3)), np.zeros(0)
    for arr in (vertices, tris, normals, areas):
        arr.setflags(write=False)
    return LinkMesh(link, vertices, tris, normals, areas)


def load_mesh_file(path: str, scale: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Load a mesh file (STL, DAE, OBJ, ... through coal/assimp) as (vertices, faces)."""
    import coal

    try:
        bvh = coal.MeshLoader().load(path, np.asarray(scale, dtype=float))
    except Exception as exc:  # coal raises generic errors for unreadable files
        raise InputError(f"cannot load mesh {path}: {exc}", field="mesh") from None
    vertices = np.array(bvh.vertices(), dtype=float).reshape(-1, 3)
    faces = np.array(
        [[t[0], t[1], t[2]] for t in (bvh.tri_indices(i) for i in range(bvh.num_tris))],
        dtype=np.int64,
    ).reshape(-1, 3)
    if len(faces):
        # Orient the triangles outward: a closed surface wound outward has positive volume.
        a, b, c = (vertices[faces[:, k]] - vertices.mean(axis=0) for k in range(3))
        if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
            faces = faces[:, ::-1].copy()
    return vertices, faces


def point_mesh_distance(point: FloatArray, vertices: FloatArray, faces: np.ndarray) -> float:
    """Distance [m] from a point to a triangle mesh (all triangles at once, vectorized).

    Per triangle: the distance to its plane when the projection falls inside it, else the
    distance to the nearest of its three edges (segments); the minimum over triangles.
    """
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d_plane = np.einsum("ij,ij->i", point - a, n)
    proj = point - d_plane[:, None] * n
    inside = np.ones(len(a), dtype=bool)
    seg = np.full(len(a), np.inf)
    for p0, p1 in ((a, b), (b, c), (c, a)):
        e = p1 - p0
        inside &= np.einsum("ij,ij->i", np.cross(e, proj - p0), n) >= 0
        t = np.clip(np.einsum("ij,ij->i", point - p0, e) / np.einsum("ij,ij->i", e, e), 0, 1)
        seg = np.minimum(seg, np.linalg.norm(point - (p0 + t[:, None] * e), axis=1))
    return float(np.min(np.where(inside, np.abs(d_plane), seg), initial=np.inf))


def closest_points_on_mesh(mesh: LinkMesh, points: ArrayLike) -> tuple[FloatArray, np.ndarray]:
    """The closest point on ``mesh`` to each of ``points`` (link frame [m]) and its face index.

    Brute force over all triangles (vectorized; fine for the few hundred faces of a
    collision mesh): per triangle, the projection on its plane when it falls inside, else the
    nearest point of its three edges.

    Raises:
        InputError: an empty mesh; points not of shape (3,) or (N, 3), or not finite.
    """
    P = as_float_array(points, "points", ndim=(1, 2))
    single = P.ndim == 1
    P = P.reshape(-1, 3) if P.shape[-1] == 3 else P
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"points must have shape (3,) or (N, 3), got {P.shape}", field="points")
    if not len(mesh.faces):
        raise InputError(f"link {mesh.link} has an empty mesh", field="mesh")
    V, F = mesh.vertices, np.asarray(mesh.faces)
    a = V[F[:, 0]]
    e0, e1 = V[F[:, 1]] - a, V[F[:, 2]] - a
    d00, d01, d11 = (np.einsum("fj,fj->f", p, q) for p, q in ((e0, e0), (e0, e1), (e1, e1)))
    d22 = d00 - 2 * d01 + d11
    den = d00 * d11 - d01 * d01
    ok = den > 1e-12 * np.maximum(d00 * d11, 1e-300)  # degenerate faces: only their edges
    safe = np.where(ok, den, 1.0)
    aa = np.einsum("fj,fj->f", a, a)
    ae0, ae1 = np.einsum("fj,fj->f", a, e0), np.einsum("fj,fj->f", a, e1)
    out = np.empty_like(P)
    face = np.empty(len(P), dtype=np.int64)
    for s in range(0, len(P), 512):
        x = P[s : s + 512]
        vv = np.einsum("kj,kj->k", x, x)[:, None] - 2 * x @ a.T + aa  # |x − a|²
        v0 = x @ e0.T - ae0  # (x − a)·e0
        v1 = x @ e1.T - ae1
        beta = (d11 * v0 - d01 * v1) / safe
        gamma = (d00 * v1 - d01 * v0) / safe
        inside = ok & (beta >= 0) & (gamma >= 0) & (beta + gamma <= 1)
        # squared distance to the plane point a + β·e0 + γ·e1 (inside) or to the three edges
        dp = vv - beta * v0 - gamma * v1
        best = np.where(inside, dp, np.inf)
        kind = np.zeros(best.shape, dtype=np.int8)
        par = np.zeros(best.shape)
        w2 = v1 - v0 - d01 + d00  # (x − b)·(c − b)
        ww = vv - 2 * v0 + d00  # |x − b|²
        for code, dot, ee, base in ((1, v0, d00, vv), (2, v1, d11, vv), (3, w2, d22, ww)):
            t = np.clip(dot / np.maximum(ee, 1e-30), 0.0, 1.0)
            dq = base - 2 * t * dot + t * t * ee
            better = dq < best
            best = np.where(better, dq, best)
            kind = np.where(better, code, kind)
            par = np.where(better, t, par)
        j = np.argmin(best, axis=1)
        r = np.arange(len(x))
        kj, tj, fa, f0, f1 = kind[r, j], par[r, j], a[j], e0[j], e1[j]
        q = fa + beta[r, j, None] * f0 + gamma[r, j, None] * f1
        q = np.where((kj == 1)[:, None], fa + tj[:, None] * f0, q)
        q = np.where((kj == 2)[:, None], fa + tj[:, None] * f1, q)
        q = np.where((kj == 3)[:, None], fa + f0 + tj[:, None] * (f1 - f0), q)
        out[s : s + 512] = q
        face[s : s + 512] = j
    if single:
        return out[0], face[:1]
    return out, face


def outward_normal(mesh: LinkMesh, points: ArrayLike) -> FloatArray:
    """The mean outward normal (link frame, unit) of the faces closest to ``points``.

    A good ``outward`` hint for :meth:`Stroke.planar` where the link origin is not inside the
    link.

    Raises:
        InputError: as :func:`closest_points_on_mesh`; normals that cancel out.
    """
    _, face = closest_points_on_mesh(mesh, points)
    n = np.asarray(mesh.normals)[face].sum(axis=0)
    norm = float(np.linalg.norm(n))
    if norm < 1e-9:
        raise InputError(
            "the closest faces' normals cancel out; no outward direction", field="points"
        )
    return n / norm

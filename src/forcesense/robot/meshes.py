"""Collision surface meshes of a robot's links, in the link frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import InputError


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

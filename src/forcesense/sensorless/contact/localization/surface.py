"""Surface samples of the links' collision meshes, for the contact fits (link frame).

:class:`SurfaceSampling` samples every candidate link's mesh once: area-regular points about
``spacing`` apart (:class:`LinkSurfaceSamples`) with their outward normals and tangents, the
mesh triangles' plane frames (:class:`TriangleFrames`, on which refined points move) and every
link's convex hull (the clearance test of :class:`.localizer.ContactLocalizer`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from forcesense._validate import FloatArray, readonly
from forcesense.errors import InputError
from forcesense.robot.meshes import ConvexHull, LinkMesh, convex_hull
from forcesense.robot.model import RobotModel
from forcesense.spatial import cross

__all__ = [
    "DEFAULT_SPACING",
    "IntArray",
    "LinkSurfaceSamples",
    "SurfaceSampling",
    "TriangleFrames",
    "check_link_names",
    "surface_tangents",
    "triangle_frames",
]

DEFAULT_SPACING = 0.01
IntArray = NDArray[np.int64]


def surface_tangents(normals: FloatArray) -> FloatArray:
    """(N, 2, 3) unit tangents (t1, t2) with (t1, t2, n) right-handed, for (N, 3) normals."""
    axis = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    t1 = cross(normals, axis)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return np.stack([t1, cross(normals, t1)], axis=1)


def _subdivision(k: int) -> FloatArray:
    """Barycentric centroids (k², 3) of the k² equal sub-triangles of a triangle."""
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    up, down = i + j <= k - 1, i + j <= k - 2
    uv = np.vstack([np.c_[i[up] + 1 / 3, j[up] + 1 / 3],
                    np.c_[i[down] + 2 / 3, j[down] + 2 / 3]]) / k  # fmt: skip
    return np.c_[1 - uv.sum(axis=1), uv]


def _sample_mesh(mesh: LinkMesh, spacing: float) -> tuple[FloatArray, IntArray]:
    """Area-regular points about ``spacing`` apart on a mesh, and the triangle of each.

    Every triangle is split into equal sub-triangles of edge ≤ spacing/3 (dense candidates,
    one per sub-triangle centroid, each standing for the same area); a grid of cubes of edge
    ``spacing`` then keeps, in each cube, the candidate nearest the cube's area centroid.
    Deterministic: no random numbers.
    """
    V, F = mesh.vertices, mesh.faces
    a, b, c = (V[F[:, k]] for k in range(3))
    edges = [np.linalg.norm(x - y, axis=1) for x, y in ((b, a), (c, b), (a, c))]
    ks = np.clip(np.ceil(np.max(edges, axis=0) / (spacing / 3.0)), 1, 200).astype(np.int64)
    points, weights, faces = [], [], []
    for k in np.unique(ks):
        sel = np.flatnonzero(ks == k)
        bary = _subdivision(int(k))
        tri = np.stack([a[sel], b[sel], c[sel]], axis=1)  # (n, 3, 3)
        points.append(np.einsum("mk,nkd->nmd", bary, tri).reshape(-1, 3))
        weights.append(np.repeat(mesh.areas[sel] / k**2, len(bary)))
        faces.append(np.repeat(sel, len(bary)))
    P, w, fi = np.vstack(points), np.concatenate(weights), np.concatenate(faces)
    cell = np.floor((P - P.min(axis=0)) / spacing).astype(np.int64)
    span = cell.max(axis=0) + 1  # one key per cube, in the cubes' lexicographic order
    key = (cell[:, 0] * span[1] + cell[:, 1]) * span[2] + cell[:, 2]
    order = np.argsort(key, kind="stable")  # by cube, then by candidate
    sorted_key = key[order]
    start = np.flatnonzero(np.r_[True, sorted_key[1:] != sorted_key[:-1]])
    size = np.diff(np.r_[start, len(P)])
    inverse = np.empty(len(P), np.int64)  # each candidate's cube
    inverse[order] = np.repeat(np.arange(len(start)), size)
    n_cells = len(start)
    area = np.bincount(inverse, w, n_cells).astype(np.float64)
    moments = [np.bincount(inverse, w * P[:, d], n_cells).astype(np.float64) for d in range(3)]
    centroid = np.stack(moments, axis=1) / area[:, None]
    dist = np.linalg.norm(P - centroid[inverse], axis=1)[order]
    # per cube, the candidate nearest its centroid (the first such: the lowest index)
    nearest = np.flatnonzero(dist == np.repeat(np.minimum.reduceat(dist, start), size))
    cube = inverse[order][nearest]
    first = order[nearest[np.r_[True, cube[1:] != cube[:-1]]]]
    return P[first], fi[first]


@dataclass(frozen=True, eq=False)
class TriangleFrames:
    """Each triangle's plane frame (link frame) and its neighbours (sharing a vertex).

    A point on triangle j is ``origin[j] + uv·axes[j]`` with uv in the triangle (0, b2[j],
    c2[j]) (:func:`~forcesense.sensorless.contact.localization.refine.clamp_to_triangle`); the
    continuous refinements move contact points that way.
    """

    origin: FloatArray  # (F, 3) first vertex a [m]
    axes: FloatArray  # (F, 2, 3) e1 = (b − a)/|b − a|, e2 = n × e1
    b2: FloatArray  # (F, 2) b in (e1, e2) coordinates [m]
    c2: FloatArray  # (F, 2) c in (e1, e2) coordinates [m]
    ptr: IntArray  # (F + 1,) neighbours of triangle j: index[ptr[j]:ptr[j + 1]]
    index: IntArray


def triangle_frames(mesh: LinkMesh) -> TriangleFrames:
    """Plane frames and vertex-sharing neighbours of a mesh's triangles (read-only arrays)."""
    V, F, n = mesh.vertices, mesh.faces, mesh.normals
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1 = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    e2 = cross(n, e1)
    axes = np.stack([e1, e2], axis=1)
    b2, c2 = np.einsum("fmi,fi->fm", axes, b - a), np.einsum("fmi,fi->fm", axes, c - a)
    # triangles sharing a vertex: (triangle × vertex incidence) times its transpose
    rows = np.repeat(np.arange(len(F)), 3)
    incidence = sparse.csr_matrix((np.ones(len(rows)), (rows, F.ravel())), (len(F), len(V)))
    adj = (incidence @ incidence.T).tocsr()
    adj.sort_indices()
    ptr, index = adj.indptr.astype(np.int64), adj.indices.astype(np.int64)
    arrays = (a, axes, b2, c2, ptr, index)
    return TriangleFrames(*(readonly(x) for x in arrays))


@dataclass(frozen=True, eq=False)
class LinkSurfaceSamples:
    """Sample points on one link's surface, link frame (arrays read-only).

    Attributes:
        link: the link (Pinocchio body frame).
        points: (N, 3) points on the surface [m].
        normals: (N, 3) outward unit normals (of the mesh triangle each point lies on) [-].
        tangents: (N, 2, 3) two unit tangents per point, (t1, t2, n) right-handed [-].
        faces: (N,) index of the mesh triangle of each point.
        mesh: the link's :class:`LinkMesh` (refined points move on its triangles).
        triangles: the :class:`TriangleFrames` of the mesh's triangles.
    """

    link: str
    points: FloatArray
    normals: FloatArray
    tangents: FloatArray
    faces: IntArray
    mesh: LinkMesh
    triangles: TriangleFrames = field(repr=False)

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True, eq=False)
class SurfaceSampling:
    """Per-link surface samples (points and outward normals, link frame), built once.

    Build it with :meth:`from_robot`; pass it to :func:`localize_contact` or
    :class:`ContactLocalizer`.

    Attributes:
        spacing: the target distance between neighbouring samples [m].
        links: link name → :class:`LinkSurfaceSamples`, in the order asked for.
        robot_name: the robot the samples come from.
        hulls: link name → :class:`ConvexHull` (link frame) of every link of the robot with a
            collision mesh, sampled or not (:attr:`occluders`): a candidate contact point must
            stay clear of the other links.
    """

    spacing: float
    links: Mapping[str, LinkSurfaceSamples]
    robot_name: str
    hulls: Mapping[str, ConvexHull]

    @classmethod
    def from_robot(
        cls, robot: RobotModel, links: Iterable[str] | None = None, *,
        spacing: float = DEFAULT_SPACING,
    ) -> SurfaceSampling:  # fmt: skip
        """Sample the collision meshes of ``links`` (default: every link with a mesh).

        Args:
            robot: the model (loaded with its meshes).
            links: the links to sample.
            spacing: target distance between neighbouring samples [m], in [2 mm, 10 cm];
                1 cm gives 400–1700 points per Panda link.

        Raises:
            InputError: bad spacing; a link without a collision mesh or not in the robot; no
                links.
        """
        ok = isinstance(spacing, int | float) and 2e-3 <= spacing <= 0.1
        if not ok:
            raise InputError(
                f"spacing must be a number in [0.002, 0.1] m, got {spacing!r}", field="spacing"
            )
        meshes = {k: m for k, m in robot.link_meshes.items() if len(m.faces)}
        names = list(meshes) if links is None else check_link_names(links, "links")
        if not names:
            raise InputError("no links to sample; give at least one", field="links")
        out: dict[str, LinkSurfaceSamples] = {}
        for name in names:
            robot.frame_id(name)
            if name not in meshes:
                raise InputError(
                    f"link {name!r} has no collision mesh to sample (links with one: "
                    f"{', '.join(meshes)})",
                    field="links",
                )
            mesh = meshes[name]
            P, fi = _sample_mesh(mesh, float(spacing))
            n = mesh.normals[fi]
            out[name] = LinkSurfaceSamples(
                name, readonly(P), readonly(n, copy=True), readonly(surface_tangents(n)),
                readonly(fi), mesh, triangle_frames(mesh),
            )  # fmt: skip
        hulls = {k: h for k, m in meshes.items() if (h := convex_hull(m)) is not None}
        return cls(float(spacing), MappingProxyType(out), robot.name, MappingProxyType(hulls))

    @property
    def link_names(self) -> tuple[str, ...]:
        """The sampled links."""
        return tuple(self.links)

    @property
    def occluders(self) -> tuple[str, ...]:
        """The links whose convex hulls a candidate point must stay clear of."""
        return tuple(self.hulls)

    def __getitem__(self, link: str) -> LinkSurfaceSamples:
        if link not in self.links:
            raise InputError(
                f"link {link!r} is not in the sampling (it has {', '.join(self.links)})",
                field="links",
            )
        return self.links[link]

    @property
    def n_points(self) -> int:
        """Total number of samples over all links."""
        return sum(len(s) for s in self.links.values())


def check_link_names(links: Iterable[str] | str, field: str) -> list[str]:
    """``links`` (one name or several) as a list of distinct link names.

    Args:
        links: a link name or an iterable of them.
        field: the argument's name, for the error.

    Raises:
        InputError: something that is not a string, or a name given twice.
    """
    items = [links] if isinstance(links, str) else list(links)
    if not all(isinstance(x, str) for x in items):
        raise InputError(f"{field} must be link names (strings), got {items!r}", field=field)
    if len(set(items)) != len(items):
        raise InputError(f"{field} lists a link twice: {items!r}", field=field)
    return items

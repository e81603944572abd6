"""Contact localization on the robot's own surface from external joint torques (one contact).

**Model.** A single point force f [N] (world axes; the force the environment applies to the
robot, ``docs/conventions.md``) at a point c of link i shows in the joints as

    τ_ext = J_pᵀ·f,   J_p = J_v − S(r)·J_ω,   so   τ_ext = J_vᵀ·f + J_ωᵀ·(r × f)

with [J_v; J_ω] the link's frame Jacobian (6 × nv) in Pinocchio's LOCAL_WORLD_ALIGNED axes at
the link origin and r = R_world_link·c_link the point's offset from that origin in world axes
[m] (the same J_p as :func:`.contact.contact_jacobian` and ``RobotModel.point_jacobian``). The
torques see only the wrench at the link origin, [f; r × f]: every point on the force's line of
action gives the same τ_ext. The surface picks the point: the contact is where that line
*enters* the link, the force pushing into the surface (f·n_out ≤ 0, n_out the normal of the
mesh triangle) inside a friction cone |f_t| ≤ μ·|f_n|; the exit point, where the line leaves
the link, fails that test. A point inside another link's convex hull (links overlap at the
joints), on a face a neighbour covers or in the seam right next to it (closer than
``clearance``) cannot be touched and is no candidate.

**Method** (:class:`ContactLocalizer`, :func:`localize_contact`). Each link's surface is
sampled once (:class:`SurfaceSampling`: area-regular points about ``spacing`` apart with their
outward normals, link frame; every link's convex hull for the clearance test). Per call, with
the torques whitened by the noise (Lᵀ·L = Σ_τ⁻¹, τ_w = L·τ_ext, B = L·[J_v; J_ω]ᵀ =
[B_v, B_ω], nv × 6), for every sample point of a link at once:

    M(r) = B_v + B_ω·S(r) = B_v + Σ_k r_k·X_k,   A(r) = Mᵀ·M,   b(r) = Mᵀ·τ_w,
    f* = A⁻¹·b,   χ²(r) = |τ_w|² − bᵀ·f* = min over f of |τ_w − M(r)·f|²

(X_k = B_ω·S(e_k), so A is quadratic and b linear in r: a few 3 × 3 blocks per link and call,
then closed-form 3 × 3 inverses). Where f* leaves the friction cone, the cone-constrained
optimum, min over f in the cone of χ²(r) + (f − f*)ᵀ·A·(f − f*), is found exactly for a
polyhedral cone of 8 generators (circumscribing the circular one) by enumerating its faces
and edges: the optimum lies on a face (2 × 2 normal equations with both coefficients ≥ 0), on
an edge or at the apex. The unconstrained χ² bounds the constrained one from below, so only
the samples that can still matter (within 50 of the best over all links) get the cone and
clearance tests. The best samples of each link that can compete (``candidates``, kept 3
spacings apart) are then refined continuously, all in one batch: Levenberg–Marquardt on
(f, the point's coordinates on one mesh triangle), for the sample's triangle and each
triangle sharing a vertex with it, the point kept on its triangle; at the result the
cone-constrained χ² (with that triangle's normal) and the clearance decide, and a refined
point replaces the sample only where it lowers χ².

**Choosing the link.** Links are compared by the Akaike score χ² + 2·p, p = min(5, rank
J_link) the number of contact parameters (force and surface point) the torques can fit: a
link moved by fewer than 5 joints fits the torques with fewer effective parameters, so its
χ² is not directly comparable (on the Panda, link 4 would otherwise lose a fifth of its
contacts to link 5). Each link's probability is its Akaike weight, exp(−score/2) normalized
over the candidates (equal priors). ``margin`` is the score difference to the runner-up and
``point_spread`` how far from the answer the link's samples reach that fit about as well
(χ² within 6 of its best sample).

**Observability caveat.** The torques give nv equations, and only the joints before the link
see it: a contact on link i (joints 1..i) determines the wrench [f; r × f] (a line of action
and the force along it) only when i ≥ 6 (6 independent equations); on the Panda's link 5 the
five equations still fix the point up to a few discrete solutions, on link 4 a curve of
points fits exactly, and links 1–3 cannot be localized at all (their axes meet at the
shoulder). A force whose line passes near the next joint's axis leaves that joint's torque
within noise (a push along the normal of a link that is a cylinder about its own joint axis,
like the Panda's link 7, does so exactly), and links i and i+1 may both fit. Such cases show
as a low ``link_probability``, a small ``margin`` or a large ``point_spread``
(:attr:`ContactLocalization.ambiguous`): the answer is then one of several near-equal fits,
and the caller should report the ambiguity rather than act on the point. Accuracy scales
with |f|/σ_τ: a 5 mm error at 20 N is a 0.1 N·m moment.

**Base F/T sensor** (``localize(..., base_wrench=...)``). A 6-axis sensor under the base
measures, once compensated for the robot's own gravity and dynamics, the contact's wrench at
the base origin, world axes: W_base = [f; c × f] = [[I, 0], [S(o), I]]·[f; r × f] with c = o + r
the contact point (``docs/conventions.md``: the wrench the environment applies to the robot).
Its six equations, whitened by the sensor noise (D = diag(1/σ)), are stacked under the
torques' (B and τ_w get nv + 6 rows) and enter the same batched fit, cone, refinement and
link choice unchanged: the full wrench, so the line of action and the force along it, is
seen whatever the link, p = 5 for every link, and links 1–4 localize as well as the distal
ones (the surface still picks the entry point on the line). χ² then counts both sets of
residuals.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray
from scipy import sparse
from scipy.stats import chi2 as _chi2_dist

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.robot.meshes import ConvexHull, LinkMesh, convex_hull
from forcesense.robot.model import RobotModel
from forcesense.sensorless.contact.wrench import _noise
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate

__all__ = [
    "DEFAULT_BASE_NOISE",
    "DEFAULT_CLEARANCE",
    "DEFAULT_SPACING",
    "ContactLocalization",
    "ContactLocalizer",
    "LinkFit",
    "LinkSurfaceSamples",
    "SurfaceSampling",
    "localize_contact",
]

DEFAULT_SPACING = 0.01
DEFAULT_CLEARANCE = 0.003
DEFAULT_BASE_NOISE = (0.1, 0.01)  # std of a base F/T sensor's (force [N], moment [N·m])
_CONE_EDGES = 8  # generators of the polyhedral friction cone
_SPREAD_CHI2 = 6.0  # χ² margin of the samples that "fit about as well" (95 % for 2 dof)
_LM_ITERATIONS = 5
_POOL = 40  # lowest-χ² samples per link among which the candidates are picked
_FIRST = 64  # samples per link made exact (cone, occlusion) before the others are bounded
_RELEVANT = 50.0  # χ² above the best sample beyond which a sample is no candidate
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
# S(e_k): the skew matrices of the unit vectors, S(r) = Σ_k r_k·S(e_k)
_SKEW_E = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]], [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                    [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=float)  # fmt: skip
_SYM = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))  # upper triangle of a 3 × 3


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross products a × b over the last axis of (..., 3) arrays (cheaper than np.cross)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _tangents(normals: FloatArray) -> FloatArray:
    """(N, 2, 3) unit tangents (t1, t2) with (t1, t2, n) right-handed, for (N, 3) normals."""
    axis = np.eye(3)[np.argmin(np.abs(normals), axis=1)]
    t1 = _cross(normals, axis)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return np.stack([t1, _cross(normals, t1)], axis=1)


# ------------------------------------------------------------------------------ sampling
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
    _, inverse = np.unique(cell, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    n_cells = int(inverse.max()) + 1
    area = np.bincount(inverse, w, n_cells).astype(np.float64)
    moments = [np.bincount(inverse, w * P[:, d], n_cells).astype(np.float64) for d in range(3)]
    centroid = np.stack(moments, axis=1) / area[:, None]
    dist = np.linalg.norm(P - centroid[inverse], axis=1)
    order = np.lexsort((np.arange(len(P)), dist, inverse))
    first = order[np.r_[True, inverse[order][1:] != inverse[order][:-1]]]
    return P[first], fi[first]


@dataclass(frozen=True, eq=False)
class _Triangles:
    """Each triangle's plane frame (link frame) and its neighbours (sharing a vertex)."""

    origin: FloatArray  # (F, 3) first vertex a [m]
    axes: FloatArray  # (F, 2, 3) e1 = (b − a)/|b − a|, e2 = n × e1
    b2: FloatArray  # (F, 2) b in (e1, e2) coordinates [m]
    c2: FloatArray  # (F, 2) c in (e1, e2) coordinates [m]
    ptr: IntArray  # (F + 1,) neighbours of triangle j: index[ptr[j]:ptr[j + 1]]
    index: IntArray


def _triangles(mesh: LinkMesh) -> _Triangles:
    """Plane frames and vertex-sharing neighbours of a mesh's triangles."""
    V, F, n = mesh.vertices, mesh.faces, mesh.normals
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    e1 = (b - a) / np.linalg.norm(b - a, axis=1, keepdims=True)
    e2 = _cross(n, e1)
    axes = np.stack([e1, e2], axis=1)
    b2, c2 = np.einsum("fmi,fi->fm", axes, b - a), np.einsum("fmi,fi->fm", axes, c - a)
    # triangles sharing a vertex: (triangle × vertex incidence) times its transpose
    rows = np.repeat(np.arange(len(F)), 3)
    incidence = sparse.csr_matrix((np.ones(len(rows)), (rows, F.ravel())), (len(F), len(V)))
    adj = (incidence @ incidence.T).tocsr()
    adj.sort_indices()
    ptr, index = adj.indptr.astype(np.int64), adj.indices.astype(np.int64)
    return _Triangles(_ro(a), _ro(axes), _ro(b2), _ro(c2), _ro(ptr), _ro(index))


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
    """

    link: str
    points: FloatArray
    normals: FloatArray
    tangents: FloatArray
    faces: IntArray
    mesh: LinkMesh
    _triangles: _Triangles = field(repr=False)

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

    The convex hull of every link of the robot with a collision mesh (sampled or not) is kept
    too (:attr:`occluders`): a candidate contact point must stay clear of the other links.
    """

    spacing: float
    links: Mapping[str, LinkSurfaceSamples]
    robot_name: str
    _hulls: Mapping[str, ConvexHull]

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
        names = list(meshes) if links is None else _as_names(links, "links")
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
                name, _ro(P), _ro(n.copy()), _ro(_tangents(n)), _ro(fi), mesh, _triangles(mesh)
            )
        hulls = {k: h for k, m in meshes.items() if (h := convex_hull(m)) is not None}
        return cls(float(spacing), MappingProxyType(out), robot.name, MappingProxyType(hulls))

    @property
    def link_names(self) -> tuple[str, ...]:
        """The sampled links."""
        return tuple(self.links)

    @property
    def occluders(self) -> tuple[str, ...]:
        """The links whose convex hulls a candidate point must stay clear of."""
        return tuple(self._hulls)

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


def _as_names(links: Iterable[str] | str, field: str) -> list[str]:
    items = [links] if isinstance(links, str) else list(links)
    if not all(isinstance(x, str) for x in items):
        raise InputError(f"{field} must be link names (strings), got {items!r}", field=field)
    if len(set(items)) != len(items):
        raise InputError(f"{field} lists a link twice: {items!r}", field=field)
    return items


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class LinkFit:
    """The best point contact found on one link (arrays read-only).

    Attributes:
        link: the link.
        chi2: weighted residual χ² = |L·(τ_ext − J_pᵀ·f)|² at the best point [-] (plus
            |D·(W_base − [f; c × f])|² with a base wrench); inf when every sample of the
            link is occluded.
        point_in_link, point_in_world: the contact point [m].
        normal_in_world: outward unit normal there [-].
        force_in_world: the force the environment applies there [N].
        point_spread: largest distance [m] from the point to the link's samples whose χ² is
            within 6 of the link's best sample.
        refined: True when the continuous refinement improved on the best sample.
        n_parameters: parameters of a point contact the torques fit on this link, p =
            min(5, rank J_link): 5 (force and a point on the surface) for a link moved by 5
            or more joints, fewer before; 5 for every link with a base wrench [-].
    """

    link: str
    chi2: float
    point_in_link: FloatArray
    point_in_world: FloatArray
    normal_in_world: FloatArray
    force_in_world: FloatArray
    point_spread: float
    refined: bool
    n_parameters: int

    @property
    def score(self) -> float:
        """The link's Akaike score χ² + 2·p [-] (lower is better; links are compared by it)."""
        return self.chi2 + 2.0 * self.n_parameters


@dataclass(frozen=True, eq=False)
class ContactLocalization:
    """Where a single point contact is on the robot's surface (module docstring).

    Attributes:
        link: the link with the lowest score (χ² + 2·p, :attr:`LinkFit.score`).
        point_in_link, point_in_world: the contact point [m] (link frame, world).
        normal_in_world: outward unit surface normal at the point [-].
        force_in_world: the force the environment applies to the robot there [N].
        chi2: its weighted residual χ² [-] (from noise alone: about nv − p on average; with
            a base wrench its six whitened residuals are included: about nv + 6 − p).
        rms_residual: RMS over the joints of τ_ext − J_pᵀ·f [N·m] (the torques only).
        residual_by_link: each candidate link's best χ² [-].
        link_probability: each candidate link's Akaike weight, exp(−score/2) normalized over
            the candidates (score = χ² + 2·p, :attr:`LinkFit.score`) [-].
        ambiguity_ratio: score of the second-best link / score of the best (≥ 1; inf with a
            single candidate; near 1: both links fit about as well).
        margin: score of the second-best link − score of the best (≥ 0; inf with a single
            candidate): below about 2 the link is a coin toss [-].
        point_spread: the best link's :attr:`LinkFit.point_spread` [m].
        fits: link → :class:`LinkFit`.
        t: time stamp [s] (from an :class:`ExternalTorqueEstimate`) or None.
        valid: False when the torque estimate was flagged invalid.
        dof: degrees of freedom of ``chi2`` under noise alone: equations (nv, plus 6 with a
            base wrench) minus the chosen link's contact parameters [-].
    """

    link: str
    point_in_link: FloatArray
    point_in_world: FloatArray
    normal_in_world: FloatArray
    force_in_world: FloatArray
    chi2: float
    rms_residual: float
    residual_by_link: Mapping[str, float]
    link_probability: Mapping[str, float]
    ambiguity_ratio: float
    margin: float
    point_spread: float
    fits: Mapping[str, LinkFit]
    t: float | None = None
    valid: bool = True
    dof: int = 0

    @property
    def p_value(self) -> float:
        """P(χ²_dof ≥ chi2): the probability that noise alone gives a χ² this large [-].

        1 when dof = 0 (the fit is exact by construction).
        """
        if self.dof <= 0:
            return 1.0
        return float(_chi2_dist.sf(self.chi2, self.dof))

    @property
    def poor_fit(self) -> bool:
        """True when no single point contact explains τ_ext: ``p_value`` < 0.001.

        Two contacts, a contact the model cannot express, a model error or a noise level set
        too low; the point is then no answer, whatever the link probability says.
        """
        return self.p_value < 1e-3

    @property
    def probability(self) -> float:
        """The chosen link's :attr:`link_probability` [-]."""
        return self.link_probability[self.link]

    def is_ambiguous(self, min_probability: float = 0.9, max_spread: float = 0.05) -> bool:
        """True when the link or the point is not determined.

        Args:
            min_probability: the chosen link needs at least this probability [-].
            max_spread: ``point_spread`` may be at most this [m].
        """
        return self.probability < min_probability or self.point_spread > max_spread

    @property
    def ambiguous(self) -> bool:
        """:meth:`is_ambiguous` with its defaults (link probability < 0.9 or spread > 5 cm)."""
        return self.is_ambiguous()


# ------------------------------------------------------------------------------ maths
def _base_equations(wrench: ArrayLike, noise: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(D (6,), D·W_base) for a base F/T wrench and its std (2 or 6 values)."""
    w = as_float_array(wrench, "base_wrench", shape=(6,))
    sd = as_float_array(noise, "base_noise", ndim=1)
    if sd.shape == (2,):
        sd = np.repeat(sd, 3)
    if sd.shape != (6,) or np.any(sd <= 0):
        raise InputError(
            f"base_noise must be (σ_f, σ_m) or six stds [N, N·m], all > 0, got {sd}",
            field="base_noise",
        )
    D = 1.0 / sd
    return D, D * w


@dataclass(frozen=True, eq=False)
class _LinkProblem:
    """Whitened data of one link at one configuration (see the module docstring)."""

    name: str
    J0: FloatArray  # (6, nv) the link's frame Jacobian, LOCAL_WORLD_ALIGNED
    n_parameters: int  # min(5, rank J0): parameters of a point contact the torques can fit
    B: FloatArray  # (nv, 6) L·J0ᵀ
    tw: FloatArray  # (nv,) τ_w
    R: FloatArray  # R_world_link
    o: FloatArray  # link origin in world [m]
    A0: FloatArray  # (6,) upper triangle of B_vᵀB_v
    A1: FloatArray  # (3, 6) linear terms of A in r
    A2: FloatArray  # (6, 6) quadratic terms of A in the products r_i r_j (i ≤ j)
    b0: FloatArray  # (3,) B_vᵀτ_w
    b1: FloatArray  # (3, 3) row k: X_kᵀτ_w
    damping: float


_IU = tuple(np.array(_SYM).T)  # index of the upper triangle of a 3 × 3
_KM = np.array(_SYM)


def _link_problems(names: list[str], J0: FloatArray, L: FloatArray, tw: FloatArray,
                   R: FloatArray, o: FloatArray, base: tuple[FloatArray, FloatArray] | None = None,
                   ) -> list[_LinkProblem]:  # fmt: skip
    """The links' problems from their (n, 6, nv) Jacobians and (n, 3, 3), (n, 3) poses.

    ``base`` = (D (6,), D·W_base): the whitening of a base F/T wrench and the whitened wrench;
    its six equations W_base = [f; (o + r) × f] = [[I, 0], [S(o), I]]·[f; r × f] are stacked
    under the torques' (the rows of B and τ_w grow from nv to nv + 6).
    """
    B = np.matmul(L, J0.transpose(0, 2, 1))  # (n, nv, 6)
    if base is not None:
        D, wb = base
        G = np.zeros((len(names), 6, 6))
        G[:, :3, :3] = G[:, 3:, 3:] = np.eye(3)
        G[:, 3:, :3] = _cross(o[:, None, :], np.eye(3)[None]).transpose(0, 2, 1)  # S(o)
        B = np.concatenate([B, D[None, :, None] * G], axis=1)  # (n, nv + 6, 6)
        tw = np.concatenate([tw, wb])
    Bv, Bw = B[:, :, :3], B[:, :, 3:]
    X = np.matmul(Bw[:, None], _SKEW_E)  # (n, 3, nv, 3): M(r) = B_v + Σ_k r_k·X_k
    A0 = np.matmul(Bv.transpose(0, 2, 1), Bv)[(slice(None), *_IU)]
    C = np.einsum("nvi,nkvj->nkij", Bv, X)
    A1 = (C + C.transpose(0, 1, 3, 2))[(slice(None), slice(None), *_IU)]
    XX = np.einsum("nkvi,nlvj->nklij", X, X)  # (n, 3, 3, 3, 3): X_kᵀ·X_l
    K, M = _KM[:, 0], _KM[:, 1]
    Q = XX[:, K, M] + (K != M)[None, :, None, None] * XX[:, M, K]  # (n, 6, 3, 3)
    A2 = (0.5 * (Q + Q.transpose(0, 1, 3, 2)))[(slice(None), slice(None), *_IU)]
    b0 = np.einsum("nvi,v->ni", Bv, tw)
    b1 = np.einsum("nkvl,v->nkl", X, tw)
    trace = np.einsum("nvi,nvi->n", B, B)
    sv = np.linalg.svd(B, compute_uv=False)
    rank = np.sum(sv > 1e-9 * np.maximum(sv[:, :1], 1e-300), axis=1)
    return [
        _LinkProblem(name, J0[k], min(5, int(rank[k])), B[k], tw, R[k], o[k], A0[k], A1[k],
                     A2[k], b0[k], b1[k], 1e-10 * max(float(trace[k]), 1e-30))
        for k, name in enumerate(names)
    ]  # fmt: skip


def _normal_equations(P: _LinkProblem, r: FloatArray) -> tuple[FloatArray, FloatArray]:
    """A (N, 6) upper triangles and b (N, 3) at (N, 3) offsets r [m]."""
    rr = np.stack([r[:, k] * r[:, m] for k, m in _SYM], axis=1)
    A = P.A0 + r @ P.A1 + rr @ P.A2
    A[:, [0, 3, 5]] += P.damping
    return A, P.b0 + r @ P.b1


def _solve_sym(A: FloatArray, b: FloatArray) -> FloatArray:
    """A⁻¹·b for (N, 6) symmetric positive definite 3 × 3 matrices (cofactors)."""
    a00, a01, a02, a11, a12, a22 = A.T
    c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
    c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
    det = a00 * c00 + a01 * c01 + a02 * c02
    x, y, z = b.T
    return np.stack([c00 * x + c01 * y + c02 * z, c01 * x + c11 * y + c12 * z,
                     c02 * x + c12 * y + c22 * z], axis=1) / det[:, None]  # fmt: skip


def _cone_solve(
    P: _LinkProblem, r: FloatArray, n: FloatArray, t: FloatArray, mu: float
) -> tuple[FloatArray, FloatArray]:
    """Cone-constrained least squares at N points: (χ² (N,), f (N, 3) [N]).

    Args:
        P: the link.
        r: (N, 3) offsets from the link origin, world [m].
        n: (N, 3) outward unit normals, world.
        t: (N, 2, 3) unit tangents, world.
        mu: friction coefficient [-].
    """
    A, b = _normal_equations(P, r)
    f = _solve_sym(A, b)
    chi2 = float(P.tw @ P.tw) - np.einsum("ni,ni->n", b, f)
    fn = np.einsum("ni,ni->n", f, n)
    ft2 = np.einsum("ni,ni->n", f, f) - fn**2
    out = np.flatnonzero((fn > 0) | (ft2 > (mu * fn) ** 2))
    if len(out):
        fc, extra = _cone_project(A[out], f[out], n[out], t[out], mu)
        f[out] = fc
        chi2[out] += extra
    return np.maximum(chi2, 0.0), f


def _cone_project(
    A: FloatArray, fs: FloatArray, n: FloatArray, t: FloatArray, mu: float
) -> tuple[FloatArray, FloatArray]:
    """Minimize (f − f*)ᵀ·A·(f − f*) over the friction cone: (f (N, 3), its cost (N,)).

    The cone is spanned by g_k = −n + μ'·(cos θ_k·t1 + sin θ_k·t2), θ_k = 2πk/m, μ' =
    μ/cos(π/m) (its faces touch the circular cone). Outside the cone the optimum lies on a
    face (two adjacent generators, both coefficients ≥ 0), on an edge (one generator) or at
    the apex; all are evaluated and the lowest cost kept. ``A`` holds the (N, 6) upper
    triangles of the symmetric matrices.
    """
    m = _CONE_EDGES if mu > 0 else 1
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


def _clamp_triangle(uv: FloatArray, b2: FloatArray, c2: FloatArray) -> FloatArray:
    """Closest points (K, 2) of the triangles (0, b2, c2) to (K, 2) points in their planes."""
    det = b2[:, 0] * c2[:, 1] - b2[:, 1] * c2[:, 0]
    s = (uv[:, 0] * c2[:, 1] - uv[:, 1] * c2[:, 0]) / det
    t = (b2[:, 0] * uv[:, 1] - b2[:, 1] * uv[:, 0]) / det
    out = np.flatnonzero((s < 0) | (t < 0) | (s + t > 1))
    if not len(out):
        return uv
    p, b, c = uv[out], b2[out], c2[out]
    best, res = np.full(len(out), np.inf), p.copy()
    for p0, e in ((np.zeros_like(b), b), (b, c - b), (c, -c)):
        w = np.clip(np.sum((p - p0) * e, axis=1) / np.sum(e * e, axis=1), 0.0, 1.0)
        q = p0 + w[:, None] * e
        d = np.sum((p - q) ** 2, axis=1)
        closer = d < best
        best[closer], res[closer] = d[closer], q[closer]
    uv = uv.copy()
    uv[out] = res
    return uv


def _refine(
    probs: list[_LinkProblem], which: IntArray, r0: FloatArray, T: FloatArray,
    b2: FloatArray, c2: FloatArray, uv: FloatArray, f: FloatArray,
) -> FloatArray:  # fmt: skip
    """Levenberg–Marquardt on (f, the point on one triangle) for K (candidate, triangle) pairs.

    Args:
        probs: the link problems.
        which: (K,) index of each pair's link in ``probs``.
        r0: (K, 3) each triangle's first vertex, offset from the link origin, world [m].
        T: (K, 2, 3) the triangle's in-plane unit axes, world.
        b2: (K, 2) its second vertex in those axes [m].
        c2: (K, 2) its third vertex in those axes [m].
        uv: (K, 2) starting points in those axes [m].
        f: (K, 3) starting forces [N].

    Returns:
        (K, 2) the points, kept on their triangles (the force is solved again there, with
        the cone, by the caller).
    """
    B = np.stack([P.B for P in probs])[which]  # (K, nv, 6)
    Bv, Bw, tw = B[:, :, :3], B[:, :, 3:], probs[0].tw
    BwS = np.matmul(Bw[:, None], _SKEW_E)  # (K, 3, nv, 3): B_ω·S(e_k)

    def model(ff: FloatArray, uv: FloatArray) -> tuple[FloatArray, FloatArray]:
        r = r0 + np.matmul(uv[:, None], T)[:, 0]
        M = Bv + np.einsum("ki,kivj->kvj", r, BwS)  # B_v + B_ω·S(r)
        e = tw - np.matmul(M, ff[:, :, None])[:, :, 0]
        return e, M

    e, M = model(f, uv)
    cost = np.einsum("kv,kv->k", e, e)
    lm = np.full(len(which), 1e-3)
    eye = np.eye(5)
    for _ in range(_LM_ITERATIONS):
        # e = τ_w − B_v·f − B_ω·(r × f): −de/df = M(r), −de/duv_m = B_ω·(t_m × f) = −B_ω·S(f)·t_m
        Jd = np.matmul(Bw, _cross(T, f[:, None, :]).transpose(0, 2, 1))
        J = np.concatenate([M, Jd], axis=2)  # (K, nv, 5)
        Jt = J.transpose(0, 2, 1)
        H = np.matmul(Jt, J)
        g = np.matmul(Jt, e[:, :, None])
        diag = np.diagonal(H, axis1=1, axis2=2) + 1e-12
        step = np.linalg.solve(H + lm[:, None, None] * diag[:, None, :] * eye, g)[:, :, 0]
        nf = f + step[:, :3]
        nuv = _clamp_triangle(uv + step[:, 3:], b2, c2)
        ne, nM = model(nf, nuv)
        new = np.einsum("kv,kv->k", ne, ne)
        better = new < cost
        f = np.where(better[:, None], nf, f)
        uv = np.where(better[:, None], nuv, uv)
        e = np.where(better[:, None], ne, e)
        M = np.where(better[:, None, None], nM, M)
        cost = np.where(better, new, cost)
        lm = np.where(better, lm * 0.3, lm * 10.0)
    return uv


@dataclass(eq=False)
class _Stage:
    """One link's samples during a call: χ² (a lower bound until ``exact``) and forces."""

    samples: LinkSurfaceSamples
    A: FloatArray  # (N, 6) normal matrices (upper triangles)
    f: FloatArray  # (N, 3) forces [N], cone-constrained where exact
    chi2: FloatArray  # (N,) χ², inf where hidden
    n: FloatArray  # (N, 3) normals, world
    viol: BoolArray  # (N,) unconstrained force outside the cone
    exact: BoolArray  # (N,) cone and clearance applied
    order: IntArray  # (N,) samples by increasing unconstrained χ²
    occluders: list  # what :meth:`ContactLocalizer._occluders` returns


def _pick(chi2: FloatArray, points: FloatArray, k: int, radius: float) -> list[int]:
    """Indices of up to k lowest-χ² finite samples at least ``radius`` [m] apart."""
    pool = np.argsort(chi2)[:_POOL]
    pool = pool[np.isfinite(chi2[pool])]
    d = np.linalg.norm(points[pool, None] - points[None, pool], axis=2)
    picked: list[int] = []
    for a in range(len(pool)):
        if all(d[a, b] >= radius for b in picked):
            picked.append(a)
            if len(picked) == k:
                break
    return [int(pool[a]) for a in picked]


class ContactLocalizer:
    """Localize a single point contact over candidate links (module docstring).

    Precomputes what does not change between calls; :meth:`localize` per sample (it keeps its
    own Pinocchio data: one localizer per thread)::

        sampling = SurfaceSampling.from_robot(robot, ["panda_link5", "panda_link6"])
        localizer = ContactLocalizer(robot, sampling, torque_noise=0.05)
        found = localizer.localize(q, tau_ext)  # links= the detector's candidates, if any
        if not found.ambiguous:
            print(found.link, found.point_in_world, found.force_in_world)

    Args:
        robot: the model.
        sampling: from :meth:`SurfaceSampling.from_robot` for this robot.
        links: the candidate links (default: all of ``sampling``'s).
        torque_noise: std of τ_ext (scalar or (nv,)) [N·m] or its (nv, nv) covariance [N²·m²],
            positive definite; None: take it from each :class:`ExternalTorqueEstimate`.
        friction: friction coefficient μ ≥ 0 of the cone the force must lie in [-].
        candidates: samples per link refined continuously (kept 3 spacings apart), 0–20.
        clearance: a candidate point must lie at least this far [m] outside the convex hull
            of every other link (sampled or not): points inside a neighbour (links overlap at
            the joints), on faces it covers or in the seam next to it cannot be touched; a
            negative value admits points that deep inside; None: no test.

    Raises:
        InputError: bad links, friction, candidates or clearance; a sampling of another
            robot.
        ShapeError: bad torque noise.
    """

    def __init__(
        self, robot: RobotModel, sampling: SurfaceSampling, *,
        links: Iterable[str] | None = None, torque_noise: ArrayLike | None = None,
        friction: float = 0.5, candidates: int = 3, clearance: float | None = DEFAULT_CLEARANCE,
    ) -> None:  # fmt: skip
        if not isinstance(sampling, SurfaceSampling):
            raise InputError(
                "sampling must be a SurfaceSampling (SurfaceSampling.from_robot(robot))",
                field="sampling",
            )
        if sampling.robot_name != robot.name:
            raise InputError(
                f"sampling was built for robot {sampling.robot_name!r}, not {robot.name!r}",
                field="sampling",
            )
        if not (isinstance(friction, int | float) and math.isfinite(friction) and friction >= 0):
            raise InputError(f"friction must be a number ≥ 0, got {friction!r}", field="friction")
        if isinstance(candidates, bool) or not (
            isinstance(candidates, int) and 0 <= candidates <= 20
        ):
            raise InputError(
                f"candidates must be an integer in [0, 20], got {candidates!r}",
                field="candidates",
            )
        ok = clearance is None or (isinstance(clearance, int | float) and abs(clearance) < 0.05)
        if not ok:
            raise InputError(
                f"clearance must be a number in (-0.05, 0.05) m or None, got {clearance!r}",
                field="clearance",
            )
        self.robot, self.sampling = robot, sampling
        self.friction, self.candidates = float(friction), candidates
        self.clearance = None if clearance is None else float(clearance)
        self.links = self._links(links)
        self._ids = {name: robot.frame_id(name) for name in (*sampling.links, *sampling._hulls)}
        self._data = robot.model.createData()
        self._L = None if torque_noise is None else self._whitening(torque_noise)

    def _links(self, links: Iterable[str] | None) -> tuple[str, ...]:
        if links is None:
            return self.sampling.link_names
        names = _as_names(links, "links")
        if not names:
            raise InputError("links is empty; give at least one candidate link", field="links")
        for name in names:
            self.sampling[name]
        return tuple(names)

    def _whitening(self, torque_noise: ArrayLike) -> FloatArray:
        """L (nv, nv) with Lᵀ·L = Σ_τ⁻¹ (diagonal 1/σ for a std)."""
        noise, _ = _noise(torque_noise, self.robot.nv)
        if noise is None:  # pragma: no cover - only for torque_noise=None, handled by callers
            raise InputError("torque_noise is required", field="torque_noise")
        if noise.ndim == 1:
            if np.any(noise <= 0):
                raise InputError(
                    f"torque_noise must be > 0 [N·m] on every joint, got {noise}",
                    field="torque_noise",
                )
            return np.diag(1.0 / noise)
        try:
            C = np.linalg.cholesky(noise)
        except np.linalg.LinAlgError:
            raise InputError(
                "torque_noise covariance must be positive definite", field="torque_noise"
            ) from None
        return np.linalg.inv(C)

    def localize(
        self, q: ArrayLike, tau_ext: ArrayLike | ExternalTorqueEstimate, *,
        links: Iterable[str] | None = None, base_wrench: ArrayLike | None = None,
        base_noise: ArrayLike = DEFAULT_BASE_NOISE,
    ) -> ContactLocalization:  # fmt: skip
        """Localize the contact from one configuration and its external torques.

        Args:
            q: (nv,) configuration [rad].
            tau_ext: (nv,) external joint torques [N·m], or an :class:`ExternalTorqueEstimate`
                (its ``std``, when present, replaces the configured noise; ``t`` and
                ``valid`` are passed on).
            links: candidate links for this call (default: the localizer's).
            base_wrench: (6,) [f; m] [N, N·m] from a 6-axis F/T sensor under the robot's
                base, already compensated for the robot's own gravity and dynamics: the
                external wrench the environment applies to the robot, world axes, the moment
                about the base (world) origin (``docs/conventions.md``; a sensor in another
                frame: :func:`forcesense.spatial.transform_wrench` first). Its six equations
                W_base = [f; c × f] (c the contact point, world) are stacked, whitened by
                ``base_noise``, under the torques' in the same fit: every link becomes
                localizable, links 1–4 included (module docstring). None: torques alone.
            base_noise: std of ``base_wrench``: (σ_f [N], σ_m [N·m]) or six stds [N, N·m],
                all > 0 (used only with ``base_wrench``).

        Raises:
            ShapeError, NonFiniteError: bad q, τ_ext, noise or base wrench. InputError: no
                torque noise, bad links, bad base noise.
        """
        nv = self.robot.nv
        t, valid, L = None, True, self._L
        if isinstance(tau_ext, ExternalTorqueEstimate):
            t, valid = float(tau_ext.t), bool(tau_ext.valid)
            if tau_ext.std is not None:
                L = self._whitening(tau_ext.std)
            tau_ext = tau_ext.tau_ext
        qq = as_float_array(q, "q", shape=(nv,))
        tau = as_float_array(tau_ext, "tau_ext", shape=(nv,))
        if L is None:
            raise InputError(
                "no torque noise: pass torque_noise= or an ExternalTorqueEstimate with a std",
                field="torque_noise",
            )
        names = self.links if links is None else self._links(links)
        model, data = self.robot.model, self._data
        pin.computeJointJacobians(model, data, qq)
        pin.updateFramePlacements(model, data)
        ids = [self._ids[name] for name in names]
        J0 = np.stack([pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED) for i in ids])
        R = np.stack([data.oMf[i].rotation for i in ids])
        o = np.stack([data.oMf[i].translation for i in ids])
        base = None if base_wrench is None else _base_equations(base_wrench, base_noise)
        probs = _link_problems(list(names), J0, L, L @ tau, R, o, base)
        return self._result(probs, self._fit(probs), tau, t, valid)

    # -------------------------------------------------------------------------- internals
    def _hull_poses(self) -> tuple[list[ConvexHull], FloatArray, FloatArray, FloatArray]:
        """Every hull at the current configuration: hulls, R_world_link, origins, centres."""
        hulls = list(self.sampling._hulls.values())
        ids = [self._ids[name] for name in self.sampling._hulls]
        R = np.stack([self._data.oMf[i].rotation for i in ids])
        o = np.stack([self._data.oMf[i].translation for i in ids])
        centres = np.einsum("hij,hj->hi", R, np.stack([h.center for h in hulls])) + o
        return hulls, R, o, centres

    def _occluders(self, P: _LinkProblem, poses: tuple | None) -> list:
        """The hulls that may hide points of link P now: (hull, R, p, centre in link frame).

        (R, p) is T_other_link, so x_other = R·x_link + p.
        """
        if self.clearance is None or poses is None:
            return []
        hulls, R, o, centres = poses
        mine = self.sampling._hulls.get(P.name)
        c_mine = P.R @ mine.center + P.o if mine is not None else P.o
        r_mine = mine.radius if mine is not None else np.inf
        out = []
        for k, (name, hull) in enumerate(zip(self.sampling._hulls, hulls, strict=True)):
            gap = np.linalg.norm(centres[k] - c_mine) - hull.radius - r_mine
            if name == P.name or gap >= self.clearance:
                continue
            Rm = R[k].T @ P.R
            out.append((hull, Rm, R[k].T @ (P.o - o[k]), P.R.T @ (centres[k] - P.o)))
        return out

    def _occluded(self, occluders: list, points: FloatArray) -> BoolArray:
        """(N,) True where a point (link frame) is closer than the clearance to a hull.

        The distance outside a convex hull is measured by its farthest face plane, max_k
        (n_k·x + d_k): negative inside, at most the Euclidean distance outside.
        """
        hidden = np.zeros(len(points), dtype=bool)
        clearance = self.clearance or 0.0
        for hull, Rm, p, c_link in occluders:
            d = points - c_link
            reach = max(hull.radius + clearance, 0.0)
            near = np.flatnonzero(np.einsum("ni,ni->n", d, d) < reach**2)
            if len(near):
                x = points[near] @ Rm.T + p
                outside = hull.outside_distance(x)
                hidden[near[outside < clearance]] = True
        return hidden

    def _fit(self, probs: list[_LinkProblem]) -> dict[str, LinkFit]:
        """Score every link's samples, refine the relevant ones (module docstring).

        The unconstrained χ² of a sample is a lower bound of its cone-constrained one. Each
        link's ``_FIRST`` lowest bounds are made exact (cone, occlusion) first; with g the
        best of those over all links, only samples whose bound is within ``_RELEVANT`` of g
        are made exact and may become candidates. A link with none keeps the best of its
        first samples (its χ² is then an upper bound of its best, far above g).
        """
        mu = self.friction
        stages = []
        poses = self._hull_poses() if self.clearance is not None else None
        for P in probs:
            s = self.sampling.links[P.name]
            A, b = _normal_equations(P, s.points @ P.R.T)
            f = _solve_sym(A, b)
            chi2 = np.maximum(float(P.tw @ P.tw) - np.einsum("ni,ni->n", b, f), 0.0)
            n = s.normals @ P.R.T
            fn = np.einsum("ni,ni->n", f, n)
            viol = (fn > 0) | (np.einsum("ni,ni->n", f, f) - fn**2 > (mu * fn) ** 2)
            st = _Stage(s, A, f, chi2, n, viol, np.zeros(len(chi2), dtype=bool),
                        np.argsort(chi2), self._occluders(P, poses))  # fmt: skip
            self._make_exact(P, st, st.order[:_FIRST])
            stages.append(st)
        limit = min(float(np.min(st.chi2)) for st in stages) + _RELEVANT
        pairs: list[IntArray] = []
        best = []
        for w, (P, st) in enumerate(zip(probs, stages, strict=True)):
            s, rest = st.samples, st.order[_FIRST:]
            self._make_exact(P, st, rest[st.chi2[rest] <= limit])
            low = np.where(st.exact, st.chi2, np.inf)
            i = int(np.argmin(low))
            best.append((float(low[i]), s.points[i], s.normals[i], st.f[i], False))
            picks = _pick(np.where(low <= limit, low, np.inf), s.points, self.candidates,
                          3 * self.sampling.spacing)  # fmt: skip
            tri = s._triangles
            for i in picks:
                j = int(s.faces[i])
                nb = tri.index[tri.ptr[j] : tri.ptr[j + 1]]
                pairs.append(np.stack([np.full(len(nb), w), np.full(len(nb), i), nb], axis=1))
        if pairs:
            self._refine_pairs(probs, stages, np.vstack(pairs), best)
        fits = {}
        for P, st, (c, pt, n, fw, refined) in zip(probs, stages, best, strict=True):
            s, chi2, exact = st.samples, st.chi2, st.exact
            if math.isfinite(c):  # the exact residual (the search's normal equations are damped)
                e = P.tw - P.B[:, :3] @ fw - P.B[:, 3:] @ np.cross(P.R @ pt, fw)
                c = float(e @ e)
            near = exact & (chi2 <= np.min(np.where(exact, chi2, np.inf)) + _SPREAD_CHI2)
            spread = float(np.max(np.linalg.norm(s.points[near] - pt, axis=1), initial=0.0))
            fits[P.name] = LinkFit(P.name, c, _ro(np.array(pt)), _ro(P.R @ pt + P.o),
                                   _ro(P.R @ n), _ro(np.array(fw)), spread, refined,
                                   P.n_parameters)  # fmt: skip
        return fits

    def _make_exact(self, P: _LinkProblem, st: _Stage, idx: IntArray) -> None:
        """Cone-constrained χ² and the clearance test for samples ``idx`` of a link, in place."""
        idx = idx[~st.exact[idx]]
        if not len(idx):
            return
        v = idx[st.viol[idx]]
        if len(v):
            tangents = st.samples.tangents[v] @ P.R.T
            fc, extra = _cone_project(st.A[v], st.f[v], st.n[v], tangents, self.friction)
            st.f[v], st.chi2[v] = fc, st.chi2[v] + extra
        st.chi2[idx[self._occluded(st.occluders, st.samples.points[idx])]] = np.inf
        st.exact[idx] = True

    def _refine_pairs(self, probs: list[_LinkProblem], stages: list[_Stage], pairs: IntArray,
                      best: list) -> None:  # fmt: skip
        """Refine (link, candidate sample, neighbouring triangle) rows; update ``best``."""
        spacing = self.sampling.spacing
        groups = []
        for w in np.unique(pairs[:, 0]):
            rows = pairs[pairs[:, 0] == w]
            s = stages[w].samples
            tri = s._triangles
            i, j = rows[:, 1], rows[:, 2]
            a, E, b2, c2 = tri.origin[j], tri.axes[j], tri.b2[j], tri.c2[j]
            p0 = s.points[i]
            uv = _clamp_triangle(np.einsum("kmi,ki->km", E, p0 - a), b2, c2)
            keep = np.linalg.norm(a + np.einsum("km,kmi->ki", uv, E) - p0, axis=1) <= spacing
            if keep.any():
                R, i, j = probs[w].R, i[keep], j[keep]
                a, E, b2, c2, uv = a[keep], E[keep], b2[keep], c2[keep], uv[keep]
                groups.append((int(w), j, a, E, b2, c2, uv, stages[w].f[i], a @ R.T, E @ R.T))
        if not groups:
            return
        which = np.concatenate([np.full(len(gr[1]), gr[0]) for gr in groups])
        cat = [np.concatenate([gr[k] for gr in groups]) for k in range(4, 10)]
        b2, c2, uv, f0, r0, T = cat
        uv = _refine(probs, which, r0, T, b2, c2, uv, f0)
        start = 0
        for w, j, a, E, *_ in groups:
            P = probs[w]
            mesh, occ = stages[w].samples.mesh, stages[w].occluders
            k = slice(start, start + len(j))
            start += len(j)
            p_link = a + np.einsum("km,kmi->ki", uv[k], E)
            n = mesh.normals[j]
            chi2, fc = _cone_solve(P, p_link @ P.R.T, n @ P.R.T, _tangents(n) @ P.R.T,
                                   self.friction)  # fmt: skip
            chi2[self._occluded(occ, p_link)] = np.inf
            m = int(np.argmin(chi2))
            if chi2[m] < best[w][0]:
                best[w] = (float(chi2[m]), p_link[m], n[m], fc[m], True)

    def _result(
        self, probs: list[_LinkProblem], fits: dict[str, LinkFit], tau: FloatArray,
        t: float | None, valid: bool,
    ) -> ContactLocalization:  # fmt: skip
        names = list(fits)
        score = np.array([fits[k].score for k in names])
        order = np.argsort(score, kind="stable")
        top, P = fits[names[order[0]]], probs[order[0]]
        if not math.isfinite(top.chi2):
            raise InputError(
                "every sample of the candidate links is hidden inside another link at this "
                "configuration; check q or pass clearance=None",
                field="links",
            )
        w = np.exp(-0.5 * (score - score[order[0]]))
        prob = w / w.sum()
        ratio, margin = math.inf, math.inf
        if len(names) > 1:
            s1, s2 = float(score[order[0]]), float(score[order[1]])
            ratio, margin = s2 / s1, s2 - s1
        f = top.force_in_world
        r = top.point_in_world - P.o
        e = tau - P.J0[:3].T @ f - P.J0[3:].T @ np.cross(r, f)
        return ContactLocalization(
            top.link, top.point_in_link, top.point_in_world, top.normal_in_world, f,
            top.chi2, float(np.sqrt(np.mean(e**2))),
            MappingProxyType({k: fits[k].chi2 for k in names}),
            MappingProxyType({k: float(p) for k, p in zip(names, prob, strict=True)}),
            ratio, margin, top.point_spread, MappingProxyType(fits), t, valid,
            len(P.tw) - top.n_parameters,
        )  # fmt: skip


def localize_contact(
    robot: RobotModel,
    q: ArrayLike,
    tau_ext: ArrayLike | ExternalTorqueEstimate,
    *,
    sampling: SurfaceSampling,
    links: Iterable[str] | None = None,
    torque_noise: ArrayLike | None = None,
    friction: float = 0.5,
    candidates: int = 3,
    clearance: float | None = DEFAULT_CLEARANCE,
    base_wrench: ArrayLike | None = None,
    base_noise: ArrayLike = DEFAULT_BASE_NOISE,
) -> ContactLocalization:
    """Localize a single point contact on the robot's surface from τ_ext (module docstring).

    One-shot form of :class:`ContactLocalizer` (same arguments); build a localizer once to
    call it repeatedly.

    Args:
        robot: the model.
        q: (nv,) configuration [rad].
        tau_ext: (nv,) external joint torques [N·m] or an :class:`ExternalTorqueEstimate`.
        sampling: the links' surface samples (:meth:`SurfaceSampling.from_robot`).
        links: candidate links (default: all of ``sampling``'s), e.g. those a collision
            detector's isolation leaves.
        torque_noise: std (scalar or (nv,)) [N·m] or (nv, nv) covariance [N²·m²] of τ_ext
            (needed unless ``tau_ext`` carries a std).
        friction: friction coefficient μ of the cone the force must lie in [-].
        candidates: samples per link refined continuously.
        clearance: distance [m] a candidate point keeps outside every other link's convex
            hull (:class:`ContactLocalizer`); None: no test.
        base_wrench: (6,) compensated external wrench [N, N·m] from a base F/T sensor, world
            axes, moment about the base origin (:meth:`ContactLocalizer.localize`); None:
            torques alone.
        base_noise: its std, (σ_f [N], σ_m [N·m]) or six values.

    Raises:
        ShapeError, NonFiniteError: bad q, τ_ext, noise or base wrench. InputError: bad
            links, friction, sampling, candidates or base noise, or no noise.
    """
    return ContactLocalizer(
        robot, sampling, links=links, torque_noise=torque_noise, friction=friction,
        candidates=candidates, clearance=clearance,
    ).localize(q, tau_ext, base_wrench=base_wrench, base_noise=base_noise)  # fmt: skip

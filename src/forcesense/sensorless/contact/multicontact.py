"""Two simultaneous point contacts on two different links, when observable.

**Model.** Two point forces f1, f2 [N] (world axes, the forces the environment applies to the
robot, ``docs/conventions.md``) at points c1 on link a and c2 on link b show in the joints as

    τ_ext = J_p1ᵀ·f1 + J_p2ᵀ·f2

each pushing into its link's surface inside the friction cone (the same model, whitening,
surface samples and cone as the single contact of :mod:`.localization`). With a base F/T
sensor its six equations see the sum of both contact wrenches at the base origin,
W_base = [f1 + f2; c1 × f1 + c2 × f2], stacked whitened under the torques as for one contact.

**Method** (:func:`localize_two_contacts`), for every pair of candidate links a (proximal,
moved by joints 1..d_a) and b (distal, d_b > d_a):

1. *Seeds.* Contact a does not move the joints beyond d_a, so τ_{d_a+1..nv} = J_p2ᵀ·f2 on
   those rows alone: the single-contact fit of link b's samples on these rows only (the
   torque noise restricted to them, cone included) ranks link b's samples; the best ones,
   spread apart, plus a coarse cover of link b (points about 3 cm apart: the rows beyond d_a
   are few, often fewer than the five parameters of a contact) are the seeds.
2. *Joint scans.* For a fixed point on one link, every sample of the other link is scored
   jointly: the two forces enter linearly, so per pair of points the fit is a 6-unknown
   least-squares problem (normal equations batched over all pairs); the unconstrained χ² (a
   lower bound) screens, and the best pairs get both friction cones exactly (block
   coordinate descent on f1, f2, each step an exact polyhedral-cone projection).
3. *Alternation.* The best pairs so far fix their proximal point and rescan the distal link,
   then fix the distal point and rescan the proximal link, a few rounds (a discrete
   Gauss–Seidel over the points; the forces are re-solved jointly every time).

4. *Continuous refinement.* From the best pair, Levenberg–Marquardt on all ten parameters
   (both forces, each point on its sample's triangle or one sharing a vertex with it, every
   combination of such triangles at once); at the result both cones (with the triangles'
   normals) decide, and the refined pair replaces the samples only where it lowers χ².

The clearance test of the localizer (points a finger cannot reach are no candidates)
applies to both contacts, samples and refined points.

**Choosing one or two contacts.** The best single-contact explanation
(:meth:`ContactLocalizer.localize`) and the best pair are compared by the Akaike score χ² +
2·p: p = the single fit's parameters (5 on observable links) and p = min(10, m) for two
contacts, m the number of equations (nv torques, + 6 with a base wrench): two contacts have 10
unknowns (6 force components, 2 surface coordinates each), and with fewer equations than
that the pair fits any data exactly, so it cannot cost more than m.

**Observability.** With torques alone (nv = 7 on the Panda) two contacts are not determined:
7 equations, 10 unknowns, whole families of pairs fit exactly. The result then says
``underdetermined`` (m < 10) and reports the spread of the pairs that fit about as well
(χ² within 6 of the best) instead of a confident point: treat a "two contacts" answer as
"not one contact, not resolvable". A base F/T sensor adds six equations (m = 13 > 10): two
contacts on e.g. links 4 and 7 become localizable. Even then a pair with the proximal
contact on links 1–3 can leave a direction unresolved, which shows as a large spread.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.sensorless.contact.localization import (
    _SKEW_E,
    DEFAULT_BASE_NOISE,
    ContactLocalization,
    ContactLocalizer,
    _base_equations,
    _clamp_triangle,
    _cone_project,
    _link_problems,
    _solve_sym,
    _tangents,
)
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate

__all__ = [
    "TWO_CONTACT_PARAMETERS",
    "ContactEstimate",
    "TwoContactFit",
    "TwoContactLocalization",
    "localize_two_contacts",
]

TWO_CONTACT_PARAMETERS = 10  # 2 × (3 force components + 2 surface coordinates)
_SPREAD_CHI2 = 6.0  # χ² margin of the pairs that "fit about as well"
_SCREEN = 48  # pairs per scan made exact (both cones) after the lower-bound screening
_KEEP = 6  # best pairs carried from one alternation round to the next
_LM_ITERATIONS = 6  # joint refinement steps
_CONE_SWEEPS = 8  # block coordinate descent sweeps over (f1, f2)
_COARSE = 0.03  # spacing of the coarse cover of the distal link among the seeds [m]
_UT = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))  # 3 × 3 upper triangle


# ------------------------------------------------------------------------------ results
@dataclass(frozen=True, eq=False)
class ContactEstimate:
    """One contact of a two-contact fit (arrays read-only).

    Attributes:
        link: the link.
        point_in_link, point_in_world: the contact point [m].
        normal_in_world: outward unit surface normal there [-].
        force_in_world: the force the environment applies there [N].
        point_spread: largest distance [m] from the point to this contact's point in the
            evaluated pairs whose χ² is within 6 of the best (large: not determined).
    """

    link: str
    point_in_link: FloatArray
    point_in_world: FloatArray
    normal_in_world: FloatArray
    force_in_world: FloatArray
    point_spread: float


@dataclass(frozen=True, eq=False)
class TwoContactFit:
    """The best pair of contacts found on one pair of links.

    Attributes:
        links: (proximal, distal) link names.
        contacts: their :class:`ContactEstimate` s, same order.
        chi2: weighted residual χ² of both contacts together [-] (torques, and the base
            wrench's six residuals when given).
        rms_residual: RMS over the joints of τ_ext − J_p1ᵀ·f1 − J_p2ᵀ·f2 [N·m].
        n_equations: equations m (nv, + 6 with a base wrench).
        n_parameters: min(10, m) [-].
    """

    links: tuple[str, str]
    contacts: tuple[ContactEstimate, ContactEstimate]
    chi2: float
    rms_residual: float
    n_equations: int
    n_parameters: int

    @property
    def underdetermined(self) -> bool:
        """True when there are fewer equations than the 10 unknowns of two contacts."""
        return self.n_equations < TWO_CONTACT_PARAMETERS

    @property
    def score(self) -> float:
        """Akaike score χ² + 2·p [-]."""
        return self.chi2 + 2.0 * self.n_parameters

    @property
    def point_spread(self) -> float:
        """The larger of the two contacts' spreads [m]."""
        return max(c.point_spread for c in self.contacts)


@dataclass(frozen=True, eq=False)
class TwoContactLocalization:
    """One contact or two: both explanations and which one the criterion prefers.

    Attributes:
        n_contacts: 1 or 2, the model with the lower Akaike score.
        single: the best single-contact explanation (:class:`ContactLocalization`).
        pair: the best two-contact fit over all link pairs.
        pair_fits: (proximal, distal) → :class:`TwoContactFit` for every link pair tried.
        pair_probability: each link pair's Akaike weight, exp(−score/2) normalized over the
            pairs [-] (low for the best pair: another pair of links fits about as well).
        score_one, score_two: the two models' scores χ² + 2·p [-].
        margin: |score_one − score_two| [-]: below about 2 the choice is a coin toss.
        n_equations: m [-].
        t: time stamp [s] (from an :class:`ExternalTorqueEstimate`) or None.
        valid: False when the torque estimate was flagged invalid.
    """

    n_contacts: int
    single: ContactLocalization
    pair: TwoContactFit
    pair_fits: Mapping[tuple[str, str], TwoContactFit]
    pair_probability: Mapping[tuple[str, str], float]
    score_one: float
    score_two: float
    margin: float
    n_equations: int
    t: float | None = None
    valid: bool = True

    @property
    def underdetermined(self) -> bool:
        """True when two contacts have more unknowns (10) than there are equations."""
        return self.n_equations < TWO_CONTACT_PARAMETERS

    @property
    def contacts(self) -> tuple[ContactEstimate, ...]:
        """The winning model's contacts (one or two)."""
        if self.n_contacts == 2:
            return self.pair.contacts
        s = self.single
        return (ContactEstimate(s.link, s.point_in_link, s.point_in_world, s.normal_in_world,
                                s.force_in_world, s.point_spread),)  # fmt: skip

    @property
    def probability(self) -> float:
        """The winning model's link (pair) probability [-]."""
        if self.n_contacts == 1:
            return self.single.probability
        return self.pair_probability[self.pair.links]

    def is_ambiguous(self, min_margin: float = 2.0, max_spread: float = 0.05,
                     min_probability: float = 0.9) -> bool:  # fmt: skip
        """True when the number of contacts, their links or their points are not determined.

        Two contacts with fewer than 10 equations are always ambiguous (underdetermined).

        Args:
            min_margin: the winner's score must be at least this much lower [-].
            max_spread: every point spread may be at most this [m].
            min_probability: the winner's link (pair) probability must be at least this [-].
        """
        if self.margin < min_margin or self.probability < min_probability:
            return True
        if self.n_contacts == 1:
            return self.single.point_spread > max_spread
        return self.underdetermined or self.pair.point_spread > max_spread

    @property
    def ambiguous(self) -> bool:
        """:meth:`is_ambiguous` with its defaults."""
        return self.is_ambiguous()


# ------------------------------------------------------------------------------ maths
@dataclass(frozen=True, eq=False)
class _Link:
    """One candidate link at this configuration: its samples, world axes."""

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


def _skew(r: FloatArray) -> FloatArray:
    return np.einsum("nk,kij->nij", r, _SKEW_E)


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
        f[out] = _cone_project(_upper(A[out]), g[out], n[out], t[out], mu)[0]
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
    f = _solve_sym(A.reshape(F * N, 6), b.reshape(F * N, 3)).reshape(F, N, 3)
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


class _PairSearch:
    """The search over the samples of one (proximal, distal) pair of links."""

    def __init__(self, a: _Link, b: _Link, tw: FloatArray, mu: float) -> None:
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
        return sorted(self.seen, key=lambda key: self.seen[key][0])[:k]


def _link_data(localizer: ContactLocalizer, names: list[str], q: FloatArray, L: FloatArray,
               tau: FloatArray, base: tuple[FloatArray, FloatArray] | None,
               ) -> tuple[list[_Link], FloatArray]:  # fmt: skip
    robot = localizer.robot
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    ids = [robot.frame_id(name) for name in names]
    J0 = np.stack([pin.getFrameJacobian(model, data, i, pin.LOCAL_WORLD_ALIGNED) for i in ids])
    R = np.stack([data.oMf[i].rotation for i in ids])
    o = np.stack([data.oMf[i].translation for i in ids])
    probs = _link_problems(names, J0, L, L @ tau, R, o, base)
    out = []
    for k, (name, P) in enumerate(zip(names, probs, strict=True)):
        s = localizer.sampling[name]
        cols = np.flatnonzero(np.linalg.norm(J0[k], axis=0) > 1e-12)
        depth = int(cols.max()) + 1 if len(cols) else 0
        r = s.points @ R[k].T
        M = P.B[None, :, :3] + np.matmul(P.B[None, :, 3:], _skew(r))
        ok = (np.ones(len(r), dtype=bool) if localizer.clearance is None
              else robot.touchable(q, name, s.points, localizer.clearance))  # fmt: skip
        out.append(_Link(name, depth, P.B, J0[k], R[k], o[k], s.points, r, s.normals @ R[k].T,
                         s.tangents @ R[k].T, M, ok))  # fmt: skip
    return out, probs[0].tw


def _distal_seeds(a: _Link, b: _Link, L: FloatArray, tau: FloatArray, mu: float, k: int,
                  radius: float) -> list[int]:  # fmt: skip
    """Link b's samples that best fit the joints beyond link a alone, plus a coarse cover."""
    nv = len(tau)
    rows = np.arange(a.depth, nv)
    cov = np.linalg.inv(L.T @ L)[np.ix_(rows, rows)]
    Ls = np.linalg.inv(np.linalg.cholesky(cov))
    Bs = Ls @ b.J0[:, rows].T  # (|rows|, 6)
    tws = Ls @ tau[rows]
    M = Bs[None, :, :3] + np.matmul(Bs[None, :, 3:], _skew(b.r))  # (N, |rows|, 3)
    A = np.matmul(M.transpose(0, 2, 1), M)
    A += (1e-9 * max(float(np.trace(Bs.T @ Bs)), 1e-30)) * np.eye(3)
    g = np.linalg.solve(A, np.einsum("nvi,v->ni", M, tws)[:, :, None])[:, :, 0]
    f = _cone_min(A, g, b.n, b.t, mu)
    e = tws[None] - np.einsum("nvi,ni->nv", M, f)
    chi2 = np.where(b.ok, np.einsum("nv,nv->n", e, e), np.inf)
    seeds = _spread_pick(chi2, b.points, k, radius)
    return list(dict.fromkeys(seeds + _coarse(b.points, b.ok, _COARSE)))


def _estimate(link: _Link, p: FloatArray, n: FloatArray, f: FloatArray,
              spread: float) -> ContactEstimate:  # fmt: skip
    p, n, f = np.array(p, dtype=float), np.array(n, dtype=float), np.array(f, dtype=float)
    pw = link.R @ p + link.o
    for x in (p, pw, n, f):
        x.setflags(write=False)
    return ContactEstimate(link.name, p, pw, n, f, spread)


def _triangle_starts(localizer: ContactLocalizer, link: _Link, i: int) -> tuple:
    """The sample's triangle and those sharing a vertex with it, near the sample.

    Returns (faces, origins, axes, b2, c2, uv) of the triangles (link frame).
    """
    s = localizer.sampling[link.name]
    tri = s._triangles
    j = int(s.faces[i])
    nb = tri.index[tri.ptr[j] : tri.ptr[j + 1]]
    a0, E, b2, c2 = tri.origin[nb], tri.axes[nb], tri.b2[nb], tri.c2[nb]
    uv = _clamp_triangle(np.einsum("kmi,ki->km", E, link.points[i] - a0), b2, c2)
    keep = np.linalg.norm(a0 + np.einsum("km,kmi->ki", uv, E) - link.points[i], axis=1)
    k = keep <= localizer.sampling.spacing
    return nb[k], a0[k], E[k], b2[k], c2[k], uv[k]


def _refine_pair(localizer: ContactLocalizer, q: FloatArray, a: _Link, b: _Link, i: int, j: int,
                 f: FloatArray, tw: FloatArray) -> tuple[float, tuple, tuple] | None:  # fmt: skip
    """Levenberg–Marquardt on (f1, point 1, f2, point 2), the points on the mesh triangles.

    Each point moves on a triangle near its sample (every pair of such triangles at once);
    at the result both cones and the clearance decide.

    Returns (χ², (p_a, n_a, f1), (p_b, n_b, f2)) link-frame points, world normals, or None.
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
        M1 = Bva + np.matmul(Bwa, _skew(ra0 + np.einsum("km,kmi->ki", u1, Ta)))
        M2 = Bvb + np.matmul(Bwb, _skew(rb0 + np.einsum("km,kmi->ki", u2, Tb)))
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
        v1 = _clamp_triangle(u1 + step[:, 3:5], ba[ka], ca[ka])
        v2 = _clamp_triangle(u2 + step[:, 8:], bb[kb], cb[kb])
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
    chi2, fc = _pair_fit(M1, M2, tw, na, _tangents(na), nb, _tangents(nb), localizer.friction)
    if localizer.clearance is not None:
        robot = localizer.robot
        hidden = ~(robot.touchable(q, a.name, pa, localizer.clearance)
                   & robot.touchable(q, b.name, pb, localizer.clearance))  # fmt: skip
        chi2[hidden] = np.inf
    k = int(np.argmin(chi2))
    if not math.isfinite(chi2[k]):
        return None
    return float(chi2[k]), (pa[k], na[k], fc[k, :3]), (pb[k], nb[k], fc[k, 3:])


# ------------------------------------------------------------------------------ API
def localize_two_contacts(
    localizer: ContactLocalizer,
    q: ArrayLike,
    tau_ext: ArrayLike | ExternalTorqueEstimate,
    *,
    links: Iterable[str] | None = None,
    base_wrench: ArrayLike | None = None,
    base_noise: ArrayLike = DEFAULT_BASE_NOISE,
    seeds: int = 12,
    rounds: int = 3,
) -> TwoContactLocalization:
    """One contact or two on different links: both fits and the preferred one (module doc).

    Args:
        localizer: a :class:`ContactLocalizer` (its sampling, noise, friction, clearance).
        q: (nv,) configuration [rad].
        tau_ext: (nv,) external joint torques [N·m] or an :class:`ExternalTorqueEstimate`.
        links: candidate links (default: the localizer's); at least two moved by different
            numbers of joints.
        base_wrench: (6,) compensated external wrench [N, N·m] from a base F/T sensor
            (:meth:`ContactLocalizer.localize`); None: torques alone (two contacts are then
            underdetermined on a 7-joint arm).
        base_noise: its std, (σ_f [N], σ_m [N·m]) or six values.
        seeds: best samples of the distal link from the rows beyond the proximal link used as
            seeds (besides a coarse cover), 1–50.
        rounds: alternation rounds (rescan distal, rescan proximal), 0–10.

    Raises:
        ShapeError, NonFiniteError: bad q, τ_ext, noise or base wrench. InputError: not a
            localizer, bad links (fewer than two at different depths), seeds, rounds, base
            noise, or no torque noise.
    """
    if not isinstance(localizer, ContactLocalizer):
        raise InputError("localizer must be a ContactLocalizer", field="localizer")
    for value, name, hi in ((seeds, "seeds", 50), (rounds, "rounds", 10)):
        lo = 1 if name == "seeds" else 0
        if isinstance(value, bool) or not (isinstance(value, int) and lo <= value <= hi):
            raise InputError(f"{name} must be an integer in [{lo}, {hi}], got {value!r}",
                             field=name)  # fmt: skip
    # the single-contact fit validates q, τ_ext, the noise, links and the base wrench
    single = localizer.localize(
        q, tau_ext, links=links, base_wrench=base_wrench, base_noise=base_noise
    )
    L = localizer._L
    if isinstance(tau_ext, ExternalTorqueEstimate):
        if tau_ext.std is not None:
            L = localizer._whitening(tau_ext.std)
        tau_ext = tau_ext.tau_ext
    if L is None:  # pragma: no cover - localize() raised already
        raise InputError("no torque noise", field="torque_noise")
    nv = localizer.robot.nv
    qq = as_float_array(q, "q", shape=(nv,))
    tau = as_float_array(tau_ext, "tau_ext", shape=(nv,))
    base = None if base_wrench is None else _base_equations(base_wrench, base_noise)
    names = list(single.fits)
    data, tw = _link_data(localizer, names, qq, L, tau, base)
    pairs = [(a, b) for a, b in itertools.permutations(data, 2) if a.depth < b.depth]
    if not pairs:
        raise InputError(
            "two contacts need at least two candidate links moved by different numbers of "
            f"joints; got {names}",
            field="links",
        )
    m = len(tw)
    p_two = min(TWO_CONTACT_PARAMETERS, m)
    mu, spacing = localizer.friction, localizer.sampling.spacing
    fits: dict[tuple[str, str], TwoContactFit] = {}
    for a, b in pairs:
        if not (a.ok.any() and b.ok.any()):
            continue
        search = _PairSearch(a, b, tw, mu)
        search.scan(_distal_seeds(a, b, L, tau, mu, seeds, 2 * spacing), fixed_is_a=False)
        for _ in range(rounds):
            top = search.best(_KEEP)
            search.scan(list(dict.fromkeys(i for i, _ in top)), fixed_is_a=True)
            top = search.best(_KEEP)
            search.scan(list(dict.fromkeys(j for _, j in top)), fixed_is_a=False)
        (i, j), (c, f) = min(search.seen.items(), key=lambda kv: kv[1][0])
        near = [key for key, (cc, _) in search.seen.items() if cc <= c + _SPREAD_CHI2]
        sa = max(float(np.linalg.norm(a.points[k] - a.points[i])) for k, _ in near)
        sb = max(float(np.linalg.norm(b.points[k] - b.points[j])) for _, k in near)
        ca = (a.points[i], a.n[i], f[:3])
        cb = (b.points[j], b.n[j], f[3:])
        refined = _refine_pair(localizer, qq, a, b, i, j, f, tw)
        if refined is not None and refined[0] < c:
            c, ca, cb = refined
        f1, f2 = np.array(ca[2]), np.array(cb[2])
        e = tau - a.J0[:3].T @ f1 - a.J0[3:].T @ np.cross(a.R @ ca[0], f1)
        e -= b.J0[:3].T @ f2 + b.J0[3:].T @ np.cross(b.R @ cb[0], f2)
        fits[(a.name, b.name)] = TwoContactFit(
            (a.name, b.name), (_estimate(a, *ca, sa), _estimate(b, *cb, sb)), c,
            float(np.sqrt(np.mean(e**2))), m, p_two,
        )  # fmt: skip
    if not fits:
        raise InputError("no touchable samples on the candidate links at this configuration",
                         field="links")  # fmt: skip
    pair = min(fits.values(), key=lambda fit: fit.score)
    w = {k: math.exp(-0.5 * (fit.score - pair.score)) for k, fit in fits.items()}
    total = sum(w.values())
    prob = MappingProxyType({k: v / total for k, v in w.items()})
    one = single.fits[single.link].score
    two = pair.score
    return TwoContactLocalization(
        2 if two < one else 1, single, pair, MappingProxyType(fits), prob, one, two, abs(one - two),
        m, single.t, single.valid,
    )  # fmt: skip

"""What a contact on one link can reveal: singular values, blind directions, damping, surfaces.

A wrench W = [f; m] (world axes, moment about the contact point) on a link shows in the joints
only through τ_ext = J_cᵀ·W. With the estimated components selected by a mask (``J`` = the
selected rows of J_c, k × nv) and the SVD ``J = U·diag(σ)·Vᵀ``, the columns u_i of U are
directions in wrench space and σ_i how strongly each shows in the joints. A direction is
**unobservable** when either

* **rank criterion**: σ_i ≤ ``rtol``·σ_max (default ``rtol`` = 1e-2; σ_max = 0 makes every
  direction blind). An exact rank drop (σ_i ≈ 1e-17) always trips it; it is relative, so it does
  not depend on the torque noise, but for a full wrench it compares rows in [m] (force) with
  rows in [-] (moment); or
* **noise criterion** (only with a torque noise model and ``max_std``): the noise-propagated
  standard deviation of the least-squares coefficient along u_i, ``sqrt(v_iᵀ·Σ_τ·v_i)/σ_i``,
  exceeds ``max_std`` [N along a force direction, N·m along a moment direction].

A component of the wrench (fx ... mz) is unobservable when the blind subspace has a weight above
1e-6 on it; estimates set such components to NaN. On the Panda, links 1–3 turn about three axes
that meet at the shoulder (the joint-2 origin), so a force on them along the line through that
point gives τ_ext = 0: the report lists that line as "force along [...] (world)".

The solver shared by :mod:`.contact`'s batch functions and its streaming estimator lives here
too, with what it returns (:class:`ContactWrenchEstimate`), the damping rule
(:func:`damping_value`) and the point-to-mesh distance that checks a contact point lies on its
link (:func:`point_mesh_distance`). Well-conditioned problems skip the SVD: a trace bound
(σ_min² ≥ 1/tr((J·Jᵀ + λI)⁻¹) − λ, σ_max² ≤ tr(J·Jᵀ)) proves both criteria pass; the SVD runs
only when the bound cannot, and then decides exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forcesense._validate import FloatArray
from forcesense.errors import InputError, ObservabilityError
from forcesense.spatial import Wrench

__all__ = [
    "ADAPTIVE_WINDOW",
    "AXES",
    "ContactWrenchEstimate",
    "DEFAULT_DAMPING",
    "DEFAULT_RTOL",
    "ObservabilityReport",
    "analyze_observability",
    "damping_value",
    "describe_direction",
    "noise_cov",
    "padded_svd",
    "point_mesh_distance",
    "solver_setup",
]

AXES = ("fx", "fy", "fz", "mx", "my", "mz")
DEFAULT_RTOL = 1e-2
DEFAULT_DAMPING = 1e-6
ADAPTIVE_WINDOW = 0.1
_NULL_TOL = 1e-6
BoolArray = NDArray[np.bool_]
Damping = float | str


def _ro(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def noise_cov(noise: FloatArray | None) -> FloatArray | None:
    """Σ_τ (nv, nv) from a (nv,) std [N·m] or a (nv, nv) covariance [N²·m²]; None stays None."""
    return None if noise is None else (noise if noise.ndim == 2 else np.diag(noise**2))


def _fmt(v: FloatArray) -> str:
    return "[" + ", ".join(f"{x + 0.0:.2f}" for x in np.round(v, 2) + 0.0) + "]"


def describe_direction(u: ArrayLike, frame: str = "world") -> str:
    """Readable text for a unit direction u = [f; m] in wrench space (its sign is arbitrary).

    Example: ``"force along [0.00, 0.00, 1.00] (world)"``; a mixed direction reads
    ``"force [..] with moment [..] (world, moment about the contact point)"``.
    """
    v = np.asarray(u, dtype=float)
    if not np.any(v):
        return f"no direction (zero vector, {frame})"
    v = v * np.sign(v[np.argmax(np.abs(v))] or 1.0)  # largest component positive
    f, m = v[:3], v[3:]
    nf, nm = float(np.linalg.norm(f)), float(np.linalg.norm(m))
    if nm < 1e-6 * max(nf, 1e-300):
        return f"force along {_fmt(f / nf)} ({frame})"
    if nf < 1e-6 * nm:
        return f"moment about {_fmt(m / nm)} ({frame})"
    return f"force {_fmt(f)} with moment {_fmt(m)} ({frame}, moment about the contact point)"


@dataclass(frozen=True, eq=False)
class ObservabilityReport:
    """What the joints can see of a wrench on ``link`` in one configuration.

    Attributes:
        link: the link the contact is on.
        model: (6,) bool, the estimated components of [fx fy fz mx my mz] (the others are fixed
            at zero by the contact model).
        singular_values: (k,) σ of J (the selected rows of J_c), descending [m for force rows,
            - for moment rows]; zeros pad k > nv.
        directions: (k, 6) the wrench directions u_i (rows, world axes), same order.
        std_along: (k,) noise-propagated std of the coefficient along each direction [N or
            N·m]; NaN without a noise model, inf where σ = 0.
        unobservable: (k,) bool per direction.
        reasons: (k,) ``"rank"``, ``"noise"`` or ``""`` (observable) per direction.
        component_observable: (6,) bool per component (True also for those fixed by the model).
        rtol: the relative singular-value threshold used.
        max_std: the noise threshold used [N, N·m], or None.
    """

    link: str
    model: BoolArray
    singular_values: FloatArray
    directions: FloatArray
    std_along: FloatArray
    unobservable: BoolArray
    reasons: tuple[str, ...]
    component_observable: BoolArray
    rtol: float
    max_std: float | None

    @property
    def rank(self) -> int:
        """Number of observable directions."""
        return int(np.count_nonzero(~self.unobservable))

    @property
    def is_observable(self) -> bool:
        """True when every estimated direction can be seen."""
        return not bool(self.unobservable.any())

    @property
    def condition_number(self) -> float:
        """σ_max / σ_min (inf at a rank drop)."""
        s = self.singular_values
        return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")

    @property
    def unobservable_directions(self) -> FloatArray:
        """(r, 6) the blind directions (rows, world axes)."""
        return self.directions[self.unobservable]

    @property
    def descriptions(self) -> tuple[str, ...]:
        """One readable line per blind direction, e.g. ``"force along [..] (world)"``."""
        return tuple(describe_direction(u) for u in self.unobservable_directions)

    def summary(self) -> str:
        """Multi-line text: rank, singular values and each blind direction with its reason."""
        s = ", ".join(f"{x:.3g}" for x in self.singular_values)
        lines = [f"contact on {self.link}: rank {self.rank}/{len(self.singular_values)}, σ = {s}"]
        for i in np.flatnonzero(self.unobservable):
            why = (
                f"σ = {self.singular_values[i]:.2g} ≤ {self.rtol:g}·σ_max"
                if self.reasons[i] == "rank"
                else f"std {self.std_along[i]:.3g} > max_std {self.max_std:g}"
            )
            lines.append(f"  cannot see {describe_direction(self.directions[i])}: {why}")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()

    def raise_if_unobservable(self) -> None:
        """Raise :class:`ObservabilityError` (listing the blind directions) unless observable."""
        if not self.is_observable:
            raise ObservabilityError(
                f"{self.summary()}\nthose directions of the wrench cannot be estimated from "
                "the joint torques: estimate fewer components (model='force' or a mask), use "
                "another configuration, or read ContactWrenchEstimate.min_norm_vector",
                unobservable=self.descriptions,
            )


def _embed(model: BoolArray, rows: FloatArray) -> FloatArray:
    out = np.zeros((rows.shape[0], 6))
    out[:, model] = rows
    return out


def analyze_observability(
    J: FloatArray,
    model: BoolArray,
    *,
    link: str,
    svd: tuple[FloatArray, FloatArray, FloatArray] | None = None,
    torque_cov: FloatArray | None = None,
    rtol: float = DEFAULT_RTOL,
    max_std: float | None = None,
) -> ObservabilityReport:
    """Analyse J (k × nv, the rows of J_c selected by ``model``); criteria in the module doc.

    Args:
        J: (k, nv) selected contact Jacobian rows.
        model: (6,) bool mask with k True entries.
        link: the link name (for messages).
        svd: ``(U, s, Vt)`` of J from :func:`padded_svd`, if already computed.
        torque_cov: (nv, nv) torque noise covariance Σ_τ [N²·m²], or None.
        rtol: relative singular-value threshold.
        max_std: noise threshold [N, N·m] (needs ``torque_cov``), or None.
    """
    U, s, Vt = svd if svd is not None else padded_svd(J)
    k = len(s)
    smax = float(s[0]) if k else 0.0
    rank_bad = s <= rtol * smax if smax > 0 else np.ones(k, dtype=bool)
    std = np.full(k, np.nan)
    if torque_cov is not None:
        var = np.einsum("ij,jk,ik->i", Vt, torque_cov, Vt)
        with np.errstate(divide="ignore"):
            std = np.where(s > 0, np.sqrt(np.maximum(var, 0.0)) / np.where(s > 0, s, 1.0), np.inf)
    noise_bad = (std > max_std) if (max_std is not None and torque_cov is not None) else False
    bad = rank_bad | noise_bad
    reasons = tuple(
        "rank" if r else ("noise" if b else "") for r, b in zip(rank_bad, bad, strict=True)
    )
    directions = _embed(model, U.T)
    comp = np.ones(6, dtype=bool)
    if bad.any():
        comp = np.sqrt((directions[bad] ** 2).sum(axis=0)) <= _NULL_TOL
    return ObservabilityReport(
        link, _ro(model.copy()), _ro(s.copy()), _ro(directions), _ro(std), _ro(bad), reasons,
        _ro(comp), float(rtol), max_std,
    )  # fmt: skip


def padded_svd(J: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """SVD of J (k × nv) with U (k, k), s (k,) descending and Vt (k, nv); s padded with zeros.

    Where k > nv the extra directions have σ = 0 and zero rows in Vt.
    """
    k, nv = J.shape
    U, s, Vt = np.linalg.svd(J, full_matrices=True)
    if k > nv:
        s = np.concatenate([s, np.zeros(k - nv)])
        Vt = np.vstack([Vt, np.zeros((k - nv, nv))])
    return U, s, Vt[:k]


def damping_value(damping: float | str, s: FloatArray) -> float:
    """The damping λ added to J·Jᵀ for singular values ``s`` (descending).

    Args:
        damping: a fixed λ ≥ 0 [m² for force rows] (default :data:`DEFAULT_DAMPING` = 1e-6), or
            ``"adaptive"``: λ = λ₀ + max(ε² − σ_min², 0) with λ₀ = :data:`DEFAULT_DAMPING` and
            ε = :data:`ADAPTIVE_WINDOW`·σ_max (0.1·σ_max), the classic damping that grows
            smoothly from λ₀ to λ₀ + ε² as σ_min falls from ε to 0 (Nakamura & Hanafusa 1986;
            Chiaverini 1997), so a near-singular direction is damped, not amplified.
        s: the singular values of J, descending.

    Raises:
        InputError: a negative or unknown damping.
    """
    if isinstance(damping, str):
        if damping != "adaptive":
            raise InputError(
                f"damping must be a number >= 0 or 'adaptive', got {damping!r}", field="damping"
            )
        eps = ADAPTIVE_WINDOW * float(s[0]) if len(s) else 0.0
        smin = float(s[-1]) if len(s) else 0.0
        return DEFAULT_DAMPING + max(eps * eps - smin * smin, 0.0)
    lam = float(damping)
    if not np.isfinite(lam) or lam < 0:
        raise InputError(f"damping must be finite and >= 0, got {damping!r}", field="damping")
    return lam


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


@dataclass(frozen=True, eq=False)
class ContactWrenchEstimate:
    """An estimated contact wrench, world axes, moment about the contact point (read-only).

    Attributes:
        link, point_in_link: the contact [m, link frame]. model: (6,) estimated components.
        vector: (6,) [fx fy fz mx my mz] [N, N·m]; NaN where unobservable, 0 where the model
            fixes a component (the moment of a point contact).
        observable: (6,) bool, False exactly where ``vector`` is NaN.
        min_norm_vector: (6,) the damped least-squares solution with zero along every blind
            direction: the projection onto what the joints can see, NOT the true wrench.
        damping: the λ used. jacobian: (k, nv) J. tau_ext: (nv,) the torques used [N·m].
        t: time stamp [s] or None. valid: False when the torque input was flagged invalid.
        rtol, max_std: the observability thresholds (:mod:`.observability`).
    """

    link: str
    point_in_link: FloatArray
    model: BoolArray
    vector: FloatArray
    observable: BoolArray
    min_norm_vector: FloatArray
    damping: float
    jacobian: FloatArray
    tau_ext: FloatArray
    t: float | None
    valid: bool
    rtol: float
    max_std: float | None
    noise: FloatArray | None = field(default=None, repr=False)
    precomputed_report: ObservabilityReport | None = field(default=None, repr=False)

    @property
    def force(self) -> FloatArray:
        """(3,) force [N], world axes (NaN where unobservable)."""
        return self.vector[:3]

    @property
    def torque(self) -> FloatArray:
        """(3,) moment about the contact point [N·m], world axes (NaN where unobservable)."""
        return self.vector[3:]

    @property
    def is_observable(self) -> bool:
        """True when every component is determined."""
        return bool(self.observable.all())

    @cached_property
    def report(self) -> ObservabilityReport:
        """The :class:`ObservabilityReport` (singular values, blind directions)."""
        if self.precomputed_report is not None:
            return self.precomputed_report
        return analyze_observability(
            self.jacobian, self.model, link=self.link, svd=self._svd, torque_cov=self.torque_cov,
            rtol=self.rtol, max_std=self.max_std,
        )  # fmt: skip

    @property
    def wrench(self) -> Wrench:
        """The :class:`Wrench` in ``"world"`` about the contact point.

        Raises:
            ObservabilityError: some component is unobservable (read :attr:`vector`, where it
                is NaN, or :attr:`min_norm_vector`).
        """
        if not self.is_observable:
            raise ObservabilityError(
                f"the wrench on {self.link} is not fully observable "
                f"({', '.join(self.report.descriptions)}); read .vector (NaN there) or "
                ".min_norm_vector",
                unobservable=self.report.descriptions,
            )
        return Wrench(self.force, self.torque, "world", f"{self.link} contact")

    @cached_property
    def torque_cov(self) -> FloatArray | None:
        """Σ_τ (nv, nv) used [N²·m²], or None."""
        return noise_cov(self.noise)

    @cached_property
    def _svd(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        return padded_svd(self.jacobian)

    @cached_property
    def min_norm_covariance(self) -> FloatArray | None:
        """(6, 6) covariance of :attr:`min_norm_vector` (A·Σ_τ·Aᵀ) [N², N·m²], or None."""
        cov = self.torque_cov
        if cov is None:
            return None
        U, s, Vt = self._svd
        den = s * s + self.damping
        c = np.where(self.report.unobservable | (den <= 0), 0.0, s / np.where(den > 0, den, 1))
        A = (U * c) @ Vt
        out = np.zeros((6, 6))
        out[np.ix_(self.model, self.model)] = A @ cov @ A.T
        return _ro(out)

    @cached_property
    def covariance(self) -> FloatArray | None:
        """(6, 6) covariance of :attr:`vector`: NaN rows/columns where it is NaN, or None."""
        c = self.min_norm_covariance
        if c is None:
            return None
        c = c.copy()
        c[~self.observable] = np.nan
        c[:, ~self.observable] = np.nan
        return _ro(c)

    @property
    def std(self) -> FloatArray | None:
        """(6,) standard uncertainty of :attr:`vector` [N, N·m] (noise only), or None."""
        c = self.covariance
        return None if c is None else np.sqrt(np.diagonal(c))

    @cached_property
    def residual(self) -> FloatArray:
        """(nv,) τ_ext − J_cᵀ·Ŵ [N·m] with Ŵ = :attr:`min_norm_vector`."""
        return _ro(self.tau_ext - self.jacobian.T @ self.min_norm_vector[self.model])

    @property
    def residual_norm(self) -> float:
        """‖residual‖ [N·m]."""
        return float(np.linalg.norm(self.residual))


def _fast(J: FloatArray, tau: FloatArray, lam: float, rtol2: float, floor2: float) -> Any:
    """Solve when J is sure to be well conditioned, else None (then the SVD path decides).

    σ_min² ≥ 1/tr((J·Jᵀ + λI)⁻¹) − λ and σ_max² ≤ tr(J·Jᵀ): both bounds passing the thresholds
    prove every direction observable without an SVD.
    """
    k = J.shape[0]
    if k == 3:  # closed-form 3×3 inverse: no LAPACK call on the point-contact path
        a00, a01, a02, _, a11, a12, _, _, a22 = J.dot(J.T).ravel().tolist()
        b0, b1, b2 = J.dot(tau).tolist()
        tr = a00 + a11 + a22
        a00, a11, a22 = a00 + lam, a11 + lam, a22 + lam
        c00, c01, c02 = a11 * a22 - a12 * a12, a02 * a12 - a01 * a22, a01 * a12 - a02 * a11
        c11, c12, c22 = a00 * a22 - a02 * a02, a01 * a02 - a00 * a12, a00 * a11 - a01 * a01
        det = a00 * c00 + a01 * c01 + a02 * c02
        if not det > 0.0:
            return None
        s2 = det / (c00 + c11 + c22) - lam
        if not (s2 > rtol2 * tr and s2 > floor2):
            return None
        inv = 1.0 / det
        return (
            (c00 * b0 + c01 * b1 + c02 * b2) * inv,
            (c01 * b0 + c11 * b1 + c12 * b2) * inv,
            (c02 * b0 + c12 * b1 + c22 * b2) * inv,
        )
    A = J.dot(J.T)
    tr = sum(A.ravel().tolist()[:: k + 1])
    A.flat[:: k + 1] += lam
    try:
        Ai = np.linalg.inv(A)
    except np.linalg.LinAlgError:
        return None
    tri = sum(Ai.ravel().tolist()[:: k + 1])
    s2 = 1.0 / tri - lam if tri > 0 else -1.0
    return Ai.dot(J.dot(tau)) if (s2 > rtol2 * tr and s2 > floor2) else None


_PAD3 = (0.0, 0.0, 0.0)


def solver_setup(
    link: str, point_in_link: FloatArray, model: BoolArray, damping: Damping, rtol: float,
    max_std: float | None,
) -> dict[str, Any]:  # fmt: skip
    """What :func:`_solve` needs besides the data, computed once per estimator."""
    static = {"link": link, "point_in_link": point_in_link, "model": model, "rtol": rtol,
              "max_std": max_std}  # fmt: skip
    fast = dict(static, observable=_ro(np.ones(6, dtype=bool)), precomputed_report=None)
    return {
        "static": static, "fast": fast, "damping": damping, "rtol2": rtol * rtol,
        "lam": None if isinstance(damping, str) else float(damping),
        "point_force": bool(model[:3].all() and not model[3:].any()),
    }  # fmt: skip


def _solve(
    J: FloatArray, tau: FloatArray, noise: FloatArray | None, big: float, t: float | None,
    valid: bool, setup: dict[str, Any],
) -> ContactWrenchEstimate:  # fmt: skip
    """The one solver behind the batch functions and the streaming estimator."""
    st = setup["static"]
    w, lam = None, setup["lam"]
    if lam is not None:
        floor2 = 0.0
        if st["max_std"] is not None and noise is not None:
            floor2 = (big / st["max_std"]) ** 2
            floor2 = floor2 if floor2 == floor2 else math.inf  # NaN std: let the SVD decide
        w = _fast(J, tau, lam, setup["rtol2"], floor2)
    est = object.__new__(ContactWrenchEstimate)  # a frozen dataclass, filled without __init__
    d = est.__dict__
    if w is not None:
        if setup["point_force"]:
            vec = np.array(w + _PAD3)
        else:
            vec = np.zeros(6)
            vec[st["model"]] = w
        vec.setflags(write=False)
        d.update(setup["fast"])  # the static fields, all observable, no report
        d["vector"] = d["min_norm_vector"] = vec
    else:
        U, s, Vt = svd = padded_svd(J)
        report = analyze_observability(
            J, st["model"], link=st["link"], svd=svd, torque_cov=noise_cov(noise),
            rtol=st["rtol"], max_std=st["max_std"],
        )  # fmt: skip
        lam = damping_value(setup["damping"], s)
        den = s * s + lam
        c = np.where(report.unobservable | (den <= 0), 0.0, s / np.where(den > 0, den, 1))
        mn = np.zeros(6)
        mn[st["model"]] = U @ (c * (Vt @ tau))
        obs = report.component_observable
        d.update(st)
        d["vector"] = _ro(np.where(obs, mn, np.nan))
        d["min_norm_vector"], d["observable"], d["precomputed_report"] = _ro(mn), obs, report
    J.setflags(write=False)
    d["damping"] = lam
    d["jacobian"] = J
    d["tau_ext"] = tau
    d["t"] = t
    d["valid"] = valid
    d["noise"] = noise
    return est

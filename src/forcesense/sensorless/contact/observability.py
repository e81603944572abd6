"""What a contact on one link can reveal: singular values, blind directions, the criteria.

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

The damped least-squares solve that uses this analysis is :mod:`.solve`; the torque noise
model (Σ_τ) is :mod:`.noise`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from forcesense._moved import renamed_names
from forcesense._validate import FloatArray, readonly
from forcesense.errors import ObservabilityError

__all__ = [
    "AXES",
    "DEFAULT_RTOL",
    "NULL_TOL",
    "BoolArray",
    "ObservabilityReport",
    "analyze_observability",
    "describe_direction",
    "observable_components",
    "padded_svd",
]

AXES = ("fx", "fy", "fz", "mx", "my", "mz")
DEFAULT_RTOL = 1e-2
NULL_TOL = 1e-6
"""A component is blind when the blind subspace weighs more than this on it [-]."""
BoolArray = NDArray[np.bool_]

# names that moved to other modules in 0.2.0
_MOVED = {
    "ADAPTIVE_WINDOW": "forcesense.sensorless.contact.solve.ADAPTIVE_WINDOW",
    "DEFAULT_DAMPING": "forcesense.sensorless.contact.solve.DEFAULT_DAMPING",
    "ContactWrenchEstimate": "forcesense.sensorless.contact.solve.ContactWrenchEstimate",
    "damping_value": "forcesense.sensorless.contact.solve.damping_value",
    "solver_setup": "forcesense.sensorless.contact.solve.solver_setup",
    "noise_cov": "forcesense.sensorless.contact.noise.noise_cov",
    "point_mesh_distance": "forcesense.robot.meshes.point_mesh_distance",
}

__getattr__ = renamed_names(__name__, _MOVED)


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
    comp = observable_components(directions[bad])
    return ObservabilityReport(
        link, readonly(model, copy=True), readonly(s, copy=True), readonly(directions),
        readonly(std), readonly(bad), reasons, readonly(comp), float(rtol), max_std,
    )  # fmt: skip


def observable_components(blind_directions: FloatArray) -> BoolArray:
    """(6,) bool: the components [fx fy fz mx my mz] on which no blind direction weighs.

    Args:
        blind_directions: (r, 6) the unobservable directions (rows, unit, in the axes the
            components are read in); r = 0: every component is observable.

    A component is blind when the blind subspace's weight on it, sqrt(Σ_i u_i[c]²), exceeds
    :data:`NULL_TOL`.
    """
    if not len(blind_directions):
        return np.ones(6, dtype=bool)
    return np.sqrt((blind_directions**2).sum(axis=0)) <= NULL_TOL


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

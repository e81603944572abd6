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

The pair search itself is :mod:`.pairs`. (``ContactEstimate``, this module's name for one
contact of the answer until 0.1, is :class:`LocalizedContact` since 0.2.0:
:class:`forcesense.ftsensor.compensator.ContactEstimate` is another thing.)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from forcesense._moved import renamed_names
from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.sensorless.contact.localization.localizer import ContactLocalizer
from forcesense.sensorless.contact.localization.pointfit import (
    DEFAULT_BASE_NOISE,
    base_equations,
)
from forcesense.sensorless.contact.localization.results import ContactLocalization
from forcesense.sensorless.contact.noise import whitening_matrix
from forcesense.sensorless.contact.pairs import (
    CandidateLink,
    PairSearch,
    candidate_links,
    distal_seeds,
    refine_pair,
)
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate

__all__ = [
    "TWO_CONTACT_PARAMETERS",
    "LocalizedContact",
    "TwoContactFit",
    "TwoContactLocalization",
    "localize_two_contacts",
]

TWO_CONTACT_PARAMETERS = 10  # 2 × (3 force components + 2 surface coordinates)
_SPREAD_CHI2 = 6.0  # χ² margin of the pairs that "fit about as well"
_KEEP = 6  # best pairs carried from one alternation round to the next
_RENAMED = {"ContactEstimate": "LocalizedContact"}

__getattr__ = renamed_names(__name__, _RENAMED)


@dataclass(frozen=True, eq=False)
class LocalizedContact:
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
        contacts: their :class:`LocalizedContact` s, same order.
        chi2: weighted residual χ² of both contacts together [-] (torques, and the base
            wrench's six residuals when given).
        rms_residual: RMS over the joints of τ_ext − J_p1ᵀ·f1 − J_p2ᵀ·f2 [N·m].
        n_equations: equations m (nv, + 6 with a base wrench).
        n_parameters: min(10, m) [-].
    """

    links: tuple[str, str]
    contacts: tuple[LocalizedContact, LocalizedContact]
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
    def contacts(self) -> tuple[LocalizedContact, ...]:
        """The winning model's contacts (one or two)."""
        if self.n_contacts == 2:
            return self.pair.contacts
        s = self.single
        return (LocalizedContact(s.link, s.point_in_link, s.point_in_world, s.normal_in_world,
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


def _estimate(link: CandidateLink, p: FloatArray, n: FloatArray, f: FloatArray,
              spread: float) -> LocalizedContact:  # fmt: skip
    p, n, f = np.array(p, dtype=float), np.array(n, dtype=float), np.array(f, dtype=float)
    pw = link.R @ p + link.o
    for x in (p, pw, n, f):
        x.setflags(write=False)
    return LocalizedContact(link.name, p, pw, n, f, spread)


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
    nv = localizer.robot.nv
    L = localizer.whitening
    if isinstance(tau_ext, ExternalTorqueEstimate):
        if tau_ext.std is not None:
            L = whitening_matrix(tau_ext.std, nv)
        tau_ext = tau_ext.tau_ext
    if L is None:  # pragma: no cover - localize() raised already
        raise InputError("no torque noise", field="torque_noise")
    qq = as_float_array(q, "q", shape=(nv,))
    tau = as_float_array(tau_ext, "tau_ext", shape=(nv,))
    base = None if base_wrench is None else base_equations(base_wrench, base_noise)
    names = list(single.fits)
    data, tw = candidate_links(localizer, names, qq, L, tau, base)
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
        search = PairSearch(a, b, tw, mu)
        search.scan(distal_seeds(a, b, L, tau, mu, seeds, 2 * spacing), fixed_is_a=False)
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
        refined = refine_pair(localizer, qq, a, b, i, j, f, tw)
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

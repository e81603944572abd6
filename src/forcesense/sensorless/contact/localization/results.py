"""What a single-contact localization returns: the best fit per link and the chosen one.

:class:`LinkFit` is the best point contact on one link; :class:`ContactLocalization` the
answer over all candidate links, with the link probabilities (Akaike weights), the margin to
the runner-up, the point spread and the goodness of fit (:attr:`ContactLocalization.p_value`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from scipy.special import chdtrc  # χ²'s survival function (scipy.stats.chi2.sf's own)

from forcesense._validate import FloatArray

__all__ = ["DEFAULT_MAX_SPREAD", "ContactLocalization", "LinkFit"]

DEFAULT_MAX_SPREAD = 0.02
"""Largest point spread [m] of an answer not flagged ambiguous (``is_ambiguous``)."""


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
            within 6 of the link's best sample and to its refined points within 6 of its χ².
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
    """Where a single point contact is on the robot's surface (package docstring).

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
        model_std: (nv,) the model-error part of the noise model, √diag(Σ_model) [N·m]
            (``model_error`` of :class:`ContactLocalizer`), or None without one.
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
    model_std: FloatArray | None = None

    @property
    def p_value(self) -> float:
        """P(χ²_dof ≥ chi2): the probability that noise alone gives a χ² this large [-].

        1 when dof = 0 (the fit is exact by construction).
        """
        if self.dof <= 0:
            return 1.0
        return float(chdtrc(self.dof, self.chi2))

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

    def is_ambiguous(self, min_probability: float = 0.9,
                     max_spread: float = DEFAULT_MAX_SPREAD) -> bool:  # fmt: skip
        """True when the link or the point is not determined.

        Args:
            min_probability: the chosen link needs at least this probability [-].
            max_spread: ``point_spread`` may be at most this [m]: the samples that fit about
                as well (χ² within 6 of the best: a 95 % region for the 2 surface
                coordinates) all lie within this distance, so an answer not flagged is
                within about ``max_spread`` of the contact.
        """
        return self.probability < min_probability or self.point_spread > max_spread

    @property
    def ambiguous(self) -> bool:
        """:meth:`is_ambiguous` with its defaults (link probability < 0.9 or spread > 2 cm)."""
        return self.is_ambiguous()

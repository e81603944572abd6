"""Tracking one contact over time on the robot's surface: a contact particle filter.

In the spirit of Manuelli and Tedrake's contact particle filter ("Localizing external contact
using proprioceptive sensors: the contact particle filter", IROS 2016). Each particle is a
contact hypothesis: a link, a point on its collision mesh (link frame) and that mesh
triangle's outward normal. Per update (:meth:`ContactTracker.update`), with the torques
whitened by the noise (Lᵀ·L = Σ_τ⁻¹, τ_w = L·τ_ext, B = L·[J_v; J_ω]ᵀ = [B_v, B_ω]) and r the
particle's offset from its link origin in world axes:

    M(r) = B_v + B_ω·S(r),   f* = argmin_f |τ_w − M(r)·f|²   (a 3 × 3 normal equation)

the force is then kept inside the friction cone (pushing into the surface, |f_t| ≤ μ·|f_n|)
by projecting f* onto it, and the particle's score is χ² = |τ_w − M(r)·f|² at that force (an
upper bound of the cone-constrained optimum, exact whenever f* already lies in the cone, as it
does near the true contact). All particles are evaluated in one batch.

**Steps.** Motion: every particle takes a Gaussian step of ``diffusion`` [m] in its tangent
plane and is put back on its link's mesh (snapped to the nearest surface sample of the same
link, then to the closest point of that sample's triangle), so hypotheses move continuously
on the surface, not on the sampling grid; ``diffusion`` should be a few times the contact's
motion per update (a finger at 15 cm/s moves 0.15 mm per sample at 1 kHz). Weights
w ∝ exp(−χ²/2); ``n_eff`` = 1/Σw² before the particles are resampled (systematic
resampling, every update). A fraction ``reseed_fraction``
is redrawn every update at random surface samples of all links (to notice a switch of link);
as draws from the prior "the contact jumped", their weight carries the factor
``jump_probability`` / ``reseed_fraction``, so a redrawn particle takes over only if it fits
far better (without it, 5 % redrawn particles per update lent every
near-equal fit elsewhere on the link the weight of the tracked one, and the estimate jumped).

**Window.** The contact force of a hand changes slowly against a 1 kHz stream: the mean of
``window`` successive τ_ext has 1/√window of the noise. At the end of each window the mean is
localized (:meth:`.ContactLocalizer.localize`, whitened as √window·mean) and 30 % of the
particles (the worst) are re-seeded at its answer; when it fits the window's mean better
than every tracked particle by ``window_margin``, 70 %. This pins slow and static contacts
(a press held on a virtual button) that the particles alone leave on a neighbouring
near-equal fit, and pulls the particles along directions in which one sample barely
constrains the point (where they otherwise lag a sliding finger).

**Events.** The no-contact test is the whitened torque energy |τ_w|² (χ² with nv degrees of
freedom under noise alone): above ``onset_chi2`` a contact starts, seeded by a cold start
(:meth:`.ContactLocalizer.localize`): most particles around its point, the rest around the
best point of every other link; below ``release_chi2`` (lower, a hysteresis) the contact is
released and the state is "no contact". When the best particle fits poorly (χ² above
``refit_chi2``: the contact jumped, e.g. to another link) a fresh localization re-seeds half
of the particles in the same update.

**Estimate.** The link holding the largest weight; the point is the weighted mean of that
link's particles within 15 mm of its best one (particles split between two near-equal fits
would otherwise average to a point between them), put back on the surface, the force the
weighted mean of theirs; ``spread`` is the weighted RMS distance of all that link's particles
from the point [m]. Observability caveats are those of
:mod:`.localization` (links before 5 on the Panda are not localized by torques alone).

The particles' geometry and batched score are :mod:`.particles`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.special import chdtri  # χ²'s inverse survival function (scipy.stats.chi2.isf's)

from forcesense._validate import FloatArray, as_float_array, readonly
from forcesense.errors import InputError
from forcesense.robot.model import RobotModel
from forcesense.sensorless.contact.localization.localizer import ContactLocalizer
from forcesense.sensorless.contact.localization.pointfit import link_kinematics
from forcesense.sensorless.contact.localization.results import ContactLocalization
from forcesense.sensorless.contact.localization.surface import SurfaceSampling
from forcesense.sensorless.contact.noise import whitening_matrix
from forcesense.sensorless.contact.particles import LinkSurfaces, score_particles
from forcesense.sensorless.estimation.estimator import checked_time
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate, real_values

__all__ = ["ContactTracker", "TrackState"]

IntArray = NDArray[np.int64]
_WINDOW_SHARE = 0.3  # particles seeded at each window's localization when it is no better
_MODE_RADIUS = 0.015  # [m] particles this close to the best one make the estimate


@dataclass(frozen=True, eq=False)
class TrackState:
    """The tracker's estimate after one update (arrays read-only; None without contact).

    Attributes:
        contact: True while a contact is tracked.
        link: the contact's link, or None.
        point_in_link, point_in_world: the contact point [m], or None.
        normal_in_world: outward unit surface normal there [-], or None.
        force_in_world: the force the environment applies to the robot there [N], or None.
        spread: weighted RMS distance of the chosen link's particles from the point [m] (nan
            without contact).
        chi2: χ² = |L·(τ_ext − J_pᵀ·f)|² of the best particle [-]; without contact the
            torque energy |L·τ_ext|² [-].
        n_eff: effective number of particles 1/Σw² before resampling [-] (0 without contact).
        link_probability: weight held by the chosen link's particles [-] (0 without contact).
        event: "onset", "release", "switch" (of link) or None.
        relocalized: True when a cold start seeded particles in this update.
        t: time stamp [s] (from an :class:`ExternalTorqueEstimate`) or None.
    """

    contact: bool
    link: str | None
    point_in_link: FloatArray | None
    point_in_world: FloatArray | None
    normal_in_world: FloatArray | None
    force_in_world: FloatArray | None
    spread: float
    chi2: float
    n_eff: float
    link_probability: float = 0.0
    event: str | None = None
    relocalized: bool = False
    t: float | None = None


def _number(value: object, name: str, lo: float, hi: float, *, lo_open: bool = False) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        v = float(value)  # type: ignore[arg-type]
        ok = (v > lo if lo_open else v >= lo) and v <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise InputError(f"{name} must be a number in {bracket}{lo}, {hi}], got {value!r}",
                         field=name)  # fmt: skip
    return float(value)  # type: ignore[arg-type]


class ContactTracker:
    """Track a single contact on the robot's surface over time (module docstring).

    ::

        sampling = SurfaceSampling.from_robot(robot, ["panda_link5", "panda_link6",
                                                      "panda_link7"])
        tracker = ContactTracker(robot, sampling, torque_noise=0.02, seed=0)
        for q, tau_ext in stream:
            state = tracker.update(q, tau_ext)
            if state.contact:
                print(state.link, state.point_in_world, state.force_in_world)

    Args:
        robot: the model.
        sampling: surface samples of the candidate links (:meth:`SurfaceSampling.from_robot`).
        torque_noise: std of τ_ext (scalar or (nv,)) [N·m] or its (nv, nv) covariance.
        links: candidate links (default: all of ``sampling``'s).
        n_particles: number of contact hypotheses, 10–5000.
        diffusion: std of each particle's step on the surface per update [m], (0, 0.1]; a
            few times the contact's motion per update (module docstring).
        friction: friction coefficient μ ≥ 0 of the cone the force must lie in [-].
        reseed_fraction: fraction of the particles redrawn at random surface samples every
            update, [0, 0.5].
        jump_probability: prior probability per update that the contact jumps to a random
            point of the surface, (0, 1]: a redrawn particle's weight carries the factor
            jump_probability / reseed_fraction, so it takes over only when it fits far better
            than the tracked ones (a jump the tracked particles cannot follow at all, χ²
            above ``refit_chi2``, re-localizes instead) [-].
        onset_chi2: |L·τ_ext|² above which a contact starts (default: the 1 − 10⁻⁶ quantile of
            χ² with nv degrees of freedom) [-].
        release_chi2: |L·τ_ext|² below which it is released (default: the 0.999 quantile;
            at most ``onset_chi2``) [-].
        refit_chi2: best-particle χ² above which a fresh localization re-seeds half of the
            particles (default: 60) [-].
        settle_factor: a contact is first seen while its force still rises (the cold start
            then fits a weak, poorly determined torque): once |L·τ_ext|² has grown this many
            times since the onset, one more localization re-seeds half of the particles
            (None, the default: never; ``window`` does this better) [-].
        window: updates whose mean τ_ext is localized at the end of each window (module
            docstring), 2–10000; None: no window.
        window_margin: χ² by which the window's localization must beat every tracked
            particle on the window's mean to re-seed 70 % of the particles rather than 30 %
            [-].
        seed: an int or a ``np.random.Generator`` (the only source of randomness).
        localizer: the cold-start localizer (default: a :class:`ContactLocalizer` with the
            same robot, sampling, links, noise and friction).

    Raises:
        InputError: bad arguments; ShapeError: bad torque noise.
    """

    def __init__(
        self, robot: RobotModel, sampling: SurfaceSampling, *, torque_noise: ArrayLike,
        links: Iterable[str] | None = None, n_particles: int = 100, diffusion: float = 0.004,
        friction: float = 0.5, reseed_fraction: float = 0.05, jump_probability: float = 1e-3,
        onset_chi2: float | None = None,
        release_chi2: float | None = None, refit_chi2: float = 60.0,
        settle_factor: float | None = None, window: int | None = 32, window_margin: float = 6.0,
        seed: int | np.random.Generator | None = 0, localizer: ContactLocalizer | None = None,
    ) -> None:  # fmt: skip
        if not isinstance(sampling, SurfaceSampling):
            raise InputError("sampling must be a SurfaceSampling (SurfaceSampling.from_robot)",
                             field="sampling")  # fmt: skip
        if sampling.robot_name != robot.name:
            raise InputError(
                f"sampling was built for robot {sampling.robot_name!r}, not {robot.name!r}",
                field="sampling",
            )
        if isinstance(n_particles, bool) or not (
            isinstance(n_particles, int) and 10 <= n_particles <= 5000
        ):
            raise InputError(f"n_particles must be an integer in [10, 5000], got {n_particles!r}",
                             field="n_particles")  # fmt: skip
        nv = robot.nv
        self.robot, self.sampling, self.nv = robot, sampling, nv
        self.n_particles = n_particles
        self.diffusion = _number(diffusion, "diffusion", 0.0, 0.1, lo_open=True)
        self.friction = _number(friction, "friction", 0.0, 1e3)
        self.reseed_fraction = _number(reseed_fraction, "reseed_fraction", 0.0, 0.5)
        self.jump_probability = _number(jump_probability, "jump_probability", 0.0, 1.0,
                                        lo_open=True)  # fmt: skip
        if onset_chi2 is None:
            self.onset_chi2 = float(chdtri(nv, 1e-6))
        else:
            self.onset_chi2 = _number(onset_chi2, "onset_chi2", 0.0, 1e12, lo_open=True)
        if release_chi2 is None:
            self.release_chi2 = min(float(chdtri(nv, 1e-3)), self.onset_chi2)
        else:
            self.release_chi2 = _number(
                release_chi2, "release_chi2", 0.0, self.onset_chi2, lo_open=True
            )
        self.refit_chi2 = _number(refit_chi2, "refit_chi2", 0.0, 1e12, lo_open=True)
        if window is not None and (isinstance(window, bool) or not isinstance(window, int)
                                   or not 2 <= window <= 10_000):  # fmt: skip
            raise InputError(f"window must be None or an integer in [2, 10000], got {window!r}",
                             field="window")  # fmt: skip
        self.window = window
        self.window_margin = _number(window_margin, "window_margin", 0.0, 1e6)
        self.settle_factor = None if settle_factor is None else _number(
            settle_factor, "settle_factor", 1.0, 1e6, lo_open=True)  # fmt: skip
        if seed is None or (isinstance(seed, int | np.integer) and not isinstance(seed, bool)):
            self._rng = np.random.default_rng(seed)
        elif isinstance(seed, np.random.Generator):
            self._rng = seed
        else:
            raise InputError(f"seed must be an int or a np.random.Generator, got {seed!r}",
                             field="seed")  # fmt: skip
        self._L = whitening_matrix(torque_noise, nv)
        if links is None:
            names: tuple[str, ...] = sampling.link_names
        else:
            names = (links,) if isinstance(links, str) else tuple(links)
            if not names or len(set(names)) != len(names):
                raise InputError(f"links must be distinct link names, at least one, got "
                                 f"{names!r}", field="links")  # fmt: skip
            for name in names:
                sampling[name]
        self.links = names
        if localizer is None:
            localizer = ContactLocalizer(robot, sampling, links=names, torque_noise=torque_noise,
                                         friction=self.friction)  # fmt: skip
        elif not isinstance(localizer, ContactLocalizer):
            raise InputError("localizer must be a ContactLocalizer", field="localizer")
        self.localizer = localizer
        self._ids = [robot.frame_id(k) for k in self.links]
        self._data = robot.model.createData()
        self._surface = LinkSurfaces(sampling, self.links)
        s = self._surface
        self._pts, self._slink, self._tnrm = s.points, s.link, s.face_normals
        self.reset()

    # -------------------------------------------------------------------------- public
    def reset(self) -> None:
        """Forget the contact: the next update starts from "no contact"."""
        self._contact = False
        self._settle_energy = math.inf  # re-localize once the energy exceeds this
        self._last_link: str | None = None
        self._plink = np.zeros(0, dtype=np.int64)  # (P,) link index
        self._p = np.zeros((0, 3))  # (P, 3) points, link frame
        self._face = np.zeros(0, dtype=np.int64)  # (P,) global triangle index
        self._logw = np.zeros(0)  # (P,) log weight factors of this update's proposals
        self._window_sum: FloatArray | None = None  # Σ τ_w over the current window
        self._window_tau = np.zeros(0)  # Σ τ_ext over it
        self._window_n = 0

    @property
    def in_contact(self) -> bool:
        """True while a contact is tracked."""
        return self._contact

    def update(self, q: ArrayLike, tau_ext: ArrayLike | ExternalTorqueEstimate) -> TrackState:
        """One filter step with a configuration and its external torques.

        Args:
            q: (nv,) configuration [rad].
            tau_ext: (nv,) external joint torques [N·m] or an :class:`ExternalTorqueEstimate`
                (its ``tau_ext`` and ``t``; the tracker's noise model is used).

        Raises:
            ShapeError, NonFiniteError: bad q or τ_ext.
        """
        t = None
        if isinstance(tau_ext, ExternalTorqueEstimate):
            t, tau_ext = checked_time(tau_ext.t, "tau_ext.t"), tau_ext.tau_ext
        qq = as_float_array(real_values(q, "q"), "q", shape=(self.nv,))
        tau = as_float_array(real_values(tau_ext, "tau_ext"), "tau_ext", shape=(self.nv,))
        if float(np.abs(tau).max()) > 1e150 or float(np.abs(qq).max()) > 1e6:
            raise InputError("q or τ_ext holds absurd values (q beyond 1e6 rad, τ_ext beyond "
                             "1e150 N·m): wrong units or a corrupt sample?",
                             field="tau_ext")  # fmt: skip
        tw = self._L @ tau
        energy = float(tw @ tw)
        event: str | None = None
        if not self._contact:
            if energy <= self.onset_chi2:
                return self._none(energy, None, t)
            event = "onset"
        elif energy < self.release_chi2:
            self.reset()
            return self._none(energy, "release", t)
        B, R, o = self._kinematics(qq)
        relocalized = False
        if event == "onset":
            self._seed(self._localize(qq, tau), self.n_particles)
            relocalized = True
            factor = self.settle_factor
            self._settle_energy = math.inf if factor is None else factor * energy
        else:
            self._move()
        chi2, f = self._evaluate(B, R, tw)
        settling = energy > self._settle_energy
        if settling:
            self._settle_energy = math.inf  # once per contact
        if (settling or float(np.min(chi2)) > self.refit_chi2) and not relocalized:
            n_new = self.n_particles // 2
            keep = np.argsort(chi2)[: self.n_particles - n_new]
            self._keep(keep)
            self._seed(self._localize(qq, tau), n_new, append=True)
            relocalized = True
            chi2, f = self._evaluate(B, R, tw)
        if self.window is not None and not relocalized:
            relocalized = self._window_step(qq, tau, tw, B, R)
            if relocalized:
                chi2, f = self._evaluate(B, R, tw)
        elif self.window is not None:
            self._window_sum, self._window_n = None, 0
        self._contact = True
        return self._estimate(chi2, f, R, o, event, relocalized, t)

    def _window_step(self, q: FloatArray, tau: FloatArray, tw: FloatArray, B: FloatArray,
                     R: FloatArray) -> bool:  # fmt: skip
        """Accumulate τ over the window; at its end, localize the mean (module docstring)."""
        if self._window_sum is None:
            self._window_sum, self._window_n, self._window_tau = tw.copy(), 1, tau.copy()
            return False
        self._window_sum += tw
        self._window_tau += tau
        self._window_n += 1
        w = self._window_n
        if self.window is None or w < self.window:
            return False
        # the mean over w samples has 1/√w of the noise: √w·mean is whitened like one sample
        scale = math.sqrt(w)
        tw_win = self._window_sum * (scale / w)
        tau_win = self._window_tau * (scale / w)
        self._window_sum, self._window_n = None, 0
        tracked = float(np.min(self._evaluate(B, R, tw_win)[0]))
        found = self._localize(q, tau_win)
        better = found.chi2 + self.window_margin < tracked
        n_new = round((0.7 if better else _WINDOW_SHARE) * self.n_particles)
        chi2_now = self._evaluate(B, R, tw)[0]
        self._keep(np.argsort(chi2_now)[: self.n_particles - n_new])
        self._seed(found, n_new, append=True)
        return True

    # -------------------------------------------------------------------------- internals
    def _none(self, energy: float, event: str | None, t: float | None) -> TrackState:
        return TrackState(False, None, None, None, None, None, math.nan, energy, 0.0, 0.0,
                          event, False, t)  # fmt: skip

    def _kinematics(self, q: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """B (nl, nv, 6) = L·J0ᵀ, R_world_link (nl, 3, 3), origins (nl, 3)."""
        J0, R, o = link_kinematics(self.robot.model, self._data, q, self._ids)
        return np.matmul(self._L, J0.transpose(0, 2, 1)), R, o

    def _localize(self, q: FloatArray, tau: FloatArray) -> ContactLocalization:
        return self.localizer.localize(q, tau, links=self.links)

    def _seed(self, found: ContactLocalization, n: int, *, append: bool = False) -> None:
        """N particles around a localization: 70 % at its point, the rest at other links'."""
        index = {k: i for i, k in enumerate(self.links)}
        n_main = n if len(found.fits) <= 1 else max(1, round(0.7 * n))
        others = [fit for name, fit in found.fits.items()
                  if name != found.link and math.isfinite(fit.chi2)]  # fmt: skip
        centres = [(index[found.link], found.point_in_link)] * n_main
        for k in range(n - n_main):
            if others:
                fit = others[k % len(others)]
                centres.append((index[fit.link], fit.point_in_link))
            else:
                centres.append((index[found.link], found.point_in_link))
        link = np.array([c[0] for c in centres], dtype=np.int64)
        p = np.array([c[1] for c in centres], dtype=float)
        p = p + self._rng.normal(0.0, 0.5 * self.diffusion, p.shape)
        p[0] = found.point_in_link
        p, face = self._surface.snap(link, p)
        if append:
            self._plink = np.concatenate([self._plink, link])
            self._p = np.vstack([self._p, p])
            self._face = np.concatenate([self._face, face])
            top = float(np.max(self._logw)) if len(self._logw) else 0.0
            self._logw = np.concatenate([self._logw, np.full(len(link), top)])
        else:
            self._plink, self._p, self._face = link, p, face
            self._logw = np.zeros(len(link))

    def _keep(self, idx: IntArray) -> None:
        self._plink, self._p, self._face = self._plink[idx], self._p[idx], self._face[idx]
        self._logw = self._logw[idx]

    def _move(self) -> None:
        """Diffuse the particles on the surface; redraw a fraction at random samples."""
        n = self._tnrm[self._face]
        step = self._rng.normal(0.0, self.diffusion, self._p.shape)
        step -= np.einsum("...i,...i->...", step, n)[:, None] * n
        link = self._plink.copy()
        p = self._p + step
        m = round(self.reseed_fraction * len(p))
        if m:
            k = self._rng.integers(0, len(self._pts), m)
            where = self._rng.choice(len(p), m, replace=False)
            p[where], link[where] = self._pts[k], self._slink[k]
            # importance factor (jump prior / proposal): a redrawn particle must fit far
            # better than the tracked ones to take over
            self._logw[where] = float(np.max(self._logw)) + math.log(
                self.jump_probability * len(p) / m)  # fmt: skip
        self._p, self._face = self._surface.snap(link, p)
        self._plink = link

    def _evaluate(self, B: FloatArray, R: FloatArray, tw: FloatArray,
                  points: tuple[IntArray, FloatArray, IntArray] | None = None,
                  ) -> tuple[FloatArray, FloatArray]:  # fmt: skip
        """Per-particle χ² (P,) and cone-projected forces (P, 3) [N], one batch.

        ``points``: (link index, point in link, global triangle) to score instead of the
        particles.
        """
        plink, pts, faces = (self._plink, self._p, self._face) if points is None else points
        return score_particles(B, R, tw, plink, pts, self._tnrm[faces], self.friction)

    def _estimate(
        self, chi2: FloatArray, f: FloatArray, R: FloatArray, o: FloatArray,
        event: str | None, relocalized: bool, t: float | None,
    ) -> TrackState:  # fmt: skip
        lw = self._logw - 0.5 * chi2
        lw -= np.max(lw)
        w = np.exp(lw)
        w /= w.sum()
        n_eff = float(1.0 / np.sum(w * w))
        mass = np.bincount(self._plink, w, len(self.links))
        li = int(np.argmax(mass))
        mine = self._plink == li
        wm = w[mine] / mass[li]
        pm = self._p[mine]
        top = int(np.argmax(wm))
        face = int(self._face[mine][top])
        nrm = self._tnrm[face]
        # the weighted mean of the mode around the best particle (particles split between
        # near-equal fits would otherwise average to a point between them), put on the plane
        # of the best particle's triangle
        near = np.sum((pm - pm[top]) ** 2, axis=1) <= _MODE_RADIUS**2
        wn = wm * near
        p_link = (wn @ pm) / wn.sum()
        p_link = p_link - float((p_link - pm[top]) @ nrm) * nrm
        spread = float(np.sqrt(wm @ np.sum((pm - p_link) ** 2, axis=1)))
        force = (wn @ f[mine]) / wn.sum()
        link = self.links[li]
        if event is None and self._last_link is not None and link != self._last_link:
            event = "switch"
        self._last_link = link
        best = float(np.min(chi2))
        # resample (systematic) for the next update; the weights start equal again (carrying
        # them between updates, resampling only at a low n_eff, changed neither presses nor
        # strokes in bench_touch.py)
        P = self.n_particles
        edges = np.cumsum(w)
        edges[-1] = 1.0
        idx = np.searchsorted(edges, (self._rng.random() + np.arange(P)) / P)
        self._keep(np.minimum(idx, len(w) - 1))
        self._logw = np.zeros(P)
        Rl = R[li]
        return TrackState(
            True, link, readonly(p_link), readonly(Rl @ p_link + o[li]), readonly(Rl @ nrm),
            readonly(force),
            spread, best, n_eff, float(mass[li]), event, relocalized, t,
        )  # fmt: skip

"""Collision detection, isolation and identification hooks on estimated external torques.

**Thresholds** θ_j = c_j·φ_j (:mod:`~forcesense.sensorless.events.thresholds`) are calibrated
on free motion (:func:`~forcesense.sensorless.events.calibration.calibrate_thresholds`); the
estimates may come from any
:class:`~forcesense.sensorless.estimation.protocol.TorqueEstimator` (per sample through
:meth:`CollisionDetector.update`, or a whole
:class:`~forcesense.sensorless.estimation.samples.ExternalTorqueSeries` through
:meth:`CollisionDetector.run`). The results are the types of
:mod:`~forcesense.sensorless.events.reports`.

**Detection and latency.** A collision is declared after ``debounce`` consecutive samples with a
joint in alarm. Through a first-order observer of gain K [1/s] a step A on a joint of threshold
θ is detected −ln(1 − θ/A)/K + (debounce − 1)·dt after it starts (:func:`step_detection_latency`;
a half-sine pulse is slower: its low-pass rises as t²). A slow baseline b (a running mean, then
an exponential average over ``baseline_time``, frozen while in alarm) follows the residual
without contact. **Standstill channel:** once the robot has been still (|q̇| < ``still_velocity``)
for ``baseline_time``, b is the mean residual of that pause and |τ̂_j − b_j| > θ'_j =
still_sigma·noise_j alarms too, so a biased model (whose gravity error takes up θ) keeps
noise-level thresholds at rest. The channel stays on for ``still_grace`` after the robot starts
moving (an impact sets it moving within milliseconds), θ' widened by the rise of θ since the
stop, then hands over to θ alone. A collision ends after ``release_samples`` samples with
no joint in alarm and every |τ̂_j − b_j| < release_fraction·θ'_j (θ' = θ unless detected at
rest). The onset is estimated as the first sample after the last one with all
|τ̂_j − b_j| < onset_fraction·θ'_j, and ``latency`` = detection time − that onset (short of the
true delay by the rise to that level; a noise crossing just before the contact lengthens it).

**Isolation.** On a serial chain a force on link i gives no torque on the joints after i, so
the contact is on the child link of the most distal significant joint: whose 5 ms-averaged
|τ̂_j − b_j| peaked, over the event, at min(isolation_level·θ_j, isolation_sigma·smooth_noise_j)
or more. A force whose line of action passes, within noise, through the next joint axes leaves
their residuals at zero, so the links of the next ``distal_candidates`` joints stay candidates
(:class:`Isolation`); a contact-wrench solver decides between them. Links rigidly fixed to one
joint (hand, fingers) share its residual. The event passed at detection is isolated from its
first samples; the state's isolation is refreshed every sample and the final one comes with
``on_release`` and :meth:`CollisionDetector.run`.

**Localizer** (``localizer=``): the final isolation is refined by a surface point contact fit
(docs/sensorless.md, *Collision detection: the localizer*). **Identification and reactions.**
``identify(link, q, tau_ext)`` runs while a collision is active (every ``identify_every``
samples); ``on_collision(event)`` once at detection, ``on_release(event)`` once at its end.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from forcesense._core import detector_core
from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError, ObservabilityError, ShapeError
from forcesense.recording import Recording
from forcesense.robot.model import RobotModel
from forcesense.sensorless.contact.localization import (
    DEFAULT_MODEL_ERROR,
    ContactLocalizer,
    ModelError,
)
from forcesense.sensorless.estimation.clock import ClockJump
from forcesense.sensorless.estimation.estimator import checked_time
from forcesense.sensorless.estimation.inputs import ImplausibleSampleError, plausible_bounds
from forcesense.sensorless.estimation.samples import (
    ExternalTorqueEstimate,
    ExternalTorqueSeries,
    JointSample,
    finite_float_arrays,
    joint_state,
    real_values,
    samples_of,
)
from forcesense.sensorless.events.isolation import isolate, refine_isolation
from forcesense.sensorless.events.reports import (
    CollisionEvent,
    CollisionLog,
    CollisionState,
    Isolation,
)
from forcesense.sensorless.events.thresholds import (
    CollisionThresholds,
    ThresholdFeatures,
    step_detection_latency,
)

__all__ = ["CollisionDetector", "step_detection_latency"]

_NO_JOINTS = np.zeros(0, dtype=np.intp)
HELD_JUMP = 1.0  # [s] an invalid estimate this far after the last one is a held clock jump
Identify = Callable[[str, FloatArray, FloatArray], object]


class CollisionDetector:
    """Streaming collision detection with isolation and hooks (module docstring).

    Args:
        robot: the nominal model (joint names, kinematic chain, model features).
        thresholds: from :func:`calibrate_thresholds` or built by hand, for ``robot``.
        debounce: consecutive samples in alarm before a collision is declared [-].
        release_fraction, release_samples: a collision ends after ``release_samples`` samples
            with no joint in alarm and every |τ̂_j − b_j| < release_fraction·θ'_j [-].
        onset_fraction: quiet level of |τ̂_j − b_j| for the onset estimate, fraction of θ' [-].
        isolation_level, isolation_sigma: joint j is significant when the peak of its
            5 ms-averaged |τ̂_j − b_j| reaches min(isolation_level·θ_j,
            isolation_sigma·smooth_noise_j) (without noise in the thresholds: the first) [-].
        still_velocity: below this |q̇| [rad/s] (all joints, 50 ms envelope) the robot is
            still; after ``baseline_time`` still, |τ̂_j − b_j| > still_sigma·noise_j also
            alarms (b: the mean residual of that still period), so a biased model keeps
            tight thresholds at rest. None or thresholds without noise: off.
        still_sigma: the standstill level in noise stds [-].
        still_grace: the standstill channel stays on this long [s] after the robot starts
            moving (a contact sets it in motion within milliseconds), its thresholds widened
            by the rise of θ since the stop.
        baseline_time: the time constant of b [s].
        distal_candidates: joints beyond the isolated one whose links stay candidates [-].
        identify: ``identify(link, q, tau_ext) -> result``, or None; an
            :class:`~forcesense.errors.ObservabilityError` it raises gives None.
        identify_every: call ``identify`` every this many samples while active [-].
        identify_min_joints: fewest joints from the base to the contact link for it [-].
        on_collision: called once per collision at detection with its :class:`CollisionEvent`.
        on_release: called once per collision when it ends, with the final event.
        localizer: a :class:`~forcesense.sensorless.contact.localization.ContactLocalizer` for the
            same robot, or None: the final isolation of each event is then refined by the
            surface point contact that best explains the torques (module docstring,
            **Localizer**).
        model_error: the estimator's inertial model error for the localizer's noise model
            (default ``DEFAULT_MODEL_ERROR``: masses ±5 %, centres of mass ±5 mm), or None:
            the torques' noise alone.
        overrule_ratio: the likelihood ratio (≥ 1) another candidate link needs over the
            joint pattern's link before the localizer's answer replaces it [-].
        backend: "compiled" (the steady samples in C++: no collision active, a valid
            estimate) or "numpy"; default :data:`forcesense._core.BACKEND`. Same results.

    Raises:
        InputError: thresholds for other joints, counts < 1, non-positive fractions, a
            model_error that is not a ModelError, overrule_ratio < 1.
    """

    def __init__(
        self, robot: RobotModel, thresholds: CollisionThresholds, *,
        debounce: int = 3, still_velocity: float | None = 0.02, still_sigma: float = 5.0,
        still_grace: float = 0.02, baseline_time: float = 0.5,
        release_fraction: float = 0.8, release_samples: int = 20, onset_fraction: float = 0.5,
        isolation_level: float = 0.5, isolation_sigma: float = 5.0, distal_candidates: int = 1,
        identify: Identify | None = None, identify_every: int = 10, identify_min_joints: int = 3,
        on_collision: Callable[[CollisionEvent], None] | None = None,
        on_release: Callable[[CollisionEvent], None] | None = None,
        localizer: ContactLocalizer | None = None,
        model_error: ModelError | None = DEFAULT_MODEL_ERROR, overrule_ratio: float = 100.0,
        backend: str | None = None,
    ) -> None:  # fmt: skip
        if thresholds.joint_names != robot.joint_names:
            raise InputError(f"thresholds are for joints {thresholds.joint_names}, the robot "
                             f"has {robot.joint_names}; calibrate on this robot",
                             field="thresholds")  # fmt: skip
        counts = {
            "debounce": debounce,
            "release_samples": release_samples,
            "identify_every": identify_every,
            "identify_min_joints": identify_min_joints,
        }
        for name, n in counts.items():
            if int(n) != n or n < 1:
                raise InputError(f"{name} must be a whole number ≥ 1, got {n}", field=name)
        if int(distal_candidates) != distal_candidates or distal_candidates < 0:
            raise InputError(f"distal_candidates must be a whole number ≥ 0, got "
                             f"{distal_candidates}", field="distal_candidates")  # fmt: skip
        self.robot, self.thresholds = robot, thresholds
        self._q_b, self._dq_b = plausible_bounds(robot)
        self.baseline_time = positive(baseline_time, "baseline_time", unit="s")
        self.still_grace = positive(still_grace, "still_grace", allow_zero=True, unit="s")
        self.still_velocity = None if still_velocity is None else positive(
            still_velocity, "still_velocity", unit="rad/s")  # fmt: skip
        raw_noise = np.asarray(np.inf if thresholds.noise is None else thresholds.noise)
        still = positive(still_sigma, "still_sigma") * raw_noise
        self._still_thr = np.where(still > 0, still, np.inf)
        self.debounce, self.release_samples = int(debounce), int(release_samples)
        self.release_fraction = positive(release_fraction, "release_fraction")
        self.onset_fraction = positive(onset_fraction, "onset_fraction")
        self.isolation_level = positive(isolation_level, "isolation_level")
        noise = thresholds.smooth_noise
        sigma_level = positive(isolation_sigma, "isolation_sigma") * np.asarray(
            np.inf if noise is None else noise)  # fmt: skip
        self._sig_abs = np.where(sigma_level > 0, sigma_level, np.inf)
        self.distal_candidates = int(distal_candidates)
        self.identify, self.identify_every = identify, int(identify_every)
        self.identify_min_joints = int(identify_min_joints)
        self.on_collision, self.on_release = on_collision, on_release
        if localizer is not None and localizer.robot.joint_names != robot.joint_names:
            raise InputError("the localizer was built for another robot; build it from the "
                             "same robot model", field="localizer")  # fmt: skip
        if localizer is not None and localizer.whitening is None:
            raise InputError("the localizer needs a torque_noise (e.g. the thresholds' "
                             "smooth_noise)", field="localizer")  # fmt: skip
        self.localizer = localizer
        if model_error is not None and not isinstance(model_error, ModelError):
            raise InputError(f"model_error must be a ModelError or None, got {model_error!r}",
                             field="model_error")  # fmt: skip
        self.model_error = model_error
        ok = isinstance(overrule_ratio, int | float) and not isinstance(overrule_ratio, bool)
        if not (ok and overrule_ratio >= 1.0):  # inf: the localizer never moves the answer
            raise InputError(f"overrule_ratio must be a number ≥ 1, got {overrule_ratio!r}",
                             field="overrule_ratio")  # fmt: skip
        self.overrule_ratio = float(overrule_ratio)
        meshed = set(robot.link_meshes) if robot.geometry is not None else set()
        groups: list[list[str]] = [[] for _ in range(robot.nv)]
        for f in robot.model.frames:  # the links each joint moves rigidly, meshed ones first
            if f.type == pin.FrameType.BODY and f.parentJoint > 0:
                groups[f.parentJoint - 1].append(f.name)
        self._groups = [sorted(g, key=lambda n: n not in meshed) for g in groups]
        self._parents = [int(p) - 1 for p in robot.model.parents[1:]]
        model = robot if thresholds.needs_model else None
        self._features = ThresholdFeatures(model, thresholds.release_time)
        self._c_rows = np.ascontiguousarray(thresholds.matrix.T[: self._features.rows])
        self._zeros = np.zeros(robot.nv)
        self._zeros.setflags(write=False)
        f = self._features
        self._core = detector_core(
            backend, model=None if model is None else robot.model, nv=robot.nv,
            c_rows=self._c_rows, release_time=thresholds.release_time,
            abs_pi=getattr(f, "abs_pi", ()), mass_on_com=getattr(f, "mass_on_com", ()),
            still_velocity=math.nan if still_velocity is None else self.still_velocity,
            baseline_time=self.baseline_time, still_grace=self.still_grace,
            still_thr=np.broadcast_to(self._still_thr, (robot.nv,)),
            onset_fraction=self.onset_fraction,
            debounce=self.debounce, localizer=localizer is not None, state_cls=CollisionState,
        )  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new recording); the event count restarts at 0."""
        nv = self.robot.nv
        self._features.reset()
        self._t: float | None = None
        self._state: CollisionState | None = None  # the last state update() returned
        self._clock = ClockJump(HELD_JUMP)
        self._count = self._quiet = self._since = self._events = self._n_base = 0
        self._still = self._moved = 0.0  # how long the robot has been still, then moved [s]
        self._thr_rest = np.zeros(nv)
        self._onset_t: float | None = None
        self._active: CollisionEvent | None = None
        self._last: CollisionEvent | None = None
        self._base, self._smooth = np.zeros(nv), np.zeros(nv)
        self._base_q = np.zeros(nv)  # the configuration b was averaged at [rad]
        self._peak, self._peak_ratio = np.zeros(nv), np.zeros(nv)
        self._best = -1.0  # the event's most significant sample: Σ dev², q, τ̂ − b
        self._best_q, self._best_tau = np.zeros(nv), np.zeros(nv)
        self._acc = np.zeros(nv)  # q̈ [rad/s²], averaged like τ̂ (with a localizer)
        self._best_dq, self._best_ddq = np.zeros(nv), np.zeros(nv)
        self._ident: object | None = None
        if self._core is not None:
            self._core.reset()

    def _pull(self, core: Any) -> None:  # the compiled step's state into the attributes
        f = self._features
        (self._t, f.t, f._dt, f._decay, f._a, f.env, f._now, f.dq_prev, f.ddq, self._count,
         self._n_base, self._still, self._moved, self._onset_t, self._thr_rest, self._base,
         self._smooth, self._base_q, self._acc) = core.get_state()  # fmt: skip

    def _push(self, core: Any) -> None:  # the attributes into the compiled step
        f, ev = self._features, self._last  # (the compiled step runs only while none is active)
        core.set_state((self._t, f.t, f._dt, f._decay, f._a, f.env, getattr(f, "_now", None),
                        f.dq_prev, f.ddq, self._count, self._n_base, self._still, self._moved,
                        self._onset_t, self._thr_rest, self._base, self._smooth, self._base_q,
                        self._acc))  # fmt: skip
        core.set_event(*(ev.onset, ev.detected_at, ev.latency) if ev else (None,) * 3, self._events,
                       self._active is not None)  # fmt: skip

    def _dev_thr(self, thr: FloatArray) -> FloatArray:
        """Standstill thresholds [N·m], widened by the growth of θ since the robot stopped."""
        return np.minimum(thr, self._still_thr + np.maximum(thr - self._thr_rest, 0.0))

    def _significance(self, thr: FloatArray) -> FloatArray:
        """|τ̂_j − b_j| [N·m] from which joint j is significant (see ``isolation_sigma``)."""
        return np.minimum(self.isolation_level * thr, self._sig_abs)

    def _isolate(self, ratio: FloatArray) -> Isolation:
        return isolate(ratio, self._groups, self._parents, self.distal_candidates,
                       self.robot.joint_names)  # fmt: skip

    def update(self, estimate: ExternalTorqueEstimate, sample: JointSample) -> CollisionState:
        """Process one estimate with the joint sample it was computed from.

        An estimate with ``valid = False`` carries no information: counters hold, nothing is
        detected or released on it. A stamp more than 1 s ahead is held (the last state
        returned), one back refused; 3 in a row on a new clock, or ``estimate.restarted``,
        restart the detector (:mod:`~forcesense.sensorless.estimation.clock`).

        Raises:
            ShapeError: sizes other than the robot's. NonFiniteError: NaN/Inf. InputError:
                time not increasing, an estimate paired with another sample's time, values
                beyond any motion (ImplausibleSampleError).
        """
        nv = self.robot.nv
        tau, q, dq, ddq = estimate.tau_ext, sample.q, sample.dq, sample.ddq
        shape = (nv,)
        if not finite_float_arrays(shape, tau, q, dq) or not (
                ddq is None or finite_float_arrays(shape, ddq)):  # fmt: skip
            tau = as_float_array(real_values(tau, "estimate.tau_ext"), "estimate.tau_ext",
                                 ndim=1, finite=False)  # fmt: skip
            if tau.shape != shape:
                raise ShapeError(f"estimate.tau_ext has {tau.shape[0]} values, the robot {nv} "
                                 "joints", field="estimate.tau_ext")  # fmt: skip
            q, dq, ddq = joint_state(sample, nv)
        t = checked_time(estimate.t, "estimate.t")
        if abs(t - checked_time(sample.t, "sample.t")) > 1e-6:
            msg = f"estimate at t = {t} s paired with the sample at t = {sample.t} s"
            raise InputError(msg + "; pass each estimate with its own sample", field="t")
        ok = bool(estimate.valid)
        if not np.isfinite(tau).all():  # a valid estimate's NaN is refused, an invalid's unused
            tau = as_float_array(tau, "estimate.tau_ext") if ok else np.nan_to_num(tau, posinf=0.0, neginf=0.0)  # noqa: E501  # fmt: skip
        if (np.abs(q) > self._q_b).any() or (np.abs(dq) > self._dq_b).any() or (
                np.abs(tau).max() > 1e150):  # fmt: skip
            raise ImplausibleSampleError(f"q, q̇ or τ̂ at t = {t!r} s beyond any motion of "
                                         "the robot (degrees? corrupt?); not used",
                                         field="q")  # fmt: skip
        jump = "restart" if getattr(estimate, "restarted", False) else self._clock.classify(
            self._t if self._core is None else self._core.t, t)  # fmt: skip
        if jump == "restart":
            self.reset()
        elif jump == "ahead" and self._state is not None:
            return self._state
        self._state = self._step(t, q, dq, ddq, tau, ok)  # type: ignore[arg-type]
        self._state.__dict__["restarted"] = jump == "restart"  # frozen: filled like in _step
        return self._state

    def _step(self, t: float, q: FloatArray, dq: FloatArray, ddq: FloatArray | None,
              tau: FloatArray, ok: bool) -> CollisionState:  # fmt: skip
        """:meth:`update` on checked arrays ((nv,) float64, finite; not modified later)."""
        core = self._core
        if core is None:
            return self._step_py(t, q, dq, ddq, tau, ok)
        state = core.step(t, q, dq, ddq, tau, ok) if self._active is None else None
        if state is not None:  # no collision active: compiled (None: declined, nothing changed)
            return state  # type: ignore[no-any-return]
        self._pull(core)
        try:
            return self._step_py(t, q, dq, ddq, tau, ok)
        finally:
            self._push(core)

    def _step_py(self, t: float, q: FloatArray, dq: FloatArray, ddq: FloatArray | None,
                 tau: FloatArray, ok: bool) -> CollisionState:  # fmt: skip
        """:meth:`_step` in Python: every case (the compiled step declines the rare ones)."""
        if self._t is not None and t <= self._t:
            msg = f"time went from {self._t} s to {t} s; samples must come in increasing time"
            raise InputError(msg + " (reset() before a new recording)", field="t")
        dt = 0.0 if self._t is None else t - self._t
        self._t = t
        phi = self._features(t, q, dq, ddq)  # (5, nv)
        thr = (phi * self._c_rows).sum(axis=0)
        ratio = np.abs(tau) / thr if ok else self._zeros
        dev_thr = thr  # what deviations from the baseline b are measured against
        dev = None  # |τ̂ − b|/dev_thr, once computed
        armed = self._still >= self.baseline_time
        if self.still_velocity is not None and self._active is None:
            if max(phi[1].tolist()) < self.still_velocity:  # still
                if self._still == 0.0:  # the robot stops: average the residual afresh
                    self._n_base = 0
                self._still, self._moved = self._still + max(dt, 1e-9), 0.0
                if self._still >= self.baseline_time:
                    self._thr_rest = thr
            elif armed and self._moved < self.still_grace:  # e.g. pushed by the contact
                self._moved += dt
            else:
                self._still = 0.0
            armed = self._still >= self.baseline_time
            if armed and ok:
                dev_thr = self._dev_thr(thr)
                dev = np.abs(tau - self._base) / dev_thr
                ratio = np.maximum(ratio, dev)
        elif armed:
            dev_thr = self._dev_thr(thr)  # an event detected at rest ends at rest
        level = max(ratio.tolist())
        alarm = np.flatnonzero(ratio > 1.0) if level > 1.0 else _NO_JOINTS
        if ok:  # 5 ms average for isolation: noise peaks shrink, impacts do not
            a = math.exp(-dt / 0.005)
            self._smooth = a * self._smooth + (1 - a) * tau
            if self.localizer is not None:  # q̈ (else q̇ differenced, 10 ms) averaged alike
                acc = self._features.ddq if ddq is None else ddq
                self._acc = a * self._acc + (1 - a) * acc
        if self._active is None and ok:
            if dev is None:
                dev = np.abs(tau - self._base) / dev_thr
            if max(dev.tolist()) < self.onset_fraction:
                self._onset_t = None  # quiet: a rise starts after this sample
            elif self._onset_t is None:
                self._onset_t = t
            self._count = self._count + 1 if len(alarm) else 0
            if self._count == 0:  # the baseline b: onset, release, isolation, standstill
                self._n_base += 1
                rate = max(1.0 / self._n_base, dt / self.baseline_time)
                self._base = self._base + (tau - self._base) * rate
                if self.localizer is not None:
                    self._base_q = self._base_q + (q - self._base_q) * rate
            if self._count >= self.debounce:
                self._detect(t, q, dq, tau, thr, alarm)
        elif self._active is not None and ok:
            self._peak = np.maximum(self._peak, np.abs(tau))
            dev = np.abs(self._smooth - self._base) / self._significance(thr)
            self._peak_ratio = np.maximum(self._peak_ratio, dev)
            if self.localizer is not None and (score := float(dev.dot(dev))) > self._best:
                self._best, self._best_q = score, q
                self._best_tau = self._smooth - self._base
                self._best_dq, self._best_ddq = dq, self._acc
            self._since += 1
            calm = float((np.abs(tau - self._base) / dev_thr).max()) < self.release_fraction
            calm = calm and float((np.abs(tau) / thr).max()) <= 1.0  # no alarm: no chatter
            self._quiet = self._quiet + 1 if calm else 0
            if self._quiet >= self.release_samples:
                self._release(t)
        iso = None if self._active is None else self._isolate(self._peak_ratio)
        due = ok and self._since % self.identify_every == 0
        if iso is not None and self.identify is not None and due and (
            iso.joint + 1 >= self.identify_min_joints
        ):  # fmt: skip
            try:
                self._ident = self.identify(iso.link, q, tau)
            except ObservabilityError:
                self._ident = None
        ev = self._active or self._last
        state = object.__new__(CollisionState)  # a frozen dataclass, filled without __init__
        state.__dict__.update(
            t=t, detected=self._active is not None, onset=None if ev is None else ev.onset,
            detected_at=None if ev is None else ev.detected_at,
            latency=None if ev is None else ev.latency, joints=tuple(alarm.tolist()),
            level=level, threshold=thr, isolation=iso, event=self._events,
            identification=self._ident if self._active is not None else None,
        )  # fmt: skip
        return state

    def _detect(self, t: float, q: FloatArray, dq: FloatArray, tau: FloatArray,
                thr: FloatArray, alarm: np.ndarray) -> None:  # fmt: skip
        self._events += 1
        onset = t if self._onset_t is None else self._onset_t
        self._peak = np.abs(tau)
        self._peak_ratio = np.abs(self._smooth - self._base) / self._significance(thr)
        self._best, self._best_q = float(self._peak_ratio.dot(self._peak_ratio)), q
        self._best_tau = self._smooth - self._base
        self._best_dq, self._best_ddq = dq, self._acc
        self._since, self._quiet, self._ident = 0, 0, None
        q, tau, thr = (as_float_array(x, "x", readonly=True) for x in (q, tau, thr))
        self._active = CollisionEvent(self._events, onset, t, t - onset,
                                      tuple(int(i) for i in alarm),
                                      self._isolate(self._peak_ratio), q, tau, thr)  # fmt: skip
        if self.on_collision is not None:
            self.on_collision(self._active)

    def _localize(self, ratio: FloatArray) -> Isolation:
        """The final isolation: :meth:`_isolate`, refined by the localizer (module docstring)."""
        iso = self._isolate(ratio)
        if self.localizer is None:
            return iso
        return refine_isolation(
            iso, ratio, self.localizer, self._groups, self._parents,
            (self._best_q, self._best_tau, self._best_dq, self._best_ddq), self._base_q,
            self.model_error, self.overrule_ratio,
        )  # fmt: skip

    def _final(self, t: float | None) -> CollisionEvent:
        if self._active is None:  # pragma: no cover - callers check
            raise InputError("no active collision", field="state")
        peak = as_float_array(self._peak, "peak", readonly=True)
        return replace(self._active, released_at=t, isolation=self._localize(self._peak_ratio),
                       peak=peak)  # fmt: skip

    def _release(self, t: float) -> None:
        final = self._final(t)
        self._active, self._last, self._count, self._onset_t = None, final, 0, None
        self._still = 0.0  # settle (and average b) afresh before the standstill check
        if self.on_release is not None:
            self.on_release(final)

    def run(self, estimates: ExternalTorqueSeries | Sequence[ExternalTorqueEstimate],
            samples: Recording | Sequence[JointSample]) -> CollisionLog:  # fmt: skip
        """Reset, then :meth:`update` over a whole recording (same code path).

        Args:
            estimates: an estimator's series (``run(recording)`` of any
                :class:`~forcesense.sensorless.estimation.protocol.TorqueEstimator`) or its
                per-sample estimates.
            samples: the recording they came from (columns matched to the robot's joints by
                name) or its joint samples, one per estimate.

        Returns:
            per-sample times, flags and levels, and every event in its final form (one still
            active at the end has ``released_at = None``).

        Raises:
            ShapeError: different numbers of estimates and samples. InputError: a series of
                other joints. What ``update`` raises.
        """
        names = self.robot.joint_names
        if isinstance(estimates, ExternalTorqueSeries):
            if estimates.joint_names != names:
                raise InputError(f"the estimates are of joints {estimates.joint_names}, the "
                                 f"detector's robot has {names}; run an estimator of this "
                                 "robot", field="estimates")  # fmt: skip
            estimates = [estimates.estimate(k) for k in range(len(estimates))]
        if isinstance(samples, Recording):
            rec = samples if samples.joint_names == names else samples.reordered(names)
            samples = list(samples_of(rec))
        if len(estimates) != len(samples):
            raise ShapeError(f"{len(estimates)} estimates but {len(samples)} samples; give "
                             "one estimate per sample", field="samples")  # fmt: skip
        self.reset()
        n, events = len(samples), []
        t, flag, level = np.zeros(n), np.zeros(n, dtype=bool), np.zeros(n)
        for k, (e, s) in enumerate(zip(estimates, samples, strict=True)):
            before = self._last
            st = self.update(e, s)
            if self._last is not before and self._last is not None:
                events.append(self._last)
            t[k], flag[k], level[k] = st.t, st.detected, st.level
        if self._active is not None:
            events.append(self._final(None))
        return CollisionLog(t, flag, level, tuple(events))

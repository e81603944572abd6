"""Collision detection, isolation and identification hooks on estimated external torques.

**Thresholds.** Joint j is in alarm when |τ̂_ext,j| > θ_j = c_j·φ_j, linear in non-negative
features φ_j = [1, |q̇_j|, |q̈_j|, Σ_k |Y_jk·π_k|, Σ_b m_b·Σ_{k∈mc_b} |Y_jk|] (``FEATURES``), Y the
nominal model's torque regressor (τ = Y·π) at (q, q̇, q̈) and mc_b the first moments of body b.
The two model terms bound the torque error of relative inertial-parameter errors
(|δπ_k| ≤ ε·|π_k|, coefficient ``mass`` = ε [-]) and of centre-of-mass shifts (|δc_b| ≤ δ,
coefficient ``com`` = δ [m]): they hold the gravity error at rest and grow with speed and
acceleration, so fast motion stays free of false alarms while slow motion keeps tight
thresholds. Features pass an envelope follower (instant rise, exponential decay over
``release_time``) because the observer lags the model error it picks up.

**Calibration** (:func:`calibrate_thresholds`, from free-motion estimates that should include
pauses at a few poses): ``"static"`` gives θ_j = |mean_j| + k·σ_j, no motion terms (the
fixed-threshold baseline). ``"dynamic"`` takes the noise σ_j as the part of τ̂_j a 41-sample
moving average removes, and the tightest envelope of the smoothed |τ̂| by a linear programme,
min Σ_j Σ_t φ_tj·c_j / max_t|τ̂_tj| subject to φ_tj·c_j ≥ |τ̂_tj|, c ≥ 0, with ε and δ shared
by all joints (they are properties of the model, so every joint's data constrains them); then
θ_j = k·σ_j + margin·c_j·φ_j (default k = 4, margin = 2).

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

**Identification and reactions.** ``identify(link, q, tau_ext)`` (e.g. a solver from
``forcesense.sensorless.contact.wrench``) runs while a collision is active on a chain of at least
``identify_min_joints`` joints, every ``identify_every`` samples; ``on_collision(event)`` runs
once per collision at detection and ``on_release(event)`` once when it ends: the caller decides
(stop, retract, comply).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import ForcesenseError, InputError, ObservabilityError, ShapeError
from forcesense.robot.model import RobotModel
from forcesense.sensorless.contact.localization import ContactLocalization, ContactLocalizer
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate, JointSample

__all__ = [
    "FEATURES", "CollisionDetector", "CollisionEvent", "CollisionLog", "CollisionState",
    "CollisionThresholds", "Isolation", "calibrate_thresholds", "step_detection_latency",
]  # fmt: skip

FEATURES = ("base", "velocity", "acceleration", "mass", "com")
_NO_JOINTS = np.zeros(0, dtype=np.intp)
Identify = Callable[[str, FloatArray, FloatArray], object]


@dataclass(frozen=True)
class CollisionThresholds:
    """Per-joint θ_j = c_j·φ_j (module docstring); coefficients scalars or (nv,), ≥ 0.

    Attributes:
        joint_names: the joints, in model order.
        base: constant part [N·m], > 0. velocity: on |q̇_j| [N·m·s/rad]. acceleration: on
            |q̈_j| [N·m·s²/rad]. mass: relative inertial-parameter error ε [-]. com: CoM
            shift δ [m] (one value for all joints when calibrated).
        release_time: decay time of the feature envelope [s].
        kind: ``"static"``, ``"dynamic"`` or ``"manual"``.
        noise: (nv,) std of τ̂ about its 0.5 s moving average in free motion [N·m], the
            deviation an event sees without contact (sets the standstill channel), or None.
        smooth_noise: the same for the 5 ms average of τ̂ (sets the isolation level) [N·m].
    """

    joint_names: tuple[str, ...]
    base: ArrayLike
    velocity: ArrayLike = 0.0
    acceleration: ArrayLike = 0.0
    mass: ArrayLike = 0.0
    com: ArrayLike = 0.0
    release_time: float = 0.05
    kind: str = "manual"
    noise: ArrayLike | None = None
    smooth_noise: ArrayLike | None = None

    def __post_init__(self) -> None:
        nv = len(self.joint_names)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        for name in ("noise", "smooth_noise"):
            if getattr(self, name) is not None:
                arr = as_float_array(getattr(self, name), name, shape=(nv,), readonly=True)
                if np.any(arr < 0):
                    raise InputError(f"thresholds.{name} must be ≥ 0, got {arr}", field=name)
                object.__setattr__(self, name, arr)
        for name in FEATURES:
            arr = as_float_array(getattr(self, name), f"thresholds.{name}", ndim=(0, 1))
            if arr.ndim == 1 and len(arr) != nv:
                raise ShapeError(f"thresholds.{name} has {len(arr)} values for {nv} joints "
                                 f"({', '.join(self.joint_names)})", field=name)  # fmt: skip
            if np.any(arr < 0) or (name == "base" and np.any(arr == 0)):
                need = "> 0 (a zero base alarms on noise)" if name == "base" else "≥ 0"
                msg = f"thresholds.{name} must be {need}, got {arr}; calibrate them instead"
                raise InputError(msg, field=name)
            arr = np.broadcast_to(arr, (nv,)).copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        positive(self.release_time, "release_time", allow_zero=True, unit="s")

    @property
    def matrix(self) -> FloatArray:
        """(nv, 5) coefficients c, columns in ``FEATURES`` order."""
        return np.stack([np.asarray(getattr(self, n)) for n in FEATURES], axis=1)

    @property
    def needs_model(self) -> bool:
        """True when the model terms are used (features need the regressor)."""
        return bool(np.any(self.mass) or np.any(self.com))


class _Features:
    """Per-sample features φ by row in ``FEATURES`` order, with their envelope.

    (5, nv) with a model, else the first three rows (the model rows would be zero). The array
    returned is the envelope's buffer: valid until the next call (copy it to keep it).
    """

    def __init__(self, robot: RobotModel | None, release_time: float) -> None:
        self.robot, self.release = robot, release_time
        self.rows = 3
        if robot is not None:
            m = robot.model
            pi = np.concatenate([m.inertias[i].toDynamicParameters() for i in range(1, m.njoints)])
            self.abs_pi, self.mass_on_com = np.abs(pi), np.zeros_like(pi)
            for b in range(m.njoints - 1):  # m_b on the first moments m·c of body b
                self.mass_on_com[10 * b + 1 : 10 * b + 4] = pi[10 * b]
            self.rows = 5
        self.reset()

    def reset(self) -> None:
        self.t: float | None = None
        self.env: FloatArray | None = None
        self.dq_prev: FloatArray | None = None
        self.ddq = np.zeros(0)
        self._dt = self._decay = self._a = -1.0

    def __call__(self, t: float, q: FloatArray, dq: FloatArray, ddq: FloatArray | None) -> FloatArray:  # noqa: E501  # fmt: skip
        dt = 0.0 if self.t is None else t - self.t
        if dt < 0:  # a new segment (calibration runs joined): start the envelope afresh
            self.reset()
            dt = 0.0
        if dt != self._dt:  # the factors of this interval (constant at a fixed rate)
            self._dt = dt
            self._a = math.exp(-dt / 0.01)
            self._decay = math.exp(-dt / self.release) if self.release > 0 else 0.0
        if ddq is None:  # first-order filtered difference, time constant 10 ms
            if self.dq_prev is None or dt <= 0:
                self.ddq = np.zeros_like(dq)
            else:
                a = self._a
                self.ddq = a * self.ddq + ((1 - a) / dt) * (dq - self.dq_prev)
            ddq = self.ddq
        self.dq_prev = dq
        env = self.env
        if env is None:  # the first sample: the envelope starts at the features
            env = self.env = np.ones((self.rows, len(q)))
            self._now = np.ones((self.rows, len(q)))
            now, decay = env, 0.0
        else:
            now, decay = self._now, self._decay
        np.abs(dq, out=now[1])
        np.abs(ddq, out=now[2])
        if self.robot is not None:
            y = np.abs(pin.computeJointTorqueRegressor(self.robot.model, self.robot.data, q, dq, ddq))  # noqa: E501  # fmt: skip
            np.dot(y, self.abs_pi, out=now[3])
            np.dot(y, self.mass_on_com, out=now[4])
        if now is not env:  # row 0 is 1 in both
            if decay > 0.0:
                env[1:] *= decay
                np.maximum(env, now, out=env)
            else:
                env[:] = now
        self.t = t
        return env


def _joint_state(s: JointSample, nv: int) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    q = as_float_array(s.q, "sample.q", shape=(nv,))
    dq = as_float_array(s.dq, "sample.dq", shape=(nv,))
    return q, dq, None if s.ddq is None else as_float_array(s.ddq, "sample.ddq", shape=(nv,))


def _fast_arrays(shape: tuple[int], *xs: object) -> bool:
    """True when every x is a float64 ndarray of ``shape`` with finite values (cheap test)."""
    total = 0.0
    for x in xs:
        if type(x) is not np.ndarray or x.shape != shape or x.dtype != np.float64:
            return False
        total += x.dot(x)  # NaN/Inf anywhere makes the sum non-finite
    return math.isfinite(total)


def _envelope(phi: FloatArray, y: FloatArray, per_joint: int, rows: int = 1500) -> FloatArray:
    """Tightest c ≥ 0 with φ_tj·c_j ≥ y_tj for all t, j (a linear programme, cutting planes).

    The first ``per_joint`` features have a coefficient per joint; the others one shared by
    all joints (the model's parameter errors). Each joint's mean threshold is weighed by
    1/max_t y_tj, so that all joints are fitted equally tightly.
    """
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n, nv, nf = phi.shape
    w = np.maximum(y.max(axis=0), 1e-12)
    col = np.empty((nv, nf), dtype=int)  # variable index of (joint, feature)
    col[:, :per_joint] = np.arange(nv * per_joint).reshape(nv, per_joint)
    col[:, per_joint:] = nv * per_joint + np.arange(nf - per_joint)
    nx = nv * per_joint + nf - per_joint
    scale = np.zeros(nx)
    np.maximum.at(scale, col.ravel(), phi.max(axis=0).ravel())
    used = scale > 1e-12
    scale[~used] = 1.0
    a = phi / w[None, :, None] / scale[col][None]  # (n, nv, nf), the rows of the programme
    b = y / w
    cost = np.zeros(nx)
    np.add.at(cost, col.ravel(), a.mean(axis=0).ravel())
    order = np.argsort(b, axis=0)
    sel = [np.unique(np.concatenate([order[-rows // 2 :, j], np.linspace(0, n - 1, rows // 2)
                                     .astype(int)])) for j in range(nv)]  # fmt: skip
    bounds = [(0.0, None) if u else (0.0, 0.0) for u in used]
    for _ in range(30):
        tj = np.concatenate([np.stack([r, np.full(len(r), j)], 1) for j, r in enumerate(sel)])
        vals = a[tj[:, 0], tj[:, 1]]  # (m, nf)
        m = len(tj)
        A = coo_matrix((-vals.ravel(), (np.repeat(np.arange(m), nf), col[tj[:, 1]].ravel())),
                       shape=(m, nx))  # fmt: skip
        res = linprog(cost, A_ub=A.tocsr(), b_ub=-b[tj[:, 0], tj[:, 1]], bounds=bounds)
        if res.status != 0:  # pragma: no cover - the constant column keeps it feasible
            raise InputError(f"threshold calibration failed: {res.message}", field="estimates")
        gap = b - np.einsum("njf,jf->nj", a, res.x[col])
        bad = gap > 1e-9
        if not bad.any():
            break
        for j in range(nv):
            idx = np.flatnonzero(bad[:, j])
            sel[j] = np.union1d(sel[j], idx[np.argsort(gap[idx, j])[-rows:]])
    return res.x[col] / scale[col]


def _moving_average(x: FloatArray, width: int) -> FloatArray:
    """Centred moving average of each column over ``width`` (odd) samples, edges held."""
    kernel, h = np.ones(width) / width, width // 2
    return np.stack([np.convolve(np.pad(c, h, mode="edge"), kernel, "valid") for c in x.T], 1)


def _event_noise(tau: FloatArray, average: float = 0.005, dt: float = 1e-3) -> FloatArray:
    """Robust std of τ̂, averaged over ``average`` [s], about its 0.5 s moving average."""
    from scipy.signal import lfilter

    a = np.exp(-dt / average) if average > 0 else 0.0
    smooth = lfilter([1 - a], [1, -a], tau - tau[0], axis=0) + tau[0]
    dev = smooth - _moving_average(smooth, 501)
    return np.asarray(1.4826 * np.median(np.abs(dev - np.median(dev, 0)), axis=0))


def calibrate_thresholds(
    estimates: Sequence[ExternalTorqueEstimate] | ArrayLike,
    samples: Sequence[JointSample] | None = None,
    robot: RobotModel | None = None,
    *,
    kind: str = "dynamic",
    k_sigma: float = 4.0,
    margin: float = 2.0,
    release_time: float = 0.05,
    joint_names: Sequence[str] | None = None,
) -> CollisionThresholds:
    """Calibrate thresholds from estimates recorded in free motion (no contact at all).

    Args:
        estimates: the observer's estimates (invalid ones are dropped) or (N, nv) τ̂ [N·m].
        samples: the joint samples they came from, one per estimate (``"dynamic"`` only).
        robot: nominal model for the model terms (and the joint names); None: base, |q̇|,
            |q̈| only.
        kind: ``"static"`` (|mean| + k_sigma·std) or ``"dynamic"`` (module docstring).
        k_sigma: noise multiplier [-].
        margin: factor (≥ 1) on the model-error envelope [-].
        release_time: the feature envelope's decay time [s].
        joint_names: names when no robot is given (default ``joint0, joint1, ...``).

    Raises:
        InputError: unknown kind, fewer than 100 samples, margin < 1, samples missing or of
            another length. ShapeError, NonFiniteError: bad arrays.
    """
    objs = isinstance(estimates, Sequence) and len(estimates) > 0 and isinstance(
        estimates[0], ExternalTorqueEstimate)  # fmt: skip
    keep = [bool(e.valid) for e in estimates] if objs else None  # type: ignore[union-attr]
    raw = [e.tau_ext for e in estimates] if objs else estimates  # type: ignore[union-attr]
    tau = as_float_array(raw, "estimates", ndim=2)  # type: ignore[arg-type]
    nv = tau.shape[1]
    names = robot.joint_names if robot is not None else tuple(
        joint_names or (f"joint{i}" for i in range(nv)))  # fmt: skip
    if len(names) != nv:
        raise ShapeError(f"estimates have {nv} joints, the robot {len(names)}", field="estimates")
    mask = np.ones(len(tau), dtype=bool) if keep is None else np.array(keep)
    if mask.sum() < 100:
        msg = f"calibration needs ≥ 100 valid free-motion samples, got {int(mask.sum())}"
        raise InputError(msg + "; record longer (seconds at 1 kHz)", field="estimates")
    k = positive(k_sigma, "k_sigma")
    noise, smooth_noise = _event_noise(tau[mask], 0.0), _event_noise(tau[mask])
    if kind == "static":
        base = np.abs(tau[mask].mean(0)) + k * tau[mask].std(0)
        return CollisionThresholds(names, np.maximum(base, 1e-9), kind="static", noise=noise,
                                   smooth_noise=smooth_noise)  # fmt: skip
    if kind != "dynamic":
        raise InputError(f"kind must be 'static' or 'dynamic', got {kind!r}", field="kind")
    if samples is None or len(samples) != len(tau):
        msg = "dynamic thresholds need the joint samples of the estimates, one per estimate"
        raise InputError(msg + " (e.g. list(samples_of(recording)))", field="samples")
    if positive(margin, "margin") < 1:
        raise InputError(f"margin must be ≥ 1, got {margin}", field="margin")
    feats = _Features(robot, positive(release_time, "release_time", unit="s"))
    phi = np.stack([feats(float(s.t), *_joint_state(s, nv)).T.copy() for s in samples])[mask]
    tau = tau[mask]
    smooth = _moving_average(tau, 41)
    sigma = 1.4826 * np.median(np.abs(tau - smooth), axis=0) / np.sqrt(1 - 1 / 41)
    c = _envelope(phi, np.abs(smooth), per_joint=3)
    c *= margin  # the model-error bound must generalise to unseen speeds and poses
    c[:, 0] = np.maximum(c[:, 0] + k * sigma, 1e-9)
    return CollisionThresholds(names, c[:, 0], c[:, 1], c[:, 2], c[:, 3], c[:, 4],
                               release_time=release_time, kind="dynamic", noise=noise,
                               smooth_noise=smooth_noise)  # fmt: skip


def step_detection_latency(amplitude: float, threshold: float, *, observer_gain: float = 50.0,
                           debounce: int = 3, dt: float = 1e-3) -> float:  # fmt: skip
    """Delay [s] from a τ_ext step of ``amplitude`` [N·m] to detection (inf if never).

    Args:
        amplitude: step size [N·m].
        threshold: θ [N·m].
        observer_gain: K [1/s].
        debounce: consecutive samples [-].
        dt: sample period [s].
    """
    a, th = abs(float(amplitude)), positive(threshold, "threshold", unit="N·m")
    k = positive(observer_gain, "observer_gain", unit="1/s")
    if a <= th:
        return float("inf")
    return float(-np.log(1 - th / a) / k + (max(int(debounce), 1) - 1) * dt)


@dataclass(frozen=True)
class Isolation:
    """Where the contact is (module docstring).

    Attributes:
        joint: index of the most distal significant joint; joint_name: its name.
        link: the link it moves, the most likely contact link.
        candidates: the links consistent with the pattern, most likely first.
        significant: indices of the joints whose peak residual reached the isolation level.
        ratio: (nv,) peak 5 ms-averaged |τ̂_j − b_j| over the event so far, divided by the
            significance level (≥ 1: significant) [-].
        localization: with a ``localizer``, the point contact that best explains the event's
            most significant 5 ms-averaged τ̂ − b among the candidate links and the link
            before them; ``link`` is then its link and ``candidates`` are ordered by its link
            probabilities. None without a localizer (or before the event's end).
    """

    joint: int
    joint_name: str
    link: str
    candidates: tuple[str, ...]
    significant: tuple[int, ...]
    ratio: FloatArray
    localization: ContactLocalization | None = None


@dataclass(frozen=True)
class CollisionEvent:
    """One collision; at detection ``released_at`` and ``peak`` are None.

    Attributes:
        index: 1 for the detector's first collision, 2 for the next, ...
        onset: estimated start [s]. detected_at: detection time [s]. latency: detected_at −
            onset [s]. joints: indices in alarm at detection.
        isolation: at detection (final events: from the event's peak residuals).
        q: (nv,) configuration [rad], tau_ext: (nv,) estimate [N·m] and threshold: (nv,) θ
            [N·m], all at detection. released_at: end [s]. peak: (nv,) max |τ̂_j| [N·m].
    """

    index: int
    onset: float
    detected_at: float
    latency: float
    joints: tuple[int, ...]
    isolation: Isolation
    q: FloatArray
    tau_ext: FloatArray
    threshold: FloatArray
    released_at: float | None = None
    peak: FloatArray | None = None


@dataclass(frozen=True)
class CollisionState:
    """The detector's output for one sample.

    Attributes:
        t: time [s]. detected: a collision is active.
        onset, detected_at, latency: of the active or last collision [s], None before one.
        joints: indices above θ now. level: max_j |τ̂_j|/θ_j [-]. threshold: (nv,) θ [N·m].
        isolation: of the active collision (refreshed each sample), None when none.
        event: number of collisions so far. identification: the latest result of the
            ``identify`` hook for the active collision, or None.
    """

    t: float
    detected: bool
    onset: float | None
    detected_at: float | None
    latency: float | None
    joints: tuple[int, ...]
    level: float
    threshold: FloatArray
    isolation: Isolation | None
    event: int
    identification: object | None = None


@dataclass(frozen=True)
class CollisionLog:
    """:meth:`CollisionDetector.run`: per-sample t [s], flags, levels [-], final events."""

    t: FloatArray
    detected: np.ndarray
    level: FloatArray
    events: tuple[CollisionEvent, ...]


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
            same robot, or None: the final isolation of each event then comes from the
            surface point contact that best explains the torques (module docstring).

    Raises:
        InputError: thresholds for other joints, counts < 1, non-positive fractions.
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
        if localizer is not None and localizer._L is None:
            raise InputError("the localizer needs a torque_noise (e.g. the thresholds' "
                             "smooth_noise)", field="localizer")  # fmt: skip
        self.localizer = localizer
        meshed = set(robot.link_meshes) if robot.geometry is not None else set()
        groups: list[list[str]] = [[] for _ in range(robot.nv)]
        for f in robot.model.frames:  # the links each joint moves rigidly, meshed ones first
            if f.type == pin.FrameType.BODY and f.parentJoint > 0:
                groups[f.parentJoint - 1].append(f.name)
        self._groups = [sorted(g, key=lambda n: n not in meshed) for g in groups]
        self._parents = [int(p) - 1 for p in robot.model.parents[1:]]
        model = robot if thresholds.needs_model else None
        self._features = _Features(model, thresholds.release_time)
        self._c_rows = np.ascontiguousarray(thresholds.matrix.T[: self._features.rows])
        self._zeros = np.zeros(robot.nv)
        self._zeros.setflags(write=False)
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new recording); the event count restarts at 0."""
        nv = self.robot.nv
        self._features.reset()
        self._t: float | None = None
        self._count = self._quiet = self._since = self._events = self._n_base = 0
        self._still = self._moved = 0.0  # how long the robot has been still, then moved [s]
        self._thr_rest = np.zeros(nv)
        self._onset_t: float | None = None
        self._active: CollisionEvent | None = None
        self._last: CollisionEvent | None = None
        self._base, self._smooth = np.zeros(nv), np.zeros(nv)
        self._peak, self._peak_ratio = np.zeros(nv), np.zeros(nv)
        self._best = -1.0  # the event's most significant sample: Σ dev², q, τ̂ − b
        self._best_q, self._best_tau = np.zeros(nv), np.zeros(nv)
        self._ident: object | None = None

    def _dev_thr(self, thr: FloatArray) -> FloatArray:
        """Standstill thresholds [N·m], widened by the growth of θ since the robot stopped."""
        return np.minimum(thr, self._still_thr + np.maximum(thr - self._thr_rest, 0.0))

    def _significance(self, thr: FloatArray) -> FloatArray:
        """|τ̂_j − b_j| [N·m] from which joint j is significant (see ``isolation_sigma``)."""
        return np.minimum(self.isolation_level * thr, self._sig_abs)

    def _isolate(self, ratio: FloatArray) -> Isolation:
        sig = np.flatnonzero(ratio >= 1.0)
        j = int(sig.max()) if len(sig) else int(np.argmax(ratio))
        cands, layer = list(self._groups[j]), [j]
        for _ in range(self.distal_candidates):
            layer = [k for k, p in enumerate(self._parents) if p in layer]
            cands += [name for k in layer for name in self._groups[k]]
        name = self.robot.joint_names[j]
        return Isolation(j, name, cands[0] if cands else name, tuple(cands),
                         tuple(int(i) for i in sig), ratio.copy())  # fmt: skip

    def update(self, estimate: ExternalTorqueEstimate, sample: JointSample) -> CollisionState:
        """Process one estimate with the joint sample it was computed from.

        An estimate with ``valid = False`` carries no information: counters hold, nothing
        is detected or released on it.

        Raises:
            ShapeError: sizes other than the robot's. NonFiniteError: NaN/Inf. InputError:
                time not increasing, or an estimate paired with another sample's time.
        """
        nv = self.robot.nv
        tau, q, dq, ddq = estimate.tau_ext, sample.q, sample.dq, sample.ddq
        shape = (nv,)
        if not (_fast_arrays(shape, tau, q, dq) and (ddq is None or _fast_arrays(shape, ddq))):
            tau = as_float_array(estimate.tau_ext, "estimate.tau_ext", ndim=1)
            if tau.shape != shape:
                raise ShapeError(f"estimate.tau_ext has {tau.shape[0]} values, the robot {nv} "
                                 f"joints ({', '.join(self.robot.joint_names)})",
                                 field="estimate.tau_ext")  # fmt: skip
            q, dq, ddq = _joint_state(sample, nv)
        t = float(estimate.t)
        if not math.isfinite(t) or abs(t - float(sample.t)) > 1e-6:
            msg = f"estimate at t = {t} s paired with the sample at t = {sample.t} s"
            raise InputError(msg + "; pass each estimate with its own sample", field="t")
        return self._step(t, q, dq, ddq, tau, bool(estimate.valid))  # type: ignore[arg-type]

    def _step(self, t: float, q: FloatArray, dq: FloatArray, ddq: FloatArray | None,
              tau: FloatArray, ok: bool) -> CollisionState:  # fmt: skip
        """:meth:`update` on checked arrays ((nv,) float64, finite; not modified later)."""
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
            if self._count >= self.debounce:
                self._detect(t, q, tau, thr, alarm)
        elif self._active is not None and ok:
            self._peak = np.maximum(self._peak, np.abs(tau))
            dev = np.abs(self._smooth - self._base) / self._significance(thr)
            self._peak_ratio = np.maximum(self._peak_ratio, dev)
            if self.localizer is not None and (score := float(dev.dot(dev))) > self._best:
                self._best, self._best_q = score, q
                self._best_tau = self._smooth - self._base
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

    def _detect(self, t: float, q: FloatArray, tau: FloatArray, thr: FloatArray,
                alarm: np.ndarray) -> None:  # fmt: skip
        self._events += 1
        onset = t if self._onset_t is None else self._onset_t
        self._peak = np.abs(tau)
        self._peak_ratio = np.abs(self._smooth - self._base) / self._significance(thr)
        self._best, self._best_q = float(self._peak_ratio.dot(self._peak_ratio)), q
        self._best_tau = self._smooth - self._base
        self._since, self._quiet, self._ident = 0, 0, None
        q, tau, thr = (as_float_array(x, "x", readonly=True) for x in (q, tau, thr))
        self._active = CollisionEvent(self._events, onset, t, t - onset,
                                      tuple(int(i) for i in alarm),
                                      self._isolate(self._peak_ratio), q, tau, thr)  # fmt: skip
        if self.on_collision is not None:
            self.on_collision(self._active)

    def _localize(self, ratio: FloatArray) -> Isolation:
        """The final isolation: :meth:`_isolate`, then the localizer among its links."""
        iso = self._isolate(ratio)
        loc = self.localizer
        if loc is None:
            return iso
        parent = self._parents[iso.joint]
        links = [*iso.candidates, *(self._groups[parent] if parent >= 0 else [])]
        links = [k for k in dict.fromkeys(links) if k in loc.links]
        if not links:
            return iso
        try:
            found = loc.localize(self._best_q, self._best_tau, links=links)
        except ForcesenseError:  # e.g. every candidate point hidden: keep the joint pattern
            return iso
        prob = found.link_probability
        order = sorted(links, key=lambda k: -prob.get(k, 0.0))
        rest = [k for k in iso.candidates if k not in order]
        return replace(iso, link=found.link, candidates=tuple(order + rest), localization=found)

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

    def run(self, estimates: Sequence[ExternalTorqueEstimate],
            samples: Sequence[JointSample]) -> CollisionLog:  # fmt: skip
        """Reset, then :meth:`update` over a whole recording (same code path).

        Returns:
            per-sample times, flags and levels, and every event in its final form (one still
            active at the end has ``released_at = None``).

        Raises:
            ShapeError: different numbers of estimates and samples; what ``update`` raises.
        """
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

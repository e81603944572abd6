"""What the estimators use as the robot's joint torque, from a :class:`JointSample`.

:class:`JointTorqueInput` turns a sample into the link-side joint torque τ of
``M(q)·q̈ + C(q, q̇)·q̇ + g(q) = τ + τ_ext``:

* **measured torques** (``drive=None``): τ = ``sample.tau`` (link-side torque sensors);
* **motor currents** through a :class:`~forcesense.robot.drive.DriveModel`:
  τ = k·i − τ_f(q̇), friction compensated (the same law as ``DriveModel.joint_torque``, with the
  constants bound once for the per-sample call). ``friction="band"`` or ``"stick"`` (opt-in)
  adds friction at standstill: the static band in the estimate's std and, with ``"stick"``, a
  per-joint stick state that corrects the rest friction
  (:mod:`~forcesense.sensorless.estimation.friction_state`).

A **known payload** (:class:`KnownPayload`: a mass at a point of a frame, e.g. a tool) is a known
external wrench, its weight W = [m·g_world; 0] at its centre of mass, with joint torque
τ_payload = J_comᵀ·W. The estimators subtract it by computing g(q) with :attr:`gravity_model`,
a copy of the robot's model with the payload's mass added to the frame's link: its generalized
gravity is g(q) − τ_payload(q), so τ_ext excludes the payload at no extra cost per sample.
Only the weight is known this way: the payload's inertia in fast motion is not modelled.

**Validation**, per sample: wrong sizes raise :class:`~forcesense.errors.ShapeError` and NaN/Inf
raise :class:`~forcesense.errors.NonFiniteError`, naming the signal, joint and time; a missing
signal raises :class:`~forcesense.errors.InputError`. A torque beyond the robot's effort limit
times ``limit_margin`` is physically implausible (wrong units, wrong drive gains, swapped
columns): ``out_of_range="flag"`` marks the estimate invalid, ``"raise"`` refuses the sample
with :class:`TorqueRangeError`; beyond 100 × that, the sample is refused whatever the policy
(:class:`ImplausibleSampleError`). Joints without a positive, finite limit are not checked.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.robot.drive import DriveModel
from forcesense.robot.model import RobotModel
from forcesense.sensorless.estimation.friction_state import (
    DEFAULT_PRESLIDING,
    FRICTION_MODES,
    StandstillFriction,
)
from forcesense.sensorless.estimation.samples import (
    JointSample,
    finite_float_arrays,
    real_values,
)

__all__ = [
    "OUT_OF_RANGE_POLICIES",
    "ImplausibleSampleError",
    "JointTorqueInput",
    "KnownPayload",
    "TorqueRangeError",
    "check_plausible_recording",
    "joint_arrays",
    "plausible_bounds",
]

OUT_OF_RANGE_POLICIES = ("flag", "raise")


class TorqueRangeError(InputError):
    """A joint torque is beyond the robot's effort limit times the margin (see the module)."""


@dataclass(frozen=True)
class KnownPayload:
    """A known mass fixed to a frame of the robot (a tool, a held part).

    Attributes:
        frame: the Pinocchio frame the payload is fixed to.
        mass: its mass [kg], ≥ 0.
        com_in_frame: (3,) its centre of mass in that frame [m].
    """

    frame: str
    mass: float
    com_in_frame: ArrayLike = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive(self.mass, "mass", allow_zero=True, unit="kg"))
        com = as_float_array(self.com_in_frame, "com_in_frame", shape=(3,), readonly=True)
        object.__setattr__(self, "com_in_frame", com)

    def joint_torque(self, robot: RobotModel, q: ArrayLike) -> FloatArray:
        """τ_payload = J_comᵀ·[m·g_world; 0] (nv,) [N·m]: the joint torque of its weight."""
        J = robot.point_jacobian(q, self.frame, self.com_in_frame)
        return np.asarray(J[:3].T @ (self.mass * np.asarray(robot.model.gravity.linear)))

    def gravity_model(self, robot: RobotModel) -> pin.Model:
        """A copy of ``robot.model`` with the payload's mass added to its frame's joint body."""
        fid = robot.frame_id(self.frame)
        model = pin.Model(robot.model)
        frame = model.frames[fid]
        j = frame.parentJoint
        com_in_joint = frame.placement.act(np.asarray(self.com_in_frame))
        model.inertias[j] = model.inertias[j] + pin.Inertia(
            self.mass, com_in_joint, np.zeros((3, 3))
        )
        return model


class _Friction(NamedTuple):
    """DriveModel constants bound for the per-sample call."""

    gains: FloatArray
    coulomb: FloatArray
    viscous: FloatArray
    inv_eps: float
    stribeck: tuple[FloatArray, FloatArray] | None  # (f_s − f_c, −1/v_s²)


def joint_arrays(q: ArrayLike, tau: ArrayLike, nv: int) -> tuple[FloatArray, FloatArray]:
    """(q [rad], τ [N·m]) as checked (nv,) float64 arrays, τ a read-only copy.

    Float64 arrays of the right size with finite values pass a cheap test
    (:func:`~forcesense.sensorless.estimation.samples.finite_float_arrays`).

    Raises:
        ShapeError: another size (or no numbers). NonFiniteError: NaN/Inf. InputError: text,
            complex or boolean values, |q| > 1e6 rad or |τ| > 1e150 N·m.
    """
    shape = (nv,)
    if finite_float_arrays(shape, q, tau):
        qa: FloatArray = q  # type: ignore[assignment]
        ta: FloatArray = tau.copy()  # type: ignore[union-attr]
    else:
        qa = as_float_array(real_values(q, "q"), "q", shape=shape)
        ta = as_float_array(real_values(tau, "tau_ext"), "tau_ext", shape=shape)
    if float(np.abs(ta).max()) > MAX_SIGNAL or float(np.abs(qa).max()) > 1e6:
        raise InputError("q or τ_ext holds absurd values (q beyond 1e6 rad, τ_ext beyond "
                         "1e150 N·m): wrong units or a corrupt sample?",
                         field="tau_ext")  # fmt: skip
    ta.setflags(write=False)
    return qa, ta


def per_joint_noise(value: ArrayLike | None, name: str, nv: int, unit: str) -> FloatArray | None:
    """A noise std, scalar or (nv,), as a read-only (nv,) array (None stays None)."""
    if value is None:
        return None
    arr = as_float_array(value, name, ndim=(0, 1))
    if arr.ndim == 1 and arr.shape != (nv,):
        raise ShapeError(f"{name} [{unit}] needs 1 or {nv} values, got {arr.shape}", field=name)
    if np.any(arr < 0):
        raise InputError(f"{name} [{unit}] must be non-negative", field=name)
    out = np.broadcast_to(arr, (nv,)).copy()
    out.setflags(write=False)
    return out


class ImplausibleSampleError(InputError):
    """A sample no motion of the robot explains (|q| or |q̇| far beyond its limits)."""


POSITION_MARGIN = 1.0  # [rad] a joint may read this far beyond its limits (calibration, slack)
VELOCITY_FACTOR = 10.0  # a joint may read this many times its rated speed (noise, spikes)
UNLIMITED_Q = 1e3  # [rad] the bound of a joint with no (or a continuous) position limit
UNLIMITED_DQ = 1e3  # [rad/s] the bound of a joint with no velocity limit
MAX_SIGNAL = 1e150  # torques or currents beyond are refused (their squares would overflow)
IMPLAUSIBLE_TORQUE = 100.0  # torques beyond this × (limit × margin) are refused, not flagged


def plausible_bounds(robot: RobotModel) -> tuple[FloatArray, FloatArray]:
    """(|q| bound (nv,) [rad], |q̇| bound (nv,) [rad/s]) of samples an estimator accepts.

    |q| ≤ max(|lower|, |upper|) + 1 rad and |q̇| ≤ 10 × the rated speed, from the model's
    limits; 1e3 where a limit is missing or huge (continuous joints). Samples beyond are no
    motion of the robot (degrees for radians, a corrupt value) and would poison an observer's
    state. For a robot with one coordinate per joint (nq = nv); otherwise the bounds are 1e3.
    """
    m = robot.model
    nv = robot.nv
    if m.nq != nv:
        return np.full(nv, UNLIMITED_Q), np.full(nv, UNLIMITED_DQ)
    lo, hi = np.asarray(m.lowerPositionLimit, float), np.asarray(m.upperPositionLimit, float)
    reach = np.maximum(np.abs(lo), np.abs(hi))
    q_b = np.where(np.isfinite(reach) & (reach < 100.0), reach + POSITION_MARGIN, UNLIMITED_Q)
    v = np.asarray(m.velocityLimit, float)
    dq_b = np.where(np.isfinite(v) & (v > 0) & (v < 1e3), VELOCITY_FACTOR * v, UNLIMITED_DQ)
    return q_b, dq_b


def check_plausible_recording(
    robot: RobotModel, q: FloatArray, dq: FloatArray, t: FloatArray | None = None
) -> None:
    """Refuse a whole recording whose |q| or |q̇| leave :func:`plausible_bounds` (vectorised).

    Args:
        robot: the model the bounds come from; the columns follow its ``joint_names``.
        q: (N, nv) joint positions [rad].
        dq: (N, nv) joint velocities [rad/s].
        t: (N,) time stamps [s] for the message, or None.

    Raises:
        ImplausibleSampleError: naming the joint, its largest value and when, how many samples,
            and "degrees?" when the values fit the bounds once converted from degrees.
    """
    if q.ndim != 2 or q.shape[1] != robot.nv or len(q) == 0:
        return  # the estimators report a shape error with the details
    q_b, dq_b = plausible_bounds(robot)
    for name, arr, bound, unit in (("q", q, q_b, "rad"), ("dq", dq, dq_b, "rad/s")):
        far = np.abs(arr) > bound
        if not far.any():
            continue
        j = int(np.flatnonzero(far.any(axis=0))[0])
        k = int(np.argmax(np.abs(arr[:, j])))
        when = "" if t is None else f" at t = {float(t[k]):.6g} s"
        deg = np.all(np.abs(arr) * (np.pi / 180.0) <= bound)
        hint = ("degrees? the values fit once read as degrees: convert to radians (× π/180)"
                if deg else "wrong units or columns, or corrupt samples?")  # fmt: skip
        raise ImplausibleSampleError(
            f"{name} of {robot.joint_names[j]} reaches {arr[k, j]:.6g} {unit}{when}, beyond any "
            f"motion of this robot (|{name}| ≤ {bound[j]:.3g} {unit}), in "
            f"{int(far.any(axis=1).sum())} of {len(arr)} samples; {hint}",
            field=name,
        )


class JointTorqueInput:
    """Turns samples into link-side joint torques (module docstring).

    Args:
        robot: the (nominal) robot model; samples follow its ``joint_names``.
        drive: use ``sample.current`` through this drive model (reordered to the robot's
            joints), or ``sample.tau`` through it for a drive identified on measured torques
            (``metadata["signal"] == "tau"``, gains 1: its friction is subtracted); None uses
            ``sample.tau`` as it is.
        payload: a known payload whose weight is subtracted from τ_ext, or None.
        limit_margin: torques beyond ``robot.torque_limit × limit_margin`` are out of range.
        out_of_range: ``"flag"`` (estimate marked invalid) or ``"raise"``.
        torque_noise: std of the measured torques [N·m] (scalar or (nv,)), for the std of τ_ext.
        current_noise: std of the currents [A] (scalar or (nv,)), used with ``drive``.
        friction: the friction model at standstill, one of ``FRICTION_MODES``: ``"smooth"``
            (the drive's smooth sign, no friction in the std), ``"band"`` (plus the static
            band in the std) or ``"stick"`` (plus a stick state per joint); the last two need
            ``drive`` (:mod:`~forcesense.sensorless.estimation.friction_state`).
        presliding: with ``friction="stick"``, the displacement [rad] over which friction
            builds up from rest to the sliding model (default 2e-3 rad, about 7 arcmin).
        model_std: the torque model's own error [N·m] (scalar or (nv,)), e.g. the fit
            residual RMS of the identification the drive and inertials come from
            (:attr:`~forcesense.robot.identified_model.LoadedDrive.torque_std`): a slow error
            that passes the estimator's low-pass whole, added in quadrature to every
            estimate's std; None (default) adds nothing.

    Raises:
        InputError: a drive whose joints differ from the robot's, a bad policy or margin, a
            friction mode that is unknown or needs a drive.
    """

    def __init__(
        self,
        robot: RobotModel,
        *,
        drive: DriveModel | None = None,
        payload: KnownPayload | None = None,
        limit_margin: float = 1.5,
        out_of_range: str = "flag",
        torque_noise: ArrayLike | None = None,
        current_noise: ArrayLike | None = None,
        friction: str = "smooth",
        presliding: float = DEFAULT_PRESLIDING,
        model_std: ArrayLike | None = None,
    ) -> None:
        nv = robot.nv
        if friction not in FRICTION_MODES:
            raise InputError(
                f"friction must be one of {FRICTION_MODES}, got {friction!r}", field="friction"
            )
        if friction != "smooth" and drive is None:
            raise InputError(
                f"friction={friction!r} models the drive's friction at standstill: give a "
                "DriveModel (drive=...), or friction='smooth' for measured torques",
                field="friction",
            )
        self.friction = friction
        self.presliding = positive(presliding, "presliding", unit="rad")
        self.robot, self.nv, self.joint_names = robot, nv, robot.joint_names
        if out_of_range not in OUT_OF_RANGE_POLICIES:
            raise InputError(
                f"out_of_range must be one of {OUT_OF_RANGE_POLICIES}, got {out_of_range!r}",
                field="out_of_range",
            )
        self.out_of_range = out_of_range
        self.limit_margin = positive(limit_margin, "limit_margin")
        lim = robot.torque_limit * self.limit_margin
        self.limit: FloatArray = np.where(np.isfinite(lim) & (lim > 0), lim, np.inf)
        self.limit.setflags(write=False)
        self.inv_limit: FloatArray = 1.0 / self.limit
        self.inv_limit.setflags(write=False)
        self.drive = None if drive is None else drive.reordered(robot.joint_names)
        self.payload = payload
        self.gravity_model: pin.Model = robot.model if payload is None else (
            payload.gravity_model(robot))  # fmt: skip
        # what the samples give: motor currents, or joint torques (no drive, or a drive
        # identified on measured torques, gains 1: its friction model still applies)
        torque_drive = self.drive is not None and self.drive.metadata.get("signal") == "tau"
        self.signal = "tau" if self.drive is None or torque_drive else "current"
        tn = per_joint_noise(torque_noise, "torque_noise", nv, "N·m")
        cn = per_joint_noise(current_noise, "current_noise", nv, "A")
        if self.drive is None or self.signal == "tau":
            self.noise_std = tn
        else:
            self.noise_std = None if cn is None else np.abs(self.drive.gains) * cn
        self.model_std = per_joint_noise(model_std, "model_std", nv, "N·m")
        self._shape = (nv,)
        self.q_bound, self.dq_bound = plausible_bounds(robot)
        self._q_min_bound = float(np.min(self.q_bound))  # the fast path's test
        self._dq_min_bound = float(np.min(self.dq_bound))
        self._abs = np.empty(nv)
        self._friction = None if self.drive is None else self._bind_friction(self.drive)

    @staticmethod
    def _bind_friction(drive: DriveModel) -> _Friction:
        strib = None
        if drive.stribeck is not None and drive.v_stribeck is not None:
            strib = (drive.stribeck - drive.coulomb, -1.0 / drive.v_stribeck**2)
        return _Friction(drive.gains, drive.coulomb, drive.viscous, 1.0 / drive.v_eps, strib)

    def drive_law(self) -> tuple[FloatArray, ...] | None:
        """The drive's law as (gains, coulomb, viscous, [1/v_eps], f_s − f_c, −1/v_s²).

        What :meth:`torque` computes, for a compiled core; the two Stribeck arrays are empty
        without a Stribeck term. None without a drive.
        """
        fr = self._friction
        if fr is None:
            return None
        empty = np.zeros(0)
        strib = fr.stribeck if fr.stribeck is not None else (empty, empty)
        return (fr.gains, fr.coulomb, fr.viscous, np.array([fr.inv_eps]), *strib)

    def friction_state(self) -> StandstillFriction | None:
        """A fresh friction state for one estimator (None with ``friction="smooth"``)."""
        if self.friction == "smooth" or self.drive is None:
            return None
        return StandstillFriction(self.drive, self.friction, presliding=self.presliding)

    # ------------------------------------------------------------------------- per sample
    def arrays(self, sample: JointSample) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return (q, q̇, signal) of ``sample`` as checked (nv,) float arrays (:meth:`checked`)."""
        raw = sample.current if self.signal == "current" else sample.tau
        return self.checked(sample.t, sample.q, sample.dq, raw)

    def checked(
        self, t: float, q: ArrayLike, dq: ArrayLike, raw: ArrayLike | None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return (q, q̇, signal) as (nv,) float arrays, checked.

        The fast path accepts float64 arrays of the right size with finite values as they are;
        anything else goes through :meth:`check` for a precise error (or a converted copy).
        """
        shape, f64, nd = self._shape, np.float64, np.ndarray
        ok = (
            type(q) is nd and type(dq) is nd and type(raw) is nd
            and q.shape == shape and dq.shape == shape and raw.shape == shape
            and q.dtype == f64 and dq.dtype == f64 and raw.dtype == f64
        )  # fmt: skip
        # max |values| under the smallest per-joint bound imply every joint is within its own;
        # a NaN makes the max NaN, which fails the test (no product: no overflow warning)
        if ok:
            buf = self._abs
            np.abs(q, out=buf)  # type: ignore[call-overload]
            if buf.max() <= self._q_min_bound:
                np.abs(dq, out=buf)  # type: ignore[call-overload]
                if buf.max() <= self._dq_min_bound:
                    np.abs(raw, out=buf)  # type: ignore[arg-type]
                    if buf.max() <= MAX_SIGNAL:
                        return q, dq, raw  # type: ignore[return-value]
        return self.check(t, q, dq, raw)

    def check(
        self, t: float, q: ArrayLike, dq: ArrayLike, raw: ArrayLike | None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Validate one sample fully; return copies of (q, q̇, signal).

        Raises:
            InputError: the signal this input uses is missing. ShapeError: wrong size.
            NonFiniteError: NaN/Inf (the message names the joint and time).
        """
        at = f" (sample at t = {t!r} s)"
        sig = self.signal
        if raw is None:
            hint = (
                "give measured joint torques, or a DriveModel to use currents"
                if sig == "tau"
                else "give motor currents, or no drive model to use measured torques"
            )
            raise InputError(f"the sample has no {sig}{at}; {hint}", field=sig)  # fmt: skip
        out = []
        for name, value in (("q", q), ("dq", dq), (sig, raw)):
            arr = as_float_array(real_values(value, name), name, ndim=1, finite=False)
            if arr.shape != self._shape:
                raise ShapeError(
                    f"{name} has {arr.size} values{at}, the robot {self.robot.name} has "
                    f"{self.nv} joints ({', '.join(self.joint_names)}); reorder or select the "
                    "columns with robot.joint_order",
                    field=name,
                )
            bad = np.flatnonzero(~np.isfinite(arr))
            if len(bad):
                raise self._nonfinite(name, arr, bad, at)
            out.append(arr)
        if float(np.max(np.abs(out[2]))) > MAX_SIGNAL:  # squares would overflow in the maths
            raise InputError(f"{sig} holds absurdly large values{at}", field=sig)
        for name, arr, bound, unit in (("q", out[0], self.q_bound, "rad"),
                                       ("dq", out[1], self.dq_bound, "rad/s")):  # fmt: skip
            far = np.flatnonzero(np.abs(arr) > bound)
            if len(far):
                j = int(far[0])
                raise ImplausibleSampleError(
                    f"{name} of {self.joint_names[j]} is {arr[j]:.6g} {unit}{at}, beyond any "
                    f"motion of this robot (|{name}| ≤ {bound[j]:.3g} {unit}: its limits "
                    f"{'plus 1 rad' if name == 'q' else 'times 10'}); degrees instead of "
                    "radians, or a corrupt sample? The estimator refused it and kept its state",
                    field=name,
                )
        return out[0], out[1], out[2]

    def _nonfinite(self, name: str, arr: FloatArray, bad: np.ndarray, at: str) -> InputError:
        joints = ", ".join(f"{self.joint_names[j]} = {arr[j]}" for j in bad)
        return NonFiniteError(
            f"{name} holds NaN/Inf{at}: {joints}; the estimator refused the sample and kept its "
            "state: drop or interpolate it (the next sample then counts as a gap)",
            field=name,
        )

    def torque(self, raw: FloatArray, dq: FloatArray) -> FloatArray:
        """Link-side joint torque τ (nv,) [N·m] from the checked signal and velocity [rad/s].

        Measured torques pass through; currents give k·i − τ_f(q̇) (``DriveModel``'s law).
        """
        fr = self._friction
        if fr is None:
            return raw
        s = np.tanh(dq * fr.inv_eps)
        if fr.stribeck is None:
            return fr.gains * raw - (fr.coulomb * s + fr.viscous * dq)
        # the Coulomb level raised near rest: f_c + (f_s − f_c)·exp(−(q̇/v_s)²)
        level = fr.stribeck[0] * np.exp(dq * dq * fr.stribeck[1]) + fr.coulomb
        return fr.gains * raw - (level * s + fr.viscous * dq)

    def in_range(self, tau: FloatArray, t: float) -> bool:
        """True when every |τ_j| ≤ limit_j; with ``out_of_range="raise"`` refuse otherwise.

        Raises:
            TorqueRangeError: a torque beyond the limit while the policy is ``"raise"``.
            ImplausibleSampleError: a torque beyond 100 × the limit, whatever the policy
                (integrated, it would poison an observer for many time constants).
        """
        if not (np.abs(tau) > self.limit).any():
            return True
        far = np.flatnonzero(np.abs(tau) > IMPLAUSIBLE_TORQUE * self.limit)
        if len(far):  # no torque of this robot: refused whatever the policy
            j = int(far[0])
            raise ImplausibleSampleError(
                f"the joint torque of {self.joint_names[j]} is {tau[j]:.6g} N·m at t = {t!r} "
                f"s, over {IMPLAUSIBLE_TORQUE:g} × its limit {self.limit[j]:.4g} N·m; wrong "
                "units (mA for A?), gains or columns, or a corrupt sample? The estimator "
                "refused it and kept its state",
                field=self.signal,
            )
        if self.out_of_range == "raise":
            raise TorqueRangeError(self.describe_out_of_range(tau, t), field=self.signal)
        return False

    def describe_out_of_range(self, tau: FloatArray, t: float) -> str:
        """A message naming the joints whose torque is beyond the limit and likely causes."""
        bad = np.flatnonzero(np.abs(tau) > self.limit)
        joints = ", ".join(
            f"{self.joint_names[j]} {tau[j]:.4g} N·m (limit {self.limit[j]:.4g})" for j in bad
        )
        cause = ("wrong units or columns of the torque signal" if self.drive is None
                 else "wrong drive gains [N·m/A] or current units")  # fmt: skip
        return (
            f"joint torque beyond the effort limit × {self.limit_margin:g} at t = {t!r} s: "
            f"{joints}; check for {cause}, or raise limit_margin"
        )

    def payload_torque(self, q: ArrayLike) -> FloatArray:
        """τ_payload(q) (nv,) [N·m] that the estimators subtract (zeros without a payload)."""
        if self.payload is None:
            return np.zeros(self.nv)
        return self.payload.joint_torque(self.robot, q)

"""Joint references and joint controllers for the simulated robot (seeded, within limits).

A :class:`JointReference` is a sum of sinusoids per joint, ``q_ref(t) = c + Σ_k a_k·sin(2π f_k t
+ φ_k)``, with its exact derivatives; :meth:`JointReference.hold` (no motion),
:meth:`JointReference.sinusoid` (one sine per joint) and :meth:`JointReference.random_smooth`
(random amplitudes, frequencies and phases scaled so that ``|q − c| ≤ Σ|a|`` stays inside the
joint limits and ``Σ|a|·2πf`` below a fraction of the velocity limits) build it.

:class:`JointController` is PD plus a model term computed on the NOMINAL Pinocchio model (so a
model mismatch of the simulated robot shows in the tracking): ``"gravity"`` τ = Kp·e + Kd·ė +
g(q); ``"inverse_dynamics"`` τ = Kp·e + Kd·ė + RNEA(q, q̇, q̈_ref); ``"computed_torque"`` τ =
RNEA(q, q̇, q̈_ref + Kp·e + Kd·ė), with e = q_ref − q from the MEASURED q, q̇.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError, ShapeError
from forcesense.robot.model import RobotModel

__all__ = ["CONTROL_MODES", "JointController", "JointReference", "joint_range"]

CONTROL_MODES = ("gravity", "inverse_dynamics", "computed_torque")


def joint_range(robot: RobotModel) -> tuple[FloatArray, FloatArray]:
    """The joint limits (lower, upper) [rad or m], each (nv,); ±π where the URDF gives none.

    A joint whose limits are not finite or not increasing gets [−π, π].
    """
    lo, hi = robot.q_lower, robot.q_upper
    ok = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    return np.where(ok, lo, -np.pi), np.where(ok, hi, np.pi)


@dataclass(frozen=True)
class JointReference:
    """A sum-of-sinusoids joint reference (see the module docstring).

    Attributes:
        center: (nv,) c [rad or m]. amplitude: (K, nv) a_k [rad or m].
        frequency: (K, nv) f_k [Hz]. phase: (K, nv) φ_k [rad].
    """

    center: FloatArray
    amplitude: FloatArray
    frequency: FloatArray
    phase: FloatArray

    def __post_init__(self) -> None:
        c = as_float_array(self.center, "center", ndim=1, readonly=True)
        object.__setattr__(self, "center", c)
        for name in ("amplitude", "frequency", "phase"):
            arr = as_float_array(getattr(self, name), name, ndim=2, readonly=True)
            if arr.shape[1] != len(c) or arr.shape != np.shape(self.amplitude):
                raise ShapeError(f"{name} must have shape (K, {len(c)})", field=name)
            object.__setattr__(self, name, arr)
        if np.any(self.frequency < 0):
            raise InputError("frequency must be non-negative [Hz]", field="frequency")

    @property
    def nv(self) -> int:
        """Number of joints."""
        return len(self.center)

    @classmethod
    def hold(cls, q: ArrayLike) -> JointReference:
        """Hold still at ``q`` [rad or m]."""
        c = as_float_array(q, "q", ndim=1)
        z = np.zeros((1, len(c)))
        return cls(c, z, z, z)

    @classmethod
    def sinusoid(
        cls, center: ArrayLike, amplitude: ArrayLike, frequency: ArrayLike, phase: ArrayLike = 0.0
    ) -> JointReference:
        """One sine per joint; scalars broadcast over the joints of ``center``."""
        c = as_float_array(center, "center", ndim=1)
        args = ((amplitude, "amplitude"), (frequency, "frequency"), (phase, "phase"))
        rows = [np.broadcast_to(as_float_array(x, n, ndim=(0, 1)), c.shape)[None] for x, n in args]
        return cls(c, *rows)

    @classmethod
    def random_smooth(
        cls,
        robot: RobotModel,
        *,
        seed: int = 0,
        n_sines: int = 5,
        frequency_range: Sequence[float] = (0.05, 0.5),
        margin: float = 0.1,
        velocity_fraction: float = 0.5,
        max_amplitude: float = 1.0,
        center: ArrayLike | None = None,
    ) -> JointReference:
        """Random smooth motion that stays inside the joint and velocity limits.

        Args:
            robot: gives the limits (joints without finite limits use ±π).
            seed: random seed.
            n_sines: K sines per joint.
            frequency_range: (min, max) frequency [Hz].
            margin: fraction of each joint's range kept free at both ends.
            velocity_fraction: peak velocity as a fraction of the URDF velocity limit (2 rad/s
                where the URDF gives none).
            max_amplitude: cap on Σ|a| per joint [rad or m].
            center: the centre c (default: random in the middle of the range).
        """
        if n_sines < 1 or not 0 <= margin < 0.5:
            raise InputError("need n_sines ≥ 1 and 0 ≤ margin < 0.5", field="n_sines")
        fmin, fmax = (positive(f, "frequency_range", unit="Hz") for f in frequency_range)
        positive(velocity_fraction, "velocity_fraction")
        rng = np.random.default_rng(seed)
        lo, hi = joint_range(robot)
        lo, hi = lo + margin * (hi - lo), hi - margin * (hi - lo)
        c = (lo + (hi - lo) * rng.uniform(0.35, 0.65, robot.nv) if center is None
             else as_float_array(center, "center", shape=(robot.nv,)))  # fmt: skip
        budget = np.clip(np.minimum(c - lo, hi - c), 0.0, max_amplitude)
        vlim = robot.velocity_limit
        vmax = velocity_fraction * np.where(np.isfinite(vlim) & (vlim > 0), vlim, 2.0)
        shape = (n_sines, robot.nv)
        f = rng.uniform(min(fmin, fmax), max(fmin, fmax), shape)
        raw = rng.uniform(0.5, 1.0, shape)
        scale = np.minimum(budget / raw.sum(0), vmax / (raw * 2 * np.pi * f).sum(0))
        return cls(c, raw * scale, f, rng.uniform(0.0, 2 * np.pi, shape))

    def sample(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Return q_ref, q̇_ref, q̈_ref at times ``t`` (N,) [s], each (N, nv)."""
        tt = as_float_array(t, "t", ndim=1)
        w = 2 * np.pi * self.frequency
        arg = tt[:, None, None] * w[None] + self.phase[None]
        s, co = np.sin(arg), np.cos(arg)
        q = self.center + np.einsum("nkj,kj->nj", s, self.amplitude)
        dq = np.einsum("nkj,kj->nj", co, self.amplitude * w)
        ddq = -np.einsum("nkj,kj->nj", s, self.amplitude * w * w)
        return q, dq, ddq

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters."""
        return {n: getattr(self, n).tolist() for n in ("center", "amplitude", "frequency", "phase")}


class JointController:
    """PD + nominal-model feedforward (modes in the module docstring), gains per joint.

    Args:
        robot: the NOMINAL model the controller computes g or RNEA with.
        kp: (nv,) or scalar stiffness [N·m/rad] (``computed_torque``: [1/s²]); default tuned.
        kd: (nv,) or scalar damping [N·m·s/rad] (``computed_torque``: [1/s]); default tuned.
        mode: one of ``CONTROL_MODES``.
        bandwidth: for default gains, closed-loop natural frequency ω/2π [Hz]. The PD modes
            use Kp = m·ω², Kd = 2ζ·m·ω with m_i = 1/(M⁻¹)_ii at the middle of the joint ranges,
            the inertia joint i sees with the other joints free (not M_ii, which would make
            the fast coupled modes unstable at 1 kHz: dt·λ(M⁻¹Kd) ≤ dt·nv·2ζω stays < 2).
        damping_ratio: for default gains [-].

    Raises:
        InputError: unknown mode; NonFiniteError: NaN/Inf gains; ShapeError: wrong length.
    """

    def __init__(
        self,
        robot: RobotModel,
        kp: ArrayLike | None = None,
        kd: ArrayLike | None = None,
        *,
        mode: str = "gravity",
        bandwidth: float = 5.0,
        damping_ratio: float = 1.0,
    ) -> None:
        if mode not in CONTROL_MODES:
            raise InputError(f"unknown mode {mode!r}; use one of {CONTROL_MODES}", field="mode")
        w = 2 * np.pi * positive(bandwidth, "bandwidth", unit="Hz")
        zeta = positive(damping_ratio, "damping_ratio")
        lo, hi = joint_range(robot)
        if mode == "computed_torque":
            inertia = np.ones(robot.nv)
        else:  # the inertia each joint sees with the others free: 1/(M⁻¹)_ii ≤ M_ii
            inertia = 1.0 / np.diag(np.linalg.inv(robot.mass_matrix(0.5 * (lo + hi))))
        self.kp = self._gain(inertia * w * w if kp is None else kp, "kp", robot.nv)
        self.kd = self._gain(inertia * 2 * zeta * w if kd is None else kd, "kd", robot.nv)
        self.mode = mode
        self._model = robot.model
        self._data = robot.model.createData()

    @staticmethod
    def _gain(value: ArrayLike, name: str, nv: int) -> FloatArray:
        arr = as_float_array(value, name, ndim=(0, 1))
        if arr.ndim == 1 and len(arr) != nv:
            raise ShapeError(f"{name} needs 1 or {nv} values (one per joint)", field=name)
        if np.any(arr < 0):
            raise InputError(f"{name} must be non-negative", field=name)
        out = np.broadcast_to(arr, (nv,)).copy()
        out.setflags(write=False)
        return out

    def torque(
        self, q: FloatArray, dq: FloatArray, q_ref: FloatArray, dq_ref: FloatArray,
        ddq_ref: FloatArray,
    ) -> FloatArray:  # fmt: skip
        """Motor torque (nv,) [N·m] from measured q, q̇ and the reference (no input checks)."""
        if self.mode == "computed_torque":
            a = ddq_ref + self.kp * (q_ref - q) + self.kd * (dq_ref - dq)
            return np.array(pin.rnea(self._model, self._data, q, dq, a))
        pd = self.kp * (q_ref - q) + self.kd * (dq_ref - dq)
        if self.mode == "gravity":
            return pd + pin.computeGeneralizedGravity(self._model, self._data, q)
        return pd + pin.rnea(self._model, self._data, q, dq, ddq_ref)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"mode": self.mode, "kp": self.kp.tolist(), "kd": self.kd.tolist()}

"""The sensorless tare: remove the slowly varying model error of τ_ext while the robot is free.

A model-based τ̂_ext = τ_measured − τ_model carries the robot model's error: link masses and
centres of mass a few per cent or millimetres off, an unmodelled payload, torque-sensor offsets.
At standstill in free space that error is all τ̂_ext shows, so it can be measured, as an F/T
sensor's bias is (:meth:`~forcesense.ftsensor.compensator.GravityCompensator.tare`).

**What is stored.** A joint-torque offset measured at the tare configuration q₀ is exact there
only: the error of a mass or CoM is a *gravity* torque, Y_g(q)·δπ (Y_g the static torque
regressor, δπ the error of every body's mass m and first moment m·c), which turns with the arm.
:class:`SensorlessTare` therefore stores an inertial-parameter error δπ̂ and a joint bias b̂, and
subtracts ``offset(q) = Y_g(q)·δπ̂ + b̂`` at every configuration. One tare gives nv equations for
4·nbodies + nv unknowns; the estimate is the conditional mean under a Gaussian prior on the
errors (``TareSettings``: masses ±5 %, CoMs ±5 mm, an optional payload on the last body, joint
biases), x̂ = W·Aᵀ(A·W·Aᵀ + σ²I)⁻¹·Δτ₀ with A = [Y_g(q₀), I]. It reproduces Δτ₀ at q₀ (to σ),
and elsewhere it is the minimum-mean-square-error prediction from that one measurement under
the prior: never worse in expectation than keeping Δτ₀ constant, which is one of the linear
predictions it is the best of (the test suite measures both on the twin after a move).

**When.** :meth:`SensorlessTare.tare` tares on the recent samples (call it with no contact);
:meth:`SensorlessTare.tare_from` on given samples; with ``TareSettings(auto=True)`` the tare
happens by itself after ``quiet_time`` seconds of quiet, decided from the data only:

* every joint speed below ``max_velocity``;
* the corrected τ̂_ext below the contact level ``level_base + level_gravity·|g_j(q)|`` on every
  joint, and no contact by the collision detector's verdict in a monitor;
* the uncorrected τ̂_ext below that level too (the offset is a model error: a contact that
  grows more slowly than the tares follow cannot be absorbed past the level);
* τ̂_ext steady: every sample of the window within ``steady`` of the window's mean.

A contact already present when the robot comes to rest keeps τ̂_ext above the level and is never
tared away; a contact weaker than the level cannot be told from model error at standstill by any
τ-only method. ``TareSettings(interval=(t0, t1))`` tares on that interval (at ``t1`` when
streaming; from the start in :meth:`~forcesense.sensorless.events.monitor.ContactMonitor.run`,
which knows the recording). Every new offset is blended in over ``ramp_time`` seconds, so the
output does not jump.
"""

from __future__ import annotations

import math
import re
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError
from forcesense.robot.model import RobotModel

__all__ = ["SensorlessTare", "TareSettings"]

_SPEC = re.compile(r"^\s*([-+0-9.eE]+)\s*:\s*([-+0-9.eE]+)\s*$")


@dataclass(frozen=True)
class TareSettings:
    """How and when :class:`SensorlessTare` tares (units SI).

    Attributes:
        auto: tare by itself at quiet no-contact intervals.
        interval: (t0, t1) [s] on the recording's clock to tare on, or None.
        quiet_time: how long the robot must have been quiet before an automatic tare [s]; also
            the window :meth:`SensorlessTare.tare` averages.
        max_velocity: the largest joint speed that counts as standstill [rad/s].
        level_base, level_gravity: a joint is free of contact while its corrected |τ̂_ext| is
            below ``level_base + level_gravity·|g_j(q)|`` [N·m, -] (the model error scales with
            the gravity torque).
        steady: every sample of the window within this of the window's mean [N·m].
        ramp_time: a new offset is blended in over this time [s] (0: at once).
        mass_std: prior relative error of every body's mass [-].
        com_std: prior error of every body's centre of mass, each axis [m].
        payload_mass_std: prior of an unmodelled payload on the last body [kg] (0: none).
        payload_com_std: prior spread of that payload's centre of mass, each axis [m].
        bias_std: prior of a constant joint-torque offset (sensor bias) [N·m].
    """

    auto: bool = False
    interval: tuple[float, float] | None = None
    quiet_time: float = 0.5
    max_velocity: float = 0.02
    level_base: float = 1.0
    level_gravity: float = 0.1
    steady: float = 0.3
    ramp_time: float = 0.2
    mass_std: float = 0.05
    com_std: float = 0.005
    payload_mass_std: float = 0.0
    payload_com_std: float = 0.05
    bias_std: float = 0.1

    def __post_init__(self) -> None:
        for name in ("quiet_time", "max_velocity", "steady"):
            positive(getattr(self, name), name)
        for name in ("level_base", "level_gravity", "ramp_time", "mass_std", "com_std",
                     "payload_mass_std", "payload_com_std", "bias_std"):  # fmt: skip
            positive(getattr(self, name), name, allow_zero=True)
        if self.interval is not None:
            t0, t1 = (float(v) for v in self.interval)
            if not (math.isfinite(t0) and math.isfinite(t1)) or t0 >= t1:
                raise InputError(f"the tare interval {t0:g}:{t1:g} s needs T0 < T1 (finite "
                                 "times on the recording's clock); give a quiet stretch "
                                 "without contact, e.g. --tare 0.2:0.8", field="tare")  # fmt: skip
            object.__setattr__(self, "interval", (t0, t1))

    @classmethod
    def parse(cls, spec: str | TareSettings | None) -> TareSettings | None:
        """``"auto"``, ``"none"`` (or None) or ``"T0:T1"`` [s] (the CLI's ``--tare``).

        Raises:
            InputError: anything else, or T0 ≥ T1.
        """
        if spec is None or isinstance(spec, TareSettings):
            return spec
        text = str(spec).strip().lower()
        if text == "none":
            return None
        if text == "auto":
            return cls(auto=True)
        m = _SPEC.match(text)
        if m is None:
            raise InputError(f"--tare {spec!r}: use auto, none or T0:T1 (seconds on the "
                             "recording's clock, e.g. 0.2:0.8)", field="tare")  # fmt: skip
        try:
            t0, t1 = float(m.group(1)), float(m.group(2))
        except ValueError:
            raise InputError(f"--tare {spec!r}: T0 and T1 must be numbers [s], e.g. 0.2:0.8",
                             field="tare") from None  # fmt: skip
        return cls(interval=(t0, t1))


class SensorlessTare:
    """Offset model, tare and automatic tare of τ̂_ext (module docstring).

    Args:
        robot: the NOMINAL robot model (the estimator's).
        settings: :class:`TareSettings` (default: manual tares only).
    """

    def __init__(self, robot: RobotModel, settings: TareSettings | None = None) -> None:
        self.robot = robot
        self.settings = settings or TareSettings()
        s, nv = self.settings, robot.nv
        self._nominal = [pin.Inertia(robot.model.inertias[j]) for j in range(robot.model.njoints)]
        self._model = robot.model.copy()  # the nominal model + δπ̂: its gravity − nominal's
        self._data, self._data0 = self._model.createData(), robot.model.createData()
        nb = robot.model.njoints - 1
        W = np.zeros((4 * nb + nv, 4 * nb + nv))
        for b in range(nb):
            m, c = self._nominal[b + 1].mass, np.asarray(self._nominal[b + 1].lever)
            blk = np.zeros((4, 4))  # cov of (δm, δ(m·c)), δ(m·c) = δm·c + m·δc
            v = np.r_[1.0, c]
            blk += (s.mass_std * m) ** 2 * np.outer(v, v)
            blk[1:, 1:] += (m * s.com_std) ** 2 * np.eye(3)
            if b == nb - 1 and s.payload_mass_std > 0:  # a payload about the end effector
                d = np.zeros(3)
                if robot.end_effector and robot.model.existFrame(robot.end_effector):
                    fr = robot.model.frames[robot.model.getFrameId(robot.end_effector)]
                    d = np.asarray(fr.placement.translation) if fr.parentJoint == nb else d
                v = np.r_[1.0, d]
                blk += s.payload_mass_std**2 * np.outer(v, v)
                blk[1:, 1:] += (s.payload_mass_std * s.payload_com_std) ** 2 * np.eye(3)
            W[4 * b : 4 * b + 4, 4 * b : 4 * b + 4] = blk
        W[4 * nb :, 4 * nb :] = s.bias_std**2 * np.eye(nv)
        self._W, self._nb = W, nb
        self._cols = np.array([10 * b + i for b in range(nb) for i in range(4)])
        self.reset()

    # ------------------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget every tare (offset 0) and the sample history (a new recording)."""
        n = 4 * self._nb + self.robot.nv
        self._x, self._x_old = np.zeros(n), np.zeros(n)
        self._ramp_t0: float | None = None  # start time of the ramp, None: no ramp
        self._pending = False  # a ramp starts at the next sample
        self._x_used = np.zeros(n)
        self._cache_q: FloatArray | None = None
        self._model_x: FloatArray | None = None
        self._cache_off = np.zeros(self.robot.nv)
        self._recent: deque[tuple[float, FloatArray, FloatArray]] = deque()
        self._quiet_since: float | None = None
        self._interval: list[tuple[FloatArray, FloatArray]] = []
        self._interval_done = False
        self.tare_times: list[float] = []
        self._t = -math.inf

    @property
    def parameters(self) -> FloatArray:
        """The stored errors: (4·nbodies,) δ(m, m·c) per body [kg, kg·m], then (nv,) b [N·m]."""
        return self._x.copy()

    def offset(self, q: ArrayLike) -> FloatArray:
        """The offset subtracted at ``q`` once any ramp is over [N·m]."""
        qq = as_float_array(q, "q", shape=(self.robot.nv,))
        return self._offset_of(self._x, qq) if self._x.any() else np.zeros(self.robot.nv)

    def _offset_of(self, x: FloatArray, q: FloatArray) -> FloatArray:
        nb = self._nb
        if self._model_x is None or not np.array_equal(x, self._model_x):
            for b in range(nb):
                p = self._nominal[b + 1].toDynamicParameters().copy()
                p[:4] += x[4 * b : 4 * b + 4]
                if p[0] <= 0.0:
                    p[0] = 1e-9  # a prior this wide is absurd; keep the model valid
                self._model.inertias[b + 1] = pin.Inertia.FromDynamicParameters(p)
            self._model_x = x.copy()
        g = pin.computeGeneralizedGravity(self._model, self._data, q)
        g0 = pin.computeGeneralizedGravity(self.robot.model, self._data0, q)
        return np.asarray(g - g0) + x[4 * nb :]

    def _fit(self, q: FloatArray, tau: FloatArray) -> FloatArray:
        """x̂ from the mean configuration and τ̂_ext of the tare samples (conditional mean)."""
        z = np.zeros(self.robot.nv)
        Y = self.robot.torque_regressor(q, z, z)[:, self._cols]
        A = np.hstack([Y, np.eye(self.robot.nv)])
        S = A @ self._W @ A.T + (1e-3) ** 2 * np.eye(self.robot.nv)
        return self._W @ A.T @ np.linalg.solve(S, tau)

    # ------------------------------------------------------------------------------ tares
    def tare_from(self, q: ArrayLike, tau_ext: ArrayLike, *, ramp: bool = True) -> None:
        """Tare on no-contact samples: (N, nv) q [rad] and the UNCORRECTED τ̂_ext [N·m].

        The new offset is blended in over ``ramp_time`` from the next sample (``ramp=False``:
        at once, e.g. before a replay starts).

        Raises:
            InputError: no sample, or arrays of other shapes.
        """
        nv = self.robot.nv
        Q = as_float_array(q, "q", ndim=(1, 2)).reshape(-1, nv) if np.size(q) else None
        T = as_float_array(tau_ext, "tau_ext", ndim=(1, 2)).reshape(-1, nv) if np.size(
            tau_ext) else None  # fmt: skip
        if Q is None or T is None or len(Q) != len(T):
            raise InputError("tare_from needs the same number (≥ 1) of q and τ_ext samples, "
                             "taken at rest without contact", field="tau_ext")  # fmt: skip
        x = self._fit(Q.mean(axis=0), T.mean(axis=0))
        self._set(x, ramp)

    def tare_interval(self, t: ArrayLike, q: ArrayLike, tau_ext: ArrayLike,
                      valid: ArrayLike | None = None) -> None:  # fmt: skip
        """Tare at once on the settings' ``interval`` of a recording (offline, before a replay).

        Args:
            t: (N,) the recording's times [s].
            q: (N, nv) joint positions [rad].
            tau_ext: (N, nv) the UNCORRECTED τ̂_ext [N·m].
            valid: (N,) usable estimates (default all).

        Raises:
            InputError: no interval in the settings, an interval outside the recording, or no
                valid estimate inside it (the observer still settling).
        """
        iv = self.settings.interval
        if iv is None:
            raise InputError("tare_interval needs TareSettings(interval=(t0, t1))",
                             field="tare")  # fmt: skip
        tt = as_float_array(t, "t", ndim=1)
        ok = np.ones(len(tt), dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
        if len(tt) == 0 or iv[0] < tt[0] or iv[1] > tt[-1]:
            span = "empty" if len(tt) == 0 else f"{tt[0]:g} to {tt[-1]:g} s"
            raise InputError(f"the tare interval {iv[0]:g}:{iv[1]:g} s is not inside the "
                             f"recording ({span}); pick T0:T1 inside it, at rest without "
                             "contact", field="tare")  # fmt: skip
        inside = (tt >= iv[0]) & (tt <= iv[1]) & ok
        if not inside.any():
            raise InputError(f"no valid estimate in the tare interval {iv[0]:g}:{iv[1]:g} s "
                             "(the estimator is still settling there); start it later",
                             field="tare")  # fmt: skip
        nv = self.robot.nv
        Q = as_float_array(q, "q", shape=(len(tt), nv))
        T = as_float_array(tau_ext, "tau_ext", shape=(len(tt), nv), finite=False)
        self.tare_from(Q[inside], T[inside], ramp=False)
        self._interval_done = True
        self.tare_times.append(float(tt[0]))

    def tare(self) -> None:
        """Tare on the samples of the last ``quiet_time`` seconds (call it with no contact).

        Raises:
            InputError: no valid sample seen since the last reset.
        """
        if not self._recent:
            raise InputError("tare() needs valid estimates first: feed samples through the "
                             "monitor (update or run), at rest and without contact",
                             field="tare")  # fmt: skip
        q = np.array([r[1] for r in self._recent])
        tau = np.array([r[2] for r in self._recent])
        self._set(self._fit(q.mean(axis=0), tau.mean(axis=0)), True)
        self.tare_times.append(self._t)

    def _set(self, x: FloatArray, ramp: bool) -> None:
        self._x_old = self._x_used.copy()
        self._x = x
        self._cache_q = None
        if ramp and self.settings.ramp_time > 0:
            self._pending, self._ramp_t0 = True, None
        else:
            self._pending, self._ramp_t0, self._x_old = False, None, x.copy()

    # ------------------------------------------------------------------------------ per sample
    def correct(self, t: float, q: FloatArray, dq: FloatArray, tau_ext: FloatArray,
                valid: bool = True, contact: bool = False) -> FloatArray:  # fmt: skip
        """The corrected τ̂_ext − offset(q) of one sample [N·m] (and any automatic tare).

        Args:
            t: time [s].
            q: (nv,) joint positions [rad] (checked by the caller).
            dq: (nv,) joint velocities [rad/s].
            tau_ext: (nv,) the estimator's τ̂_ext [N·m].
            valid: the estimate is usable (else no tare learns from it).
            contact: a collision detector reports contact (no tare then).
        """
        t = float(t)
        self._t = t
        if self._pending:
            self._pending, self._ramp_t0 = False, t
        x = self._x
        if self._ramp_t0 is not None:
            s = (t - self._ramp_t0) / self.settings.ramp_time
            if s >= 1.0:
                self._ramp_t0 = None
            else:
                x = (1.0 - s) * self._x_old + s * self._x
                self._cache_q = None
        self._x_used = x
        if not x.any():
            off = np.zeros(self.robot.nv)
        elif self._cache_q is not None and np.max(np.abs(q - self._cache_q)) < 1e-4:
            off = self._cache_off
        else:
            off = self._offset_of(x, q)
            self._cache_q, self._cache_off = q.copy(), off
        out = tau_ext - off
        if valid:
            self._watch(t, q, dq, tau_ext, out, contact)
        return out

    def _watch(self, t: float, q: FloatArray, dq: FloatArray, raw: FloatArray,
               out: FloatArray, contact: bool) -> None:  # fmt: skip
        """Keep the recent window, and tare at a quiet stretch or at the end of the interval."""
        s = self.settings
        rec = self._recent
        rec.append((t, q.copy(), raw.copy()))
        while rec and rec[0][0] < t - s.quiet_time:
            rec.popleft()
        if s.interval is not None and not self._interval_done:
            if s.interval[0] <= t <= s.interval[1]:
                self._interval.append((q.copy(), raw.copy()))
            elif t > s.interval[1]:
                self._interval_done = True
                if self._interval:
                    qs, taus = zip(*self._interval, strict=True)
                    self.tare_from(np.array(qs), np.array(taus))
                    self.tare_times.append(t)
        if not s.auto:
            return
        quiet = not contact and float(np.max(np.abs(dq))) <= s.max_velocity
        if quiet:
            g = pin.computeGeneralizedGravity(self.robot.model, self._data0, q)
            level = s.level_base + s.level_gravity * np.abs(g)
            # the corrected estimate shows no contact, and the offset stays a model error: a
            # contact that grows slower than the tares cannot be absorbed past the level
            quiet = bool(np.all(np.abs(out) <= level) and np.all(np.abs(raw) <= level))
        if not quiet:
            self._quiet_since = None
            return
        if self._quiet_since is None:
            self._quiet_since = t
        if t - self._quiet_since < s.quiet_time:
            return
        tau = np.array([r[2] for r in rec if r[0] >= self._quiet_since])
        if len(tau) and np.all(np.abs(tau - tau.mean(axis=0)) <= s.steady):
            self.tare()
        self._quiet_since = t  # the next automatic tare after another quiet_time

"""Generalized momentum observer (De Luca): τ_ext without accelerations or M⁻¹.

With p = M(q)·q̇ the generalized momentum, the dynamics ``M·q̈ + C·q̇ + g = τ + τ_ext`` read
ṗ = τ + C(q, q̇)ᵀ·q̇ − g(q) + τ_ext (because Ṁ = C + Cᵀ). The observer

    r(t) = K_O·(p(t) − p(0) − ∫₀ᵗ (τ + Cᵀ·q̇ − g + r) ds),     K_O = diag(k_1 … k_nv) [1/s]

obeys ṙ = K_O·(τ_ext − r): **each r_i is a first-order low-pass of τ_ext,i with time constant
1/k_i** (r(0) = 0). Implemented per sample with the true interval h = t_k − t_{k−1}, exactly
for ṗ − u held over the step, u = τ + Cᵀ·q̇ − g taken at the start of the step (the torque a
digital controller holds over the period; this is also the simulator's semi-implicit step)::

    u_k  = τ_k + C(q_k, v_k)ᵀ·v_k − g(q_k)
    r_k  = e^{−K·h}·r_{k−1} + (1 − e^{−K·h})·((p_k − p_{k−1})/h − u_{k−1})

with p_k = M(q_k)·v_k computed as RNEA(q_k, 0, v_k) without gravity (no M⁻¹, no q̈), C from
Pinocchio's ``computeCoriolisMatrix``, g from ``computeGeneralizedGravity`` (of the payload
model, so a known payload is subtracted). v is the measured q̇, or its first-order low-pass
when ``velocity_cutoff`` is given. The step is stable for any h (a gap only makes r catch up).

**Choosing K_O.** Per joint, with σ_τ the torque noise [N·m], σ_v the velocity noise [rad/s],
h the period and ω_v = 2π·velocity_cutoff:

* latency: r reaches 63 % of a step of τ_ext after 1/k, 95 % after 3/k (20 / 60 ms at k = 50);
  a velocity low-pass adds about 1/ω_v;
* torque noise: std(r_i) = σ_τ·√(α/(2 − α)) ≈ σ_τ·√(k·h/2), α = 1 − e^{−k·h};
* velocity noise (dominant: it is differentiated through p = M·q̇): std(r_i) ≈
  k·√(Σ_j M_ij²·σ_v,j²) without a velocity filter, ≈ that × √(ω_v²·h/(2·(k + ω_v))) with one.

So noise grows with k (∝ √k from torques, ∝ k from velocities) while latency falls as 1/k.
Pick the largest k whose predicted std (:meth:`MomentumObserver.predicted_std`) is below what
the application tolerates (e.g. a collision threshold / 4), or the smallest k that meets the
latency the application needs. Typical: k = 20–100 /s at 1 kHz; filter velocity (10–50 Hz)
when it comes from differenced encoders. The estimate's ``std`` uses these formulas (exact
discrete forms) at the current M(q), refreshed every 32 samples; it covers torque (or current)
noise and the velocity noise through p, not friction evaluated at noisy velocities.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from forcesense._core import default_threads, lowpass_series, observer_core
from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, ShapeError
from forcesense.recording import Recording
from forcesense.robot.model import RobotModel
from forcesense.sensorless.estimation.estimator import (
    N_PERIOD,
    STD_REFRESH,
    ExternalTorqueEstimator,
)
from forcesense.sensorless.estimation.filters import LowPass
from forcesense.sensorless.estimation.inputs import (
    MAX_SIGNAL,
    JointTorqueInput,
    per_joint_noise,
)
from forcesense.sensorless.estimation.samples import (
    ExternalTorqueEstimate,
    ExternalTorqueSeries,
    JointSample,
)

__all__ = ["MomentumObserver", "momentum_noise_factors"]


def momentum_noise_factors(
    gain: ArrayLike, h: float, velocity_cutoff: float | None = None
) -> tuple[FloatArray, FloatArray]:
    """Noise gains of the discrete observer per joint (module docstring).

    Args:
        gain: (nv,) or scalar k [1/s].
        h: sample period [s].
        velocity_cutoff: f_c of the velocity low-pass [Hz], or None.

    Returns:
        (a_tau, a_vel): std(r) = a_tau·σ_τ from white torque noise, and
        std(r_i) = a_vel_i·√(Σ_j M_ij² σ_v,j²) from white velocity noise.
    """
    k = np.atleast_1d(np.asarray(gain, dtype=float))
    alpha = -np.expm1(-k * h)
    a_tau = np.sqrt(alpha / (2.0 - alpha))
    c = alpha / h
    if velocity_cutoff is None:  # H = α(1 − z⁻¹)/(h(1 − a z⁻¹))
        return a_tau, c * np.sqrt(2.0 / (2.0 - alpha))
    beta = -math.expm1(-2.0 * math.pi * velocity_cutoff * h)
    a = 1.0 - alpha  # H = cβ(1 − z⁻¹)/((1 − a z⁻¹)(1 − b z⁻¹))
    b = np.where(np.abs(a - (1.0 - beta)) < 1e-9, (1.0 - beta) * (1 - 1e-6), 1.0 - beta)
    A, B = (a - 1.0) / (a - b), (b - 1.0) / (b - a)
    s2 = A * A / (1 - a * a) + B * B / (1 - b * b) + 2 * A * B / (1 - a * b)
    return a_tau, c * beta * np.sqrt(s2)


class MomentumObserver(ExternalTorqueEstimator):
    """The generalized momentum observer (module docstring), streaming.

    Args:
        robot: the nominal robot model.
        inputs: how samples become joint torques (torques, or currents through a drive).
        gain: K_O, scalar or (nv,) [1/s], > 0.
        velocity_cutoff: cutoff of a first-order low-pass on q̇ [Hz], or None (no filter).
        velocity_noise: σ_v of the measured q̇ [rad/s] (scalar or (nv,)) for ``std``.
        period: nominal sample period [s] (default: from the first intervals).
        gap_factor: an interval longer than this × the period is a gap.
        max_gap: an interval longer than this [s] is a clock jump (default: the larger of 1 s
            and 1000 periods; see :mod:`~forcesense.sensorless.estimation.estimator`).
        backend: the core that does the arithmetic, "compiled" (C++ over Pinocchio) or
            "numpy"; default :data:`forcesense._core.BACKEND` (compiled when it was built).
            Both agree to ≤ 1e-12 N·m.

    **Speed.** With the compiled core, a steady stream (the period learnt, no pending clock
    jump, no velocity filter or standstill friction state) takes a fast path: the checks of
    :meth:`update` and the whole step in one compiled call; any sample it cannot judge (a
    malformed, implausible or out-of-range one, a stamp out of order) goes the Python path,
    which decides and explains, so results and errors are the same either way. :meth:`run`
    computes the dynamics of all samples in parallel (``threads``) and then the recurrence.

    Raises:
        InputError: a non-positive gain or cutoff. ShapeError: a gain of the wrong length.
    """

    def __init__(
        self,
        robot: RobotModel,
        inputs: JointTorqueInput | None = None,
        *,
        gain: ArrayLike = 50.0,
        velocity_cutoff: float | None = None,
        velocity_noise: ArrayLike | None = None,
        period: float | None = None,
        gap_factor: float = 1.5,
        max_gap: float | None = None,
        backend: str | None = None,
    ) -> None:
        super().__init__(robot, inputs, period=period, gap_factor=gap_factor, max_gap=max_gap)
        nv = self.nv
        k = as_float_array(gain, "gain", ndim=(0, 1))
        if k.ndim == 1 and k.shape != (nv,):
            raise ShapeError(f"gain needs 1 or {nv} values [1/s], got {k.shape}", field="gain")
        if np.any(k <= 0):
            raise InputError("gain K_O must be positive [1/s] (k = 1/time constant)", field="gain")
        self.gain: FloatArray = np.broadcast_to(k, (nv,)).copy()
        self.gain.setflags(write=False)
        self._vf = None if velocity_cutoff is None else LowPass(velocity_cutoff, nv)
        self.velocity_cutoff = None if self._vf is None else self._vf.cutoff
        self.velocity_noise = per_joint_noise(velocity_noise, "velocity_noise", nv, "rad/s")
        lag = 0.0 if self._vf is None else self._vf.delay
        self.settle_time = 3.0 / float(self.gain.min()) + lag
        self._gmodel = self.inputs.gravity_model
        self._core = observer_core(robot.model, self._gmodel, self.gain, backend)
        self.backend = "numpy" if type(self._core).__name__ == "NumpyObserver" else "compiled"
        law = self.inputs.drive_law()
        if law is not None and self._fstate is None:
            self._core.set_drive(law[0], law[1], law[2], float(law[3][0]), law[4], law[5])
            if self._core.drive:  # every path computes the torques alike
                self._law = self._core.torque
        self._sig_tau = self.inputs.signal == "tau"
        self._fast_std: FloatArray | None = None
        self._fast_vn = self.velocity_noise is not None
        self._arm_next = False
        self.last_run_batched = False  # the last run() took the batch path after its head
        self._reset_state()

    def _reset_state(self) -> None:
        self._core.reset()
        self._r: FloatArray = np.zeros(self.nv)
        self._arm_next = False
        self._reset_std()
        if self._vf is not None:
            self._vf.reset()

    def _advance(
        self, h: float, q: FloatArray, dq: FloatArray, raw: FloatArray
    ) -> tuple[FloatArray, FloatArray | None] | None:
        vf = self._vf
        v = dq if vf is None else vf.propose(dq, h)
        tau = self._torque(raw, v)  # may refuse the sample: no state changed before this
        r = self._core.advance(h, q, v, tau)  # r_k (module docstring); None: not finite
        if r is None:  # nothing kept (validated inputs should never get here)
            return None
        if vf is not None:
            vf.accept(v)
        self._r = r
        return r, self._noise_std(q, h)

    def _noise_factors(self, h: float) -> tuple[FloatArray, FloatArray]:
        return momentum_noise_factors(self.gain, h, self.velocity_cutoff)

    # ------------------------------------------------------------------ the fast paths
    # The compiled core takes a steady sample whole (checks, torque, step, estimate) and keeps
    # the clock and r itself while armed; the Python path syncs from it before it runs, and
    # arms it again (lazily, at the next sample) after a sample it took itself.
    @property
    def r(self) -> FloatArray:
        """The current estimate τ_ext (nv,) [N·m] (zeros before the second sample)."""
        core = self._core
        return core.last_r if core.steps else self._r

    @r.setter
    def r(self, value: FloatArray) -> None:
        self._r = value

    def update(self, sample: JointSample) -> ExternalTorqueEstimate:  # noqa: D102
        core = self._core
        if core.armed or (self._arm_next and self._arm()):
            est = core.update(sample)
            if est is not None:
                return est  # type: ignore[no-any-return]
        return super().update(sample)

    update.__doc__ = ExternalTorqueEstimator.update.__doc__

    def step(  # noqa: D102
        self, t: float, q: ArrayLike, dq: ArrayLike, signal: ArrayLike
    ) -> tuple[FloatArray, FloatArray | None, bool, bool]:
        core = self._core
        if core.armed or (self._arm_next and self._arm()):
            out = core.fast(t, q, dq, signal)
            if out is not None:
                return out  # type: ignore[no-any-return]
        return super().step(t, q, dq, signal)

    step.__doc__ = ExternalTorqueEstimator.step.__doc__

    def _step(
        self, t: float, q: FloatArray, dq: FloatArray, raw: FloatArray
    ) -> tuple[FloatArray, FloatArray | None, bool, bool]:
        self._sync()
        out = super()._step(t, q, dq, raw)
        self._arm_next = self.backend == "compiled"
        return out

    def _sync(self) -> None:
        """Take the clock and state over from the fast path, and disarm it."""
        core = self._core
        n = core.steps
        if n:
            self._t_prev = core.t_prev
            self._r = core.last_r
            self._last = (self._r, self._fast_std)
            if self._fast_vn:
                self._std_count -= n
        if core.armed:
            core.disarm()

    def _arm(self) -> bool:
        """Arm the compiled fast path when the stream is steady; True when it is armed."""
        self._arm_next = False
        core = self._core
        refresh = -1
        ok = not self._learning and not self._pending and self._fstate is None
        ok = ok and self._vf is None and self._t_prev != -math.inf
        if ok and (self.inputs.noise_std is not None or self._fast_vn):
            h_nom = self.nominal_period
            ok = (h_nom is not None and self._std is not None
                  and abs(h_nom - self._std_h) <= 1e-6 * h_nom)  # fmt: skip
            if self._fast_vn:
                refresh = self._std_count - 1
        if not ok:
            return False
        inputs = self.inputs
        self._fast_std = self._last[1]
        # what the fast samples report (the previous sample's flags were read by now)
        self.last_out_of_range = self.last_restarted = self.last_held = False
        core.arm(self._t_prev, self._jump_at, inputs.q_bound, inputs.dq_bound,
                 MAX_SIGNAL, inputs.inv_limit, refresh, self._gap_limit, self._t_valid,
                 self._fast_std, ExternalTorqueEstimate, self._sig_tau)  # fmt: skip
        return True

    # ------------------------------------------------------------------ the batch path
    def run(self, recording: Recording, *, threads: int | None = None) -> ExternalTorqueSeries:
        """Reset, then estimate every sample of ``recording``: the same numbers as :meth:`update`.

        The first samples (until the period is learnt) go through the per-sample step; the
        rest, when the stream is steady (no clock jump, every torque within its limit), in one
        batch: the velocity filter and the standstill friction model with their per-sample
        rules, the dynamics of all samples in parallel, then the observer's recurrence with the
        per-sample rule for the interval. Anything else goes per sample. Columns are matched
        to the robot's joints by name.

        Args:
            recording: the samples.
            threads: cores for the dynamics (default: all this process may use).

        Raises:
            InputError: the recording lacks the signal the inputs use (tau or current), or
                what :meth:`update` raises.
        """
        rec, raw = self._replay_inputs(recording)
        n = len(rec)
        self.last_run_batched = False
        head = min(n, N_PERIOD + 2)
        out, stds, flags = self._replay(rec.t[:head], rec.q[:head], rec.dq[:head], raw[:head])
        tail = None
        if head < n:
            tail = self._batch(rec.t[head:], rec.q[head:], rec.dq[head:], raw[head:], threads)
            if tail is None:  # per sample from here
                more = self._replay(rec.t[head:], rec.q[head:], rec.dq[head:], raw[head:])
                out, stds, flags = out + more[0], stds + more[1], flags + more[2]
        if tail is None:
            return self._series(rec, out, stds, flags)
        self.last_run_batched = True  # (no clock jump, no restart, no held sample)
        R, S, F = tail
        nv = self.nv
        std = None
        if S is not None or any(x is not None for x in stds):
            fill = np.full(nv, np.nan)
            head_std = np.array([fill if x is None else x for x in stds]).reshape(head, nv)
            std = np.vstack([head_std, np.broadcast_to(fill, R.shape) if S is None else S])
        est = np.vstack([np.asarray(out, dtype=float).reshape(head, nv), R])
        return self._series(rec, est, std, np.vstack([np.asarray(flags, bool).reshape(head, 3), F]))

    def _batch(
        self, t: FloatArray, Q: FloatArray, DQ: FloatArray, RAW: FloatArray, threads: int | None
    ) -> tuple[FloatArray, FloatArray | None, np.ndarray] | None:
        """The steady rest of a replay in one batch, or None (nothing changed) to go per sample."""
        fstate, vf = self._fstate, self._vf
        if self._learning or self._pending:
            return None
        h = np.diff(t, prepend=self._t_prev)
        if not (np.all(h > 0.0) and np.all(h <= self._jump_at)):
            return None
        inputs, V, vf_state, f_state = self.inputs, DQ, (), ()
        if vf is not None:  # the velocity filter, its per-sample rule over the batch
            got = vf.propose_many(DQ, h)
            if got is None:
                return None
            V, vf_state = got
        if fstate is not None:  # StandstillFriction.propose, over all samples
            tau, f_std, f_state = fstate.propose_many(RAW, Q, V)
        else:
            tau = RAW if inputs.drive is None else self._law(RAW, V)
        x = tau * inputs.inv_limit
        if not np.all(np.einsum("ij,ij->i", x, x) < 1.0):  # out of range: the per-sample rules
            return None
        nthreads = default_threads() if threads is None else max(1, int(threads))
        R = self._core.run(self._t_prev, np.ascontiguousarray(t), np.ascontiguousarray(Q),
                           np.ascontiguousarray(V), np.ascontiguousarray(tau),
                           nthreads)  # fmt: skip
        if R is None:
            return None
        if vf is not None:
            vf.accept_many(vf_state)
        S = self._batch_std(Q)
        if fstate is not None:  # the friction's std, low-passed like the estimate (_noise_std)
            fstate.accept_many(f_state)
            start = f_std[0] if self._fstd is None else self._fstd
            f = lowpass_series(h, self.settle_time / 3.0, f_std, start)
            self._fstd = f[-1].copy()
            S = f if S is None else np.sqrt(S * S + f * f)
        F = np.zeros((len(t), 3), dtype=bool)
        F[:, 0] = h > self._gap_limit
        F[:, 1] = t >= self._t_valid
        self._t_prev = float(t[-1])
        self._r = R[-1].copy()
        self._last = (self._r, None if S is None else S[-1].copy())
        self.last_out_of_range = self.last_restarted = self.last_held = False
        self._arm_next = self.backend == "compiled"
        return R, S, F

    def _batch_std(self, Q: FloatArray) -> FloatArray | None:
        """The std of each batch sample: what the per-sample rule reports (its refreshes)."""
        n, nv = len(Q), self.nv
        if self.inputs.noise_std is None and self.velocity_noise is None:
            model = self.inputs.model_std
            return None if model is None else np.broadcast_to(model, (n, nv)).copy()
        h_nom = self.nominal_period
        if h_nom is None or h_nom <= 0.0:
            return None
        out = np.empty((n, nv))
        std, std_h, count, vn = self._std, self._std_h, self._std_count, self._fast_vn
        k = 0
        while k < n:  # the per-sample rule, jumping over the samples that change nothing
            count -= 1
            if std is None or (vn and count <= 0) or abs(h_nom - std_h) > 1e-6 * h_nom:
                std, std_h, count = self._noise_level(Q[k], h_nom), h_nom, STD_REFRESH
            span = min(n - k, count) if vn else n - k
            out[k : k + span] = std
            count -= span - 1
            k += span
        self._std, self._std_h, self._std_count = std, std_h, count
        return out

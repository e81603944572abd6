"""The base class of the model-based external joint torque estimators.

:class:`ExternalTorqueEstimator` serves the
:class:`~forcesense.sensorless.estimation.protocol.TorqueEstimator` protocol (what every
consumer takes) for the momentum observer and the inverse-dynamics residual. An estimator is
fed one :class:`~forcesense.sensorless.estimation.samples.JointSample` at a time
(:meth:`ExternalTorqueEstimator.update` returns an
:class:`~forcesense.sensorless.estimation.samples.ExternalTorqueEstimate`);
:meth:`~ExternalTorqueEstimator.step` is the same without the per-sample objects (for tight
loops), and :meth:`~ExternalTorqueEstimator.run` replays a whole
:class:`~forcesense.recording.Recording` through that same per-sample step, so batch and
streaming results are the same numbers, bit for bit (one implementation of the maths).

**Time.** Each step uses the TRUE interval h = t_k − t_{k−1} of the time stamps [s]. A time stamp
that is not a finite number (None, a string, an array, NaN) or does not increase (equal,
earlier) is refused with :class:`TimeStampError` and the state is kept. **Clock jumps.** An
interval beyond ``max_gap`` (default the larger of 1 s and 1000 nominal periods) is no gap but
a jump of the clock: the sample is held, not adopted (its estimate repeats the previous one
with ``valid=False, gap=True``); a stamp in the past is refused. If the stream comes back to
the old clock the held samples are discarded (one corrupt stamp changes nothing); if
``RESTART_SAMPLES`` (3) samples in a row continue the new clock (a real pause, a clock
restart), the estimator restarts from them and says so (``restarted=True``, ``valid=False``
while it settles again). The nominal period is ``period`` when given, else the median of the
first five intervals; an interval longer than ``gap_factor`` (1.5) × the nominal period is a
**gap**: the estimate after it has ``gap=True`` (samples were lost; the estimator still
integrates over the true h). Give ``period`` when the first intervals may already contain a gap.

**Validity.** ``valid`` is False while the estimator converges after its first sample
(``settle_time`` [s], set by each estimator) and for samples whose torque is out of range
(:class:`~forcesense.sensorless.estimation.inputs.JointTorqueInput`). An output that is not
finite (which validated inputs should never give) is reported as the previous estimate with
``valid=False`` and the state stays as it was before the sample.
"""

from __future__ import annotations

import math
import statistics
from abc import ABC, abstractmethod

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError
from forcesense.recording import Recording
from forcesense.robot.model import RobotModel
from forcesense.sensorless.estimation.clock import RESTART_SAMPLES
from forcesense.sensorless.estimation.inputs import JointTorqueInput, check_plausible_recording
from forcesense.sensorless.estimation.samples import (
    ExternalTorqueEstimate,
    ExternalTorqueSeries,
    JointSample,
    TimeStampError,
    checked_time,
)

__all__ = ["RESTART_SAMPLES", "ExternalTorqueEstimator", "TimeStampError", "checked_time"]

N_PERIOD = 5  # intervals whose median is the nominal period when none is given
STD_REFRESH = 32  # samples between updates of an M(q)-dependent std
MAX_GAP_PERIODS = 1000.0  # an interval beyond this many periods (and MIN_MAX_GAP) is a jump
MIN_MAX_GAP = 1.0  # [s]


class ExternalTorqueEstimator(ABC):
    """Base class: time keeping, gap detection, validity and the batch replay.

    Subclasses implement :meth:`_reset_state`, :meth:`_advance` (the maths of one sample) and
    :meth:`_noise_factors` (their noise gains, for :meth:`predicted_std` and ``std``).

    Args:
        robot: the nominal robot model.
        inputs: how samples become joint torques (default measured torques, no noise level).
        period: the nominal sample period [s], or None to take it from the first intervals.
        gap_factor: an interval longer than this × the period is a gap (> 1).
        max_gap: an interval longer than this [s] is a jump of the clock (module docstring);
            None: the larger of 1 s and 1000 nominal periods.

    Raises:
        InputError: ``inputs`` built for other joints, a gap factor ≤ 1, a max_gap ≤ 0.
    """

    settle_time: float = 0.0
    velocity_noise: FloatArray | None = None
    _t_prev: float
    _t_valid: float
    _gap_limit: float
    _learning: bool
    _jump_at: float
    _pending: list[tuple[float, FloatArray, FloatArray, FloatArray]]
    _last: tuple[FloatArray, FloatArray | None]
    _fstd: FloatArray | None
    _std: FloatArray | None

    def __init__(
        self,
        robot: RobotModel,
        inputs: JointTorqueInput | None = None,
        *,
        period: float | None = None,
        gap_factor: float = 1.5,
        max_gap: float | None = None,
    ) -> None:
        self.robot = robot
        self.inputs = inputs if inputs is not None else JointTorqueInput(robot)
        if self.inputs.joint_names != robot.joint_names:
            raise InputError(
                f"inputs were built for joints {self.inputs.joint_names}, the robot has "
                f"{robot.joint_names}; build JointTorqueInput with the same robot",
                field="inputs",
            )
        self.nv = robot.nv
        self.joint_names = robot.joint_names
        self.period = None if period is None else positive(period, "period", unit="s")
        if not gap_factor > 1.0:
            raise InputError(f"gap_factor must be > 1, got {gap_factor!r}", field="gap_factor")
        self.gap_factor = float(gap_factor)
        self.max_gap = None if max_gap is None else positive(max_gap, "max_gap", unit="s")
        self.last_out_of_range = False
        self.last_restarted = False  # the last estimate came from a restart after a clock jump
        self.last_held = False  # the last sample was not adopted (a clock jump, a NaN output)
        self._std_data = robot.model.createData()
        self._tiny = np.full(robot.nv, 1e-300)
        self._fstate = self.inputs.friction_state()  # None unless friction="band"/"stick"
        self._law = self.inputs.torque  # the drive's law (a compiled core may bind its own)
        self._factors: tuple[FloatArray | float, FloatArray | float] = (0.0, 0.0)
        self._factors_h = -1.0
        self._reset_clock()
        self._reset_std()

    # ----------------------------------------------------------------------------- hooks
    @abstractmethod
    def _reset_state(self) -> None:
        """Forget the estimator's state (filters, integrals)."""

    @abstractmethod
    def _advance(
        self, h: float, q: FloatArray, dq: FloatArray, raw: FloatArray
    ) -> tuple[FloatArray, FloatArray | None] | None:
        """Advance by one sample; return (τ_ext, std), arrays the estimator will not modify.

        ``h`` is the interval since the previous sample [s], 0.0 for the first sample. Calls
        :meth:`_torque` to turn ``raw`` into τ (which records the range check). Returns None,
        with its state unchanged, when the new state or output would not be finite (check
        with :meth:`_finite`).
        """

    def _finite(self, a: FloatArray, b: FloatArray) -> bool:
        """True when every value of the (nv,) arrays ``a`` and ``b`` is finite.

        A dot product with 1e-300s: NaN and Inf propagate, no finite value overflows (no
        warning), about 0.3 µs.
        """
        return math.isfinite(a.dot(self._tiny) + b.dot(self._tiny))

    @abstractmethod
    def _noise_factors(self, h: float) -> tuple[FloatArray | float, FloatArray | float]:
        """(a_tau, a_vel) at period h: std = √((a_tau·σ_τ)² + a_vel²·(M∘M)·σ_v²)."""

    def predicted_std(self, q: ArrayLike, period: float | None = None) -> FloatArray:
        """Std of τ_ext from white torque (current) and velocity noise at ``q`` (nv,) [N·m].

        std_i = √((a_tau,i·σ_τ,i)² + a_vel,i²·Σ_j M_ij(q)²·σ_v,j²), with the estimator's noise
        gains at the period (see its module docstring); zeros where no noise level was given.

        Args:
            q: configuration [rad] (M(q) weighs the velocity noise).
            period: sample period [s] (default the nominal one).

        Raises:
            InputError: no period known yet and none given. ShapeError: q of the wrong size.
        """
        h = period if period is not None else self.nominal_period
        if h is None:
            raise InputError("give period: none was set and no samples were seen", field="period")
        qq = as_float_array(q, "q", shape=(self.nv,))
        return self._predicted_std(qq, positive(h, "period", unit="s"))

    def _predicted_std(self, q: FloatArray, h: float) -> FloatArray:
        if h != self._factors_h:
            self._factors, self._factors_h = self._noise_factors(h), h
        a_tau, a_vel = self._factors
        var = np.zeros(self.nv)
        if self.inputs.noise_std is not None:
            var += (a_tau * self.inputs.noise_std) ** 2
        if self.velocity_noise is not None:
            M = pin.crba(self.robot.model, self._std_data, q)
            M = np.triu(M) + np.triu(M, 1).T
            var += np.square(a_vel) * ((M * M) @ np.square(self.velocity_noise))
        return np.sqrt(var)

    # ----------------------------------------------------------------------------- interface
    def reset(self) -> None:
        """Start afresh: the next sample is treated as the first one."""
        self._reset_clock()
        self._reset_state()
        if self._fstate is not None:
            self._fstate.reset()

    @property
    def nominal_period(self) -> float | None:
        """The period [s] gaps are judged against (None before the second sample)."""
        return self.period if self.period is not None else self._nominal

    def update(self, sample: JointSample) -> ExternalTorqueEstimate:
        """Take one sample and return the estimate at its time.

        Raises:
            TimeStampError: t not a finite number, or before the previous sample's (a stamp in
                the past; the estimator restarts once the new clock persists).
            ShapeError, NonFiniteError, InputError: a malformed sample (state unchanged).
            TorqueRangeError: a torque beyond the limit with ``out_of_range="raise"``.
        """
        t = checked_time(sample.t)
        q, dq, raw = self.inputs.arrays(sample)
        tau_ext, std, gap, valid = self._step(t, q, dq, raw)
        return ExternalTorqueEstimate(t, tau_ext, std, gap, valid,
                                      restarted=self.last_restarted)  # fmt: skip

    def step(
        self, t: float, q: ArrayLike, dq: ArrayLike, signal: ArrayLike
    ) -> tuple[FloatArray, FloatArray | None, bool, bool]:
        """:meth:`update` without the sample and estimate objects, for tight loops.

        Args:
            t: time stamp [s].
            q: (nv,) joint positions [rad].
            dq: (nv,) joint velocities [rad/s].
            signal: (nv,) measured joint torques [N·m], or motor currents [A] when the inputs
                use a drive model.

        Returns:
            (tau_ext, std, gap, valid) as in :class:`ExternalTorqueEstimate`; the arrays are
            not modified later by the estimator.

        Raises:
            What :meth:`update` raises.
        """
        t = checked_time(t)
        return self._step(t, *self.inputs.checked(t, q, dq, signal))

    def run(self, recording: Recording) -> ExternalTorqueSeries:
        """Reset, then feed every sample of ``recording`` through the step of :meth:`update`.

        The same per-sample code runs as for :meth:`update` (a recording is already checked
        for shapes, NaN and time order, so the per-sample objects are not built). Columns are
        matched to the robot's joints by name.

        Raises:
            InputError: the recording lacks the signal the inputs use (tau or current), or
                what :meth:`update` raises.
        """
        rec, raw = self._replay_inputs(recording)
        out, stds, flags = self._replay(rec.t, rec.q, rec.dq, raw)
        return self._series(rec, out, stds, flags)

    def _replay_inputs(self, recording: Recording) -> tuple[Recording, FloatArray]:
        """The recording in the robot's joint order and its signal, checked; the state reset."""
        rec = recording
        if rec.joint_names != self.joint_names:
            rec = rec.reordered(self.joint_names)
        check_plausible_recording(self.robot, rec.q, rec.dq, rec.t)  # before any state moves
        self.reset()
        raw = rec.tau if self.inputs.signal == "tau" else rec.current
        if raw is None:
            self.inputs.check(float(rec.t[0]), rec.q[0], rec.dq[0], None)  # the clear message
        return rec, raw  # type: ignore[return-value]

    def _replay(
        self, t: FloatArray, Q: FloatArray, DQ: FloatArray, RAW: FloatArray
    ) -> tuple[list[FloatArray], list[FloatArray | None], list[tuple[bool, bool, bool]]]:
        """Per-sample steps over arrays: the estimates, their stds and (gap, valid, range)."""
        out: list[FloatArray] = []
        stds: list[FloatArray | None] = []
        flags: list[tuple[bool, bool, bool]] = []
        step = self._step
        for tk, qk, dqk, rk in zip(t.tolist(), Q, DQ, RAW, strict=True):
            tau_k, sk, gap, valid = step(tk, qk, dqk, rk)
            out.append(tau_k)
            stds.append(sk)
            flags.append((gap, valid, self.last_out_of_range))
        return out, stds, flags

    def _series(
        self,
        rec: Recording,
        out: list[FloatArray] | FloatArray,
        stds: list[FloatArray | None] | FloatArray | None,
        flags: list[tuple[bool, bool, bool]] | np.ndarray,
    ) -> ExternalTorqueSeries:
        """The series of a replay from its per-sample lists (or already stacked arrays)."""
        n, nv = len(rec), self.nv
        std = stds if isinstance(stds, np.ndarray) or stds is None else None
        if isinstance(stds, list) and any(x is not None for x in stds):
            fill = np.full(nv, np.nan)
            std = np.array([fill if x is None else x for x in stds])
        f = np.asarray(flags, dtype=bool).reshape(n, 3)
        return ExternalTorqueSeries(rec.t.copy(), np.asarray(out, dtype=float).reshape(n, nv),
                                    std, f[:, 0].copy(), f[:, 1].copy(), f[:, 2].copy(),
                                    self.joint_names)  # fmt: skip

    def _step(
        self, t: float, q: FloatArray, dq: FloatArray, raw: FloatArray
    ) -> tuple[FloatArray, FloatArray | None, bool, bool]:
        """One checked sample → (τ_ext, std, gap, valid); the state changes only on success."""
        self._t_next = t
        h = t - self._t_prev
        self.last_restarted = self.last_held = False
        if not 0.0 < h <= self._jump_at:  # first sample, a stamp in the past, a clock jump
            if self._t_prev != -math.inf:
                return self._jump(t, h, q, dq, raw)
            h = 0.0
        elif self._pending:  # the stream came back to the old clock: the held stamps were wrong
            self._pending = []
        gap = h > self._gap_limit
        self._q_now = q
        out = self._advance(h, q, dq, raw)
        if out is None:  # a non-finite output: not reported, and the state was not changed
            self.last_held = True
            return self._last[0], self._last[1], gap, False
        if self._fstate is not None:
            self._fstate.accept()
        tau_ext, std = self._last = out
        self._t_prev = t
        if self._learning:
            self._learn(t, h, gap)
        return tau_ext, std, gap, (t >= self._t_valid and not self.last_out_of_range)

    def _jump(
        self, t: float, h: float, q: FloatArray, dq: FloatArray, raw: FloatArray
    ) -> tuple[FloatArray, FloatArray | None, bool, bool]:
        """A stamp in the past or far ahead: hold it; restart once the new clock persists."""
        pend = self._pending
        if not (pend and 0.0 < t - pend[-1][0] <= self._jump_at):
            pend.clear()  # a new candidate clock
        pend.append((t, q.copy(), dq.copy(), raw.copy()))
        if len(pend) >= RESTART_SAMPLES:
            held = list(pend)
            self.reset()  # a clean start on the new clock, from the held samples
            for tk, qk, dqk, rk in held[:-1]:
                self._step(tk, qk, dqk, rk)
            tau_ext, std, _, valid = self._step(*held[-1])
            self.last_restarted = True
            return tau_ext, std, True, valid
        if h > 0.0:  # far ahead: held, the previous estimate repeated and marked invalid
            self.last_out_of_range, self.last_held = False, True
            return self._last[0], self._last[1], True, False
        raise TimeStampError(
            f"time stamp {t!r} s does not follow the previous sample's {self._t_prev!r} s; "
            "samples must come in strictly increasing time (sort them, drop duplicates); the "
            f"estimator kept its state and restarts if {RESTART_SAMPLES} samples in a row "
            "continue this new clock (or call reset() after a clock reset)",
            field="t",
        )

    # ----------------------------------------------------------------------------- helpers
    def _torque(self, raw: FloatArray, dq: FloatArray) -> FloatArray:
        """τ from the signal (see :class:`JointTorqueInput`), range-checked."""
        inputs, fstate = self.inputs, self._fstate
        if fstate is not None:
            tau = fstate.propose(raw, self._q_now, dq)
        else:
            tau = raw if inputs.drive is None else self._law(raw, dq)
        x = tau * inputs.inv_limit  # ‖τ/limit‖ < 1 ⇒ every |τ_j| < limit_j: the cheap test
        self.last_out_of_range = not (x.dot(x) < 1.0 or inputs.in_range(tau, self._t_next))
        return tau  # the friction state is committed by _step once the output is finite

    def _reset_std(self) -> None:
        self._fstd = None
        self._std = None
        self._std_h = -1.0
        self._std_count = 0

    def _noise_std(self, q: FloatArray, h: float) -> FloatArray | None:
        """The std to report: noise, friction and model std added in quadrature.

        The noise part is :meth:`predicted_std` at the nominal period, cached: recomputed when
        the period estimate changes and, with velocity noise (its weight M(q) moves with q),
        every ``STD_REFRESH`` samples. The friction part (``friction="band"``/``"stick"``) is
        low-passed (see ``friction_state``). None with neither a noise level nor a friction
        band. The model part (``model_std`` of the input) is constant and in the cached noise
        part.
        """
        noise = self._cached_noise_std(q, h)
        fstate = self._fstate
        if fstate is None:
            return noise
        # the friction error is slow: it reaches τ_ext through the estimator's own low-pass, so
        # its std does too (exact for an error constant over the filter's memory)
        if h > 0.0 and self._fstd is not None:
            a = math.exp(-h / max(self.settle_time / 3.0, h))
            self._fstd = a * self._fstd + (1.0 - a) * fstate.std
        else:
            self._fstd = fstate.std.copy()
        f = self._fstd
        return f.copy() if noise is None else np.sqrt(noise * noise + f * f)

    def _cached_noise_std(self, q: FloatArray, h: float) -> FloatArray | None:
        if self.inputs.noise_std is None and self.velocity_noise is None:
            return self.inputs.model_std
        h_nom = self.nominal_period or h
        if h_nom <= 0.0:
            return self._std
        self._std_count -= 1
        stale = self.velocity_noise is not None and self._std_count <= 0
        if self._std is None or stale or abs(h_nom - self._std_h) > 1e-6 * h_nom:
            self._std, self._std_h, self._std_count = (
                self._noise_level(q, h_nom),
                h_nom,
                STD_REFRESH,
            )
        return self._std

    def _noise_level(self, q: FloatArray, h_nom: float) -> FloatArray:
        """The noise std at q (read-only): predicted, the model's std added in quadrature."""
        std = self._predicted_std(q, h_nom)
        model = self.inputs.model_std
        if model is not None:
            std = np.sqrt(std * std + model * model)
        std.setflags(write=False)
        return std

    def _reset_clock(self) -> None:
        self._t_prev = -math.inf
        self._t0 = self._t_next = math.nan
        self._t_valid = math.inf
        self._intervals: list[float] = []
        self._nominal: float | None = None
        self._gap_limit = math.inf if self.period is None else self.gap_factor * self.period
        self._learning = True
        self._pending = []
        self._last = (np.zeros(self.robot.nv), None)
        self._jump_at = MIN_MAX_GAP if self.max_gap is None else self.max_gap
        if self.max_gap is None and self.period is not None:
            self._jump_at = max(MIN_MAX_GAP, MAX_GAP_PERIODS * self.period)

    def _learn(self, t: float, h: float, gap: bool) -> None:
        """Record the first time stamp and, without ``period``, the first intervals."""
        if h == 0.0:
            self._t0, self._t_valid = t, t + self.settle_time
        elif not gap:
            self._intervals.append(h)
            self._nominal = statistics.median(self._intervals)
            self._gap_limit = self.gap_factor * self._nominal
            if self.max_gap is None:
                self._jump_at = max(MIN_MAX_GAP, MAX_GAP_PERIODS * self._nominal)
        self._learning = self.period is None and len(self._intervals) < N_PERIOD

"""The sensorless chain in one object: τ_ext, the contact wrench and collisions, per sample.

:class:`ContactMonitor` joins an external-torque estimator (any
:class:`~forcesense.sensorless.estimation.protocol.TorqueEstimator`: the
:class:`~forcesense.sensorless.estimation.observer.MomentumObserver`, the residual, a learned
or hybrid estimator), an optional
:class:`~forcesense.sensorless.contact.wrench.ContactWrenchEstimator` (the wrench at a fixed link
point, typically the end effector) and an optional
:class:`~forcesense.sensorless.events.collision.CollisionDetector`. Each
:meth:`ContactMonitor.update` checks the sample once and runs the three in order on the same
arrays; the numbers are those of the three objects used one after the other (the test suite
checks this). For a model-based estimator
(:class:`~forcesense.sensorless.estimation.estimator.ExternalTorqueEstimator`) the sample is
checked once for all three; any other estimator gets the sample through its ``update``.
:meth:`ContactMonitor.run` replays a whole :class:`~forcesense.recording.Recording`: through
the same per-sample path for a model-based estimator, else through the estimator's ``run``
(its batch path, equal to its ``update`` loop) and then the wrench and the detector per sample.

With a :class:`~forcesense.sensorless.estimation.tare.SensorlessTare` (``tare=``), the estimate
is corrected for the model's slowly varying error before the wrench and the detector see it:
:meth:`ContactMonitor.tare` tares on the recent samples, an automatic tare happens at quiet
intervals while the detector (if any) reports no contact, and a tare on an interval (t0, t1) is
applied from the start by :meth:`ContactMonitor.run` (from t1 on, blended, in :meth:`update`).

The collision detector's hooks (``on_collision``, ``on_release``, ``identify``) run from inside
:meth:`ContactMonitor.update`, so a reaction (stop, retract, comply) happens in the same control
cycle as the detection.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from forcesense._core import default_threads, monitor_core
from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.recording import Recording
from forcesense.sensorless.contact.wrench import ContactWrenchEstimate, ContactWrenchEstimator
from forcesense.sensorless.estimation.estimator import ExternalTorqueEstimator, checked_time
from forcesense.sensorless.estimation.inputs import check_plausible_recording
from forcesense.sensorless.estimation.protocol import TorqueEstimator
from forcesense.sensorless.estimation.samples import (
    ExternalTorqueEstimate,
    ExternalTorqueSeries,
    JointSample,
    joint_state,
    real_values,
    samples_of,
)
from forcesense.sensorless.estimation.tare import SensorlessTare
from forcesense.sensorless.events.collision import CollisionDetector
from forcesense.sensorless.events.reports import CollisionEvent, CollisionState

__all__ = ["ContactMonitor", "MonitorLog", "MonitorState"]


@dataclass(frozen=True)
class MonitorState:
    """The monitor's output for one sample.

    Attributes:
        estimate: the external joint torques (with std, gap and validity).
        wrench: the contact wrench at the monitored point, or None without one.
        collision: the collision detector's state, or None without a detector.
    """

    estimate: ExternalTorqueEstimate
    wrench: ContactWrenchEstimate | None
    collision: CollisionState | None


@dataclass(frozen=True)
class MonitorLog:
    """:meth:`ContactMonitor.run` over a recording.

    Attributes:
        estimates: the external-torque series.
        wrench: (N, 6) [f; m] at the monitored point, world axes [N, N·m] (components outside
            the contact model are 0, those the joints cannot see NaN); None without a point.
        wrench_valid: (N,) the estimate was valid, or None.
        detected: (N,) a collision was active, or None without a detector.
        level: (N,) max_j |τ̂_j|/θ_j [-], or None.
        events: the collisions in their final form (empty without a detector).
    """

    estimates: ExternalTorqueSeries
    wrench: FloatArray | None
    wrench_valid: np.ndarray | None
    detected: np.ndarray | None
    level: FloatArray | None
    events: tuple[CollisionEvent, ...]


class ContactMonitor:
    """External torques, the contact wrench at a point and collision detection (module docstring).

    Args:
        estimator: the external joint torque estimator, any
            :class:`~forcesense.sensorless.estimation.protocol.TorqueEstimator`.
        contact: the wrench at a fixed link point, or None.
        detector: collision detection, or None.
        tare: the sensorless tare of τ̂_ext (manual, automatic or on an interval), or None.

    Raises:
        InputError: an estimator that does not serve the protocol; the parts were built for
            robots with other joints.
    """

    def __init__(
        self,
        estimator: TorqueEstimator,
        *,
        contact: ContactWrenchEstimator | None = None,
        detector: CollisionDetector | None = None,
        tare: SensorlessTare | None = None,
    ) -> None:
        if not isinstance(estimator, TorqueEstimator):
            raise InputError(
                f"{type(estimator).__name__} is not a TorqueEstimator (joint_names, nv, "
                "reset, update, run); pass a MomentumObserver, an InverseDynamicsResidual or "
                "a forcesense.learned.LearnedTorqueEstimator",
                field="estimator",
            )
        names = tuple(estimator.joint_names)
        for what, part in (("contact", contact), ("detector", detector), ("tare", tare)):
            if part is not None and part.robot.joint_names != names:
                raise InputError(
                    f"the {what} was built for joints {part.robot.joint_names}, the estimator "
                    f"for {names}; build every part from the same robot model",
                    field=what,
                )
        self.estimator, self.contact, self.detector = estimator, contact, detector
        self.tare_model = tare
        self._shape = (estimator.nv,)
        # the model-based estimators share their checked arrays (one check for all three parts)
        self._fast = estimator if isinstance(estimator, ExternalTorqueEstimator) else None
        self._state: MonitorState | None = None  # the last output (repeated for a held sample)
        # the compiled fused step: a compiled observer, detector and point force, no tare
        est = self._fast
        self._fusable = (
            tare is None and getattr(est, "backend", "") == "compiled"
            and (detector is None or detector._core is not None)
            and (contact is None or contact._batchable())
        )  # fmt: skip
        self._fused: Any = None
        self._fused_parts: tuple[Any, Any] = (None, None)
        self._fused_next = self._fusable

    def reset(self) -> None:
        """Forget the history of every part (a new recording)."""
        self._state = None
        self._unfuse()
        self.estimator.reset()
        if self.detector is not None:
            self.detector.reset()
        if self.tare_model is not None:
            self.tare_model.reset()

    def tare(self) -> None:
        """Tare τ̂_ext now on the recent samples (call it at rest, without contact).

        Raises:
            InputError: the monitor has no tare (pass ``tare=SensorlessTare(robot)``), or no
                valid sample yet.
        """
        if self.tare_model is None:
            raise InputError("this monitor has no tare: build it with "
                             "ContactMonitor(..., tare=SensorlessTare(robot))",
                             field="tare")  # fmt: skip
        self.tare_model.tare()

    def update(self, sample: JointSample) -> MonitorState:
        """Process one sample: estimate τ_ext, then the wrench, then detect.

        Raises:
            What the estimator's ``update`` raises (state unchanged on a bad sample; for a
            model-based estimator the sample is checked once here for all three parts);
            ShapeError/NonFiniteError: a malformed ``sample.ddq`` (or estimate); InputError:
            time not increasing (detector).
        """
        fused, contact = self._fused, self.contact
        steady = (
            fused is not None
            and fused.armed
            and (contact is None or contact._point_core is self._fused_parts[0])
        )  # (set_point)
        if steady or (self._fused_next and self._arm_fused()):
            out = self._fused.update(sample)
            if out is not None:
                return out if type(out) is MonitorState else self._finish(sample, *out)
        est = self._fast
        if est is None:
            return self._generic(sample)
        self._unfuse()
        t = checked_time(sample.t)
        q, dq, raw = est.inputs.arrays(sample)
        ddq = sample.ddq
        if ddq is not None and not (
            type(ddq) is np.ndarray and ddq.shape == self._shape and ddq.dtype == np.float64
            and float(np.abs(ddq).max()) <= 1e150  # NaN fails it; no overflow warning
        ):  # fmt: skip
            ddq = as_float_array(real_values(ddq, "sample.ddq"), "sample.ddq", shape=self._shape)
            if float(np.abs(ddq).max()) > 1e150:
                raise InputError(f"sample.ddq holds absurdly large values (t = {t!r} s)",
                                 field="sample.ddq")  # fmt: skip
        return self._step(t, q, dq, raw, ddq)

    def _unfuse(self) -> None:
        """Before a sample in Python: the fused step's last state taken over, the step disarmed."""
        fused = self._fused
        if fused is not None and fused.armed:
            if fused.steps:
                self._state = fused.last_state
            fused.disarm()
        self._fused_next = self._fusable

    def _arm_fused(self) -> bool:
        """Arm the fused compiled step when every part can take the next samples."""
        self._fused_next = False
        est, contact, det = self._fast, self.contact, self.detector
        est._sync()  # type: ignore[union-attr]
        if not est._arm():  # type: ignore[union-attr]
            return False
        floor2, weights, point = 0.0, np.zeros(0), None
        base: dict[str, Any] = {}
        if contact is not None:
            point = contact._batch_core()
            floor2, weights, base = contact._fused_constants(est._fast_std)  # type: ignore[union-attr]
        parts = (point, None if det is None else det._core)
        if self._fused is None or any(
            a is not b for a, b in zip(parts, self._fused_parts, strict=True)
        ):
            self._fused = monitor_core(est._core, parts[1], point, MonitorState,  # type: ignore[union-attr]
                                       ContactWrenchEstimate)  # fmt: skip
            self._fused_parts = parts
        self._fused.arm(floor2, weights, base)
        return True

    def _finish(self, sample: JointSample, e: ExternalTorqueEstimate,
                wrench: ContactWrenchEstimate | None) -> MonitorState:  # fmt: skip
        """A sample the fused step estimated but could not finish: the rest in Python."""
        self._unfuse()  # (q, q̇, q̈ were checked by the fused step)
        return self._downstream(e, e.t, sample.q, sample.dq, sample.ddq, e.tau_ext, e.std,
                                e.valid, wrench)  # fmt: skip

    def _generic(self, sample: JointSample) -> MonitorState:
        """:meth:`update` for an estimator other than a model-based one."""
        q, dq, ddq = joint_state(sample, self.estimator.nv)  # before the estimator's state moves
        return self._parts(self._tared(self.estimator.update(sample), q, dq), q, dq, ddq)

    def _tared(self, e: ExternalTorqueEstimate, q: FloatArray,
               dq: FloatArray) -> ExternalTorqueEstimate:  # fmt: skip
        """The estimate with the tare's offset taken off (itself without a tare)."""
        tm = self.tare_model
        if tm is None:
            return e
        tau = as_float_array(e.tau_ext, "estimate.tau_ext", shape=self._shape, finite=False)
        valid = bool(e.valid) and math.isfinite(tau.dot(tau))
        contact = self.detector is not None and self.detector._active is not None
        out = tm.correct(float(e.t), q, dq, tau, valid, contact) if valid else tau
        out.setflags(write=False)
        return ExternalTorqueEstimate(e.t, out, e.std, e.gap, e.valid)

    def _parts(self, e: ExternalTorqueEstimate, q: FloatArray, dq: FloatArray,
               ddq: FloatArray | None) -> MonitorState:  # fmt: skip
        """The wrench and the detector on an estimate from any estimator (checked here)."""
        valid = bool(e.valid)
        tau = as_float_array(e.tau_ext, "estimate.tau_ext", shape=self._shape, finite=False)
        if valid and not math.isfinite(tau.dot(tau)):  # a NaN "valid" estimate: not used
            valid = False
            e = replace(e, valid=False)
        if not valid:  # an estimate not to be used (e.g. NaN before a history is full)
            tau[~np.isfinite(tau)] = 0.0
        tau.setflags(write=False)
        std = None
        if e.std is not None:
            std = as_float_array(e.std, "estimate.std", shape=self._shape, finite=False)
            if not math.isfinite(std.dot(std)):
                std = None
        if getattr(e, "restarted", False):
            self._restart_parts()
        return self._downstream(e, float(e.t), q, dq, ddq, tau, std, valid)

    def _step(self, t: float, q: FloatArray, dq: FloatArray, raw: FloatArray,
              ddq: FloatArray | None) -> MonitorState:  # fmt: skip
        est = self._fast
        tau, std, gap, valid = est._step(t, q, dq, raw)  # type: ignore[union-attr]
        if est.last_held and self._state is not None:  # type: ignore[union-attr]
            # a clock jump held (or a non-finite output dropped): the parts do not see it
            prev = self._state
            return MonitorState(ExternalTorqueEstimate(t, tau, std, gap, False),
                                prev.wrench, prev.collision)  # fmt: skip
        if est.last_restarted:  # type: ignore[union-attr]
            self._restart_parts()
        tm = self.tare_model
        if tm is not None:
            contact = self.detector is not None and self.detector._active is not None
            tau = tm.correct(t, q, dq, tau, bool(valid), contact)
            tau.setflags(write=False)
        estimate = ExternalTorqueEstimate(t, tau, std, gap, valid, restarted=est.last_restarted)  # type: ignore[union-attr]
        return self._downstream(estimate, t, q, dq, ddq, tau, std, valid)

    def _restart_parts(self) -> None:
        """The estimator restarted on a new clock: the detector and the tare start afresh."""
        if self.detector is not None:
            self.detector.reset()
        if self.tare_model is not None:
            self.tare_model.reset()

    def _downstream(self, estimate: ExternalTorqueEstimate, t: float, q: FloatArray,
                    dq: FloatArray, ddq: FloatArray | None, tau: FloatArray,
                    std: FloatArray | None, valid: bool,
                    wrench: ContactWrenchEstimate | None = None) -> MonitorState:  # fmt: skip
        """The wrench (unless given), then the detector, on checked arrays (float64, finite τ)."""
        if wrench is None and self.contact is not None:
            noise, big = self.contact._noise_of(std)
            wrench = self.contact._solve_checked(q, tau, noise, big, t, valid)
        collision = None
        if self.detector is not None:
            collision = self.detector._step(t, q, dq, ddq, tau, valid)
        self._state = MonitorState(estimate, wrench, collision)
        return self._state

    def run(
        self, recording: Recording, *, progress: Callable[[int, int], None] | None = None
    ) -> MonitorLog:
        """Reset, then estimate, solve and detect over every sample of ``recording``.

        A model-based estimator goes through :meth:`update`'s per-sample path; any other
        estimator through its own ``run`` (the same numbers as its ``update`` loop), the
        wrench and the detector then per sample. ``progress(done, total)`` is called about
        every 1 % of the samples, and at the end.

        Raises:
            InputError: the recording lacks the estimator's signal; what :meth:`update` raises.
        """
        names = tuple(self.estimator.joint_names)
        rec = recording if recording.joint_names == names else recording.reordered(names)
        part = next((p for p in (self.contact, self.detector, self.tare_model) if p), None)
        robot = getattr(self.estimator, "robot", None) or getattr(part, "robot", None)
        if robot is not None and tuple(robot.joint_names) == names:
            check_plausible_recording(robot, rec.q, rec.dq, rec.t)  # degrees: refused up front
        est, tm = self._fast, self.tare_model
        if est is not None and (rec.tau if est.inputs.signal == "tau" else rec.current) is None:
            est.inputs.check(float(rec.t[0]), rec.q[0], rec.dq[0], None)
        self.reset()
        n, nv = len(rec), self.estimator.nv
        if est is not None and tm is None and hasattr(est, "last_run_batched"):
            log = self._run_batch(rec, est, progress)
            if log is not None:
                return log
            self.reset()
        series = None
        if est is None:
            if progress is not None:
                progress(0, n)
            series = self.estimator.run(rec)
            if len(series) != n or tuple(series.joint_names) != names:
                raise InputError(f"{type(self.estimator).__name__}.run gave {len(series)} "
                                 f"estimates of joints {series.joint_names} for {n} samples "
                                 f"of {names}", field="estimator")  # fmt: skip
        if tm is not None and tm.settings.interval is not None:  # offline: tared from the start
            raw = series
            if raw is None:  # the estimates up to the interval's end, then a fresh start
                stop = int(np.searchsorted(rec.t, tm.settings.interval[1], side="right"))
                raw = self.estimator.run(rec.slice(0, min(stop + 1, n)))  # one past t1
                self.estimator.reset()
            m = len(raw)
            tm.tare_interval(rec.t[:m], rec.q[:m], raw.tau_ext, raw.valid)
        tau_ext, std = np.zeros((n, nv)), np.full((n, nv), np.nan)
        flags = np.zeros((n, 3), dtype=bool)
        wrench = None if self.contact is None else np.full((n, 6), np.nan)
        w_ok = None if self.contact is None else np.zeros(n, dtype=bool)
        detected = None if self.detector is None else np.zeros(n, dtype=bool)
        level = None if self.detector is None else np.zeros(n)
        events: list[CollisionEvent] = []
        has_std = False
        every = max(n // 100, 1)
        for k, s in enumerate(samples_of(rec)):
            if progress is not None and k % every == 0:
                progress(k, n)
            before = None if self.detector is None else self.detector._last
            if est is not None:
                st = self.update(s)
                e = st.estimate
                tau_ext[k] = e.tau_ext
                if e.std is not None:
                    std[k], has_std = e.std, True
                flags[k] = e.gap, e.valid, est.last_out_of_range
            elif series is not None:  # the recording's arrays are checked: q, q̇, q̈ need no copies
                st = self._parts(self._tared(series.estimate(k), s.q, s.dq), s.q, s.dq, s.ddq)
                if tm is not None:
                    tau_ext[k] = st.estimate.tau_ext
            if st.wrench is not None and wrench is not None and w_ok is not None:
                wrench[k], w_ok[k] = st.wrench.vector, st.wrench.valid
            if st.collision is not None and detected is not None and level is not None:
                detected[k], level[k] = st.collision.detected, st.collision.level
                last = self.detector._last  # type: ignore[union-attr]
                if last is not before and last is not None:
                    events.append(last)
        if self.detector is not None and self.detector._active is not None:
            events.append(self.detector._final(None))
        if progress is not None:
            progress(n, n)
        if series is not None and tm is not None:  # the estimator's series, tared
            series = replace(series, tau_ext=tau_ext)
        if series is None:
            series = ExternalTorqueSeries(
                rec.t.copy(), tau_ext, std if has_std else None, flags[:, 0].copy(),
                flags[:, 1].copy(), flags[:, 2].copy(), names,
            )  # fmt: skip
        for arr in (wrench, w_ok, detected, level):
            if arr is not None:
                arr.setflags(write=False)
        return MonitorLog(series, wrench, w_ok, detected, level, tuple(events))

    def _run_batch(self, rec: Recording, est: ExternalTorqueEstimator,
                   progress: Callable[[int, int], None] | None) -> MonitorLog | None:  # fmt: skip
        """:meth:`run` through the batch paths: the estimator's, the wrench's, the detector's.

        The same numbers as the per-sample path (the tests check it); None when the estimator
        could not batch (a clock jump, a restart): :meth:`run` then goes per sample.
        """
        n = len(rec)
        if progress is not None:
            progress(0, n)
        series = est.run(rec)
        if not getattr(est, "last_run_batched", False):
            return None
        tau, valid = series.tau_ext, np.ascontiguousarray(series.valid, dtype=bool)
        std = series.std
        wrench = None if self.contact is None else np.full((n, 6), np.nan)
        w_ok = None if self.contact is None else np.zeros(n, dtype=bool)
        det = self.detector
        detected = None if det is None else np.zeros(n, dtype=bool)
        level = None if det is None else np.zeros(n)
        events: list[CollisionEvent] = []
        t, Q, DQ = rec.t, np.ascontiguousarray(rec.q), np.ascontiguousarray(rec.dq)
        DDQ = None if rec.ddq is None else np.ascontiguousarray(rec.ddq)
        every = max(n // 100, min(4096, n // 4), 1)  # (progress, and chunks worth a team)
        for c0 in range(0, n, every):  # the wrench and the detector in chunks
            c1 = min(n, c0 + every)
            if self.contact is not None and wrench is not None and w_ok is not None:
                part = None if std is None else std[c0:c1]
                wrench[c0:c1], w_ok[c0:c1] = self.contact.solve_many(
                    Q[c0:c1], tau[c0:c1], part, valid[c0:c1])  # fmt: skip
            if det is not None and detected is not None and level is not None:
                self._detect_chunk(det, t, Q, DQ, DDQ, tau, valid, c0, c1, detected, level,
                                   events)  # fmt: skip
            if progress is not None:
                progress(c1, n)
        if det is not None and det._active is not None:
            events.append(det._final(None))
        for arr in (wrench, w_ok, detected, level):
            if arr is not None:
                arr.setflags(write=False)
        return MonitorLog(series, wrench, w_ok, detected, level, tuple(events))

    @staticmethod
    def _detect_chunk(det: CollisionDetector, t: FloatArray, Q: FloatArray, DQ: FloatArray,
                      DDQ: FloatArray | None, tau: FloatArray, valid: np.ndarray, c0: int,
                      c1: int, detected: np.ndarray, level: FloatArray,
                      events: list[CollisionEvent]) -> None:  # fmt: skip
        """The detector over samples c0..c1−1: compiled while steady, else its Python step."""
        k, core, threads = c0, det._core, default_threads()
        while k < c1:
            if core is not None and det._active is None:  # steady samples, compiled
                k = core.run(t, Q, DQ, DDQ, tau, valid, level, k, c1, threads)
                if k >= c1:
                    break
            before = det._last
            st = det._step(float(t[k]), Q[k], DQ[k], None if DDQ is None else DDQ[k], tau[k],
                           bool(valid[k]))  # fmt: skip
            detected[k], level[k] = st.detected, st.level
            if det._last is not before and det._last is not None:
                events.append(det._last)
            k += 1

"""The sensorless chain in one object: τ_ext, the contact wrench and collisions, per sample.

:class:`ContactMonitor` joins an external-torque estimator (e.g. the
:class:`~forcesense.sensorless.estimation.observer.MomentumObserver`), an optional
:class:`~forcesense.sensorless.contact.wrench.ContactWrenchEstimator` (the wrench at a fixed link
point, typically the end effector) and an optional
:class:`~.collision.CollisionDetector`. Each :meth:`ContactMonitor.update`
checks the sample once and runs the three in order on the same arrays; the numbers are those of
the three objects used one after the other (the test suite checks this), without checking the
arrays three times. :meth:`ContactMonitor.run` replays a whole
:class:`~forcesense.recording.Recording` through the same per-sample path.

The collision detector's hooks (``on_collision``, ``on_release``, ``identify``) run from inside
:meth:`ContactMonitor.update`, so a reaction (stop, retract, comply) happens in the same control
cycle as the detection.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.recording import Recording
from forcesense.sensorless.contact.wrench import ContactWrenchEstimate, ContactWrenchEstimator
from forcesense.sensorless.estimation.estimator import ExternalTorqueEstimator, ExternalTorqueSeries
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate, JointSample, samples_of
from forcesense.sensorless.events.collision import CollisionDetector, CollisionEvent, CollisionState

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
        estimator: the external joint torque estimator (its inputs say torques or currents).
        contact: the wrench at a fixed link point, or None.
        detector: collision detection, or None.

    Raises:
        InputError: the parts were built for robots with other joints.
    """

    def __init__(
        self,
        estimator: ExternalTorqueEstimator,
        *,
        contact: ContactWrenchEstimator | None = None,
        detector: CollisionDetector | None = None,
    ) -> None:
        names = estimator.joint_names
        for what, part in (("contact", contact), ("detector", detector)):
            if part is not None and part.robot.joint_names != names:
                raise InputError(
                    f"the {what} was built for joints {part.robot.joint_names}, the estimator "
                    f"for {names}; build every part from the same robot model",
                    field=what,
                )
        self.estimator, self.contact, self.detector = estimator, contact, detector
        self._shape = (estimator.nv,)

    def reset(self) -> None:
        """Forget the history of every part (a new recording)."""
        self.estimator.reset()
        if self.detector is not None:
            self.detector.reset()

    def update(self, sample: JointSample) -> MonitorState:
        """Process one sample: estimate τ_ext, then the wrench, then detect.

        Raises:
            What the estimator's ``update`` raises (checked once here, state unchanged on a
            bad sample); ShapeError/NonFiniteError: a malformed ``sample.ddq``;
            InputError: time not increasing (detector).
        """
        t = float(sample.t)
        est = self.estimator
        q, dq, raw = est.inputs.arrays(sample)
        ddq = sample.ddq
        if ddq is not None and not (
            type(ddq) is np.ndarray and ddq.shape == self._shape and ddq.dtype == np.float64
            and math.isfinite(ddq.dot(ddq))
        ):  # fmt: skip
            ddq = as_float_array(ddq, "sample.ddq", shape=self._shape)
        return self._step(t, q, dq, raw, ddq)

    def _step(self, t: float, q: FloatArray, dq: FloatArray, raw: FloatArray,
              ddq: FloatArray | None) -> MonitorState:  # fmt: skip
        tau, std, gap, valid = self.estimator._step(t, q, dq, raw)
        estimate = ExternalTorqueEstimate(t, tau, std, gap, valid)
        wrench = None
        if self.contact is not None:
            noise, big = self.contact._noise_of(std)
            wrench = self.contact._solve_checked(q, tau, noise, big, t, valid)
        collision = None
        if self.detector is not None:
            collision = self.detector._step(t, q, dq, ddq, tau, valid)
        return MonitorState(estimate, wrench, collision)

    def run(
        self, recording: Recording, *, progress: Callable[[int, int], None] | None = None
    ) -> MonitorLog:
        """Reset, then :meth:`update` over every sample of ``recording`` (same code path).

        ``progress(done, total)`` is called about every 1 % of the samples, and at the end.

        Raises:
            InputError: the recording lacks the estimator's signal; what :meth:`update` raises.
        """
        rec = recording
        if rec.joint_names != self.estimator.joint_names:
            rec = rec.reordered(self.estimator.joint_names)
        if (rec.tau if self.estimator.inputs.signal == "tau" else rec.current) is None:
            self.estimator.inputs.check(float(rec.t[0]), rec.q[0], rec.dq[0], None)
        self.reset()
        n, nv = len(rec), self.estimator.nv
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
            st = self.update(s)
            e = st.estimate
            tau_ext[k] = e.tau_ext
            if e.std is not None:
                std[k], has_std = e.std, True
            flags[k] = e.gap, e.valid, self.estimator.last_out_of_range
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
        series = ExternalTorqueSeries(
            rec.t.copy(), tau_ext, std if has_std else None, flags[:, 0].copy(),
            flags[:, 1].copy(), flags[:, 2].copy(), self.estimator.joint_names,
        )  # fmt: skip
        for arr in (wrench, w_ok, detected, level):
            if arr is not None:
                arr.setflags(write=False)
        return MonitorLog(series, wrench, w_ok, detected, level, tuple(events))

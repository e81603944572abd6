"""The samples a sensorless estimator consumes and the estimates it returns.

A streaming estimator has ``update(sample) -> estimate``; the batch path runs the same object
over a whole :class:`~forcesense.recording.Recording` (:func:`samples_of`), so there is one
implementation of the maths. Conventions (``docs/conventions.md``): τ_ext is the joint torque
of the wrenches the environment applies to the robot, τ_ext = Σ J_cᵀ·W_c, in [N·m]; joint
columns follow the robot model's ``joint_names``.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from forcesense._validate import FloatArray
from forcesense.recording import Recording

__all__ = ["ExternalTorqueEstimate", "JointSample", "samples_of"]


@dataclass(frozen=True)
class JointSample:
    """One sample of a robot's joint signals.

    Attributes:
        t: time stamp [s].
        q: (nv,) joint positions [rad].
        dq: (nv,) joint velocities [rad/s].
        tau: (nv,) measured joint (link-side) torques [N·m], or None.
        current: (nv,) motor currents [A], or None (used with a drive model).
        ddq: (nv,) joint accelerations [rad/s²], or None (estimators that need it differentiate).
    """

    t: float
    q: FloatArray
    dq: FloatArray
    tau: FloatArray | None = None
    current: FloatArray | None = None
    ddq: FloatArray | None = None


@dataclass(frozen=True)
class ExternalTorqueEstimate:
    """An estimate of the external joint torques at one time.

    Attributes:
        t: time stamp [s].
        tau_ext: (nv,) estimated external joint torques [N·m].
        std: (nv,) standard uncertainty of each component [N·m] (noise-propagated), or None.
        gap: True when the sample followed a time gap larger than the expected period (the
            estimator integrated over the true dt and flags it).
        valid: False while the estimator is still converging or after invalid input.
    """

    t: float
    tau_ext: FloatArray
    std: FloatArray | None = None
    gap: bool = False
    valid: bool = True


def samples_of(rec: Recording) -> Iterator[JointSample]:
    """Yield the samples of a recording (signals that are absent are None)."""
    tau, cur, ddq = rec.tau, rec.current, rec.ddq
    for k in range(len(rec)):
        yield JointSample(
            float(rec.t[k]),
            rec.q[k],
            rec.dq[k],
            None if tau is None else tau[k],
            None if cur is None else cur[k],
            None if ddq is None else ddq[k],
        )

"""The one interface of an external joint torque estimator, which every consumer takes.

:class:`TorqueEstimator` is what the momentum observer and the inverse-dynamics residual
(:class:`~forcesense.sensorless.estimation.estimator.ExternalTorqueEstimator`), the learned and
the hybrid estimators (:class:`~forcesense.learned.torque.LearnedTorqueEstimator`) all serve,
and what :class:`~forcesense.sensorless.events.monitor.ContactMonitor`,
:func:`~forcesense.sensorless.replay.replay` and ``forcesense estimate`` take::

    estimate = estimator.update(sample)        # one JointSample → ExternalTorqueEstimate
    series = estimator.run(recording)          # a Recording → ExternalTorqueSeries

**Quantity and sign** (``docs/conventions.md``): τ_ext [N·m] is the joint torque of the wrenches
the environment applies to the robot, τ_ext = Σ_c J_cᵀ·W_c (J_c the contact Jacobian in world
axes at the contact point, W_c = [f; m] what the environment exerts on the link): a push on a
link gives τ_ext = J_cᵀ·(the push), the opposite of the torque the motors add to resist it.
Columns follow :attr:`TorqueEstimator.joint_names` (an estimator matches a recording's columns
by name). ``std`` [N·m] is the estimate's standard uncertainty per joint, or None.

**Contract.** :meth:`TorqueEstimator.run` resets the estimator and gives, for every sample of
the recording, what a loop of :meth:`TorqueEstimator.update` over the samples from a fresh
estimator gives (the same numbers, up to round-off for estimators whose batch path is
vectorized), so a consumer may use either. ``valid`` is False where the estimate should not be
used (an observer settling, a learned estimator whose feature history is not full yet), and
``ood`` True where a learned estimator's input lies outside its training data. A time stamp
that does not increase is refused (``TimeStampError``) and leaves the state as it was. The
state after :meth:`TorqueEstimator.run` is the estimator's own: call
:meth:`TorqueEstimator.reset` before streaming a new recording.

The protocol is structural (``typing.Protocol``, checkable at run time): any object with these
members serves it, ``isinstance(x, TorqueEstimator)`` says whether one does.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from forcesense.recording import Recording
from forcesense.sensorless.estimation.samples import (
    ExternalTorqueEstimate,
    ExternalTorqueSeries,
    JointSample,
)

__all__ = ["TorqueEstimator"]


@runtime_checkable
class TorqueEstimator(Protocol):
    """A streaming and batch estimator of the external joint torques τ_ext [N·m].

    Sign and frames as in the module docstring: τ_ext = Σ J_cᵀ·W_c, W_c what the environment
    applies to the robot; columns in :attr:`joint_names` order.
    """

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The nv joints of the estimate, in column order."""
        ...

    @property
    def nv(self) -> int:
        """Number of joints (columns of τ_ext)."""
        ...

    def reset(self) -> None:
        """Start afresh: the next sample is treated as the first one."""
        ...

    def update(self, sample: JointSample) -> ExternalTorqueEstimate:
        """Take one sample (strictly after the previous one); the estimate at its time.

        Raises:
            InputError: a sample it cannot use (missing signal, wrong shape, NaN, a time
                stamp that does not increase); its state is then unchanged.
        """
        ...

    def run(self, recording: Recording) -> ExternalTorqueSeries:
        """Reset, then estimate every sample of ``recording`` (as :meth:`update` would).

        Raises:
            InputError: a recording of other joints or without the signals it needs.
        """
        ...

"""The model-based estimate a hybrid estimator corrects: the momentum observer over recordings.

A hybrid learned estimator learns truth − model-based estimate (:mod:`.dataset`); this module
gives that model-based estimate for whole recordings (:func:`model_based_tau_ext`) and the
observer itself for use online (:func:`model_based_observer`, the ``base`` of a
:class:`~forcesense.learned.torque.LearnedTorqueEstimator`), from the measured joint
torques or from the motor currents through a drive model (then friction, which the drive's
current includes and the rigid-body model lacks, is part of what the network learns).
Units: τ_ext [N·m].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray
from forcesense.errors import InputError
from forcesense.recording import Recording
from forcesense.robot.drive import DriveModel
from forcesense.robot.model import RobotModel
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver

__all__ = ["model_based_observer", "model_based_tau_ext"]


def model_based_observer(
    robot: RobotModel, *, signal: str = "current", drive: DriveModel | None = None,
    gain: ArrayLike = 50.0,
) -> MomentumObserver:  # fmt: skip
    """The momentum observer whose τ̂_ext a hybrid estimator corrects (as in training).

    Pass it as ``base`` of a :class:`~forcesense.learned.torque.LearnedTorqueEstimator`; it
    is the observer :func:`model_based_tau_ext` runs.

    Args:
        robot: the nominal model.
        signal: ``"current"`` (through ``drive``) or ``"tau"`` (joint torque sensors).
        drive: the drive model for currents (an identified :class:`DriveModel`); default:
            the simulator's default drive (gain 1 N·m/A: current = motor torque) without
            friction.
        gain: the observer gain K_O [1/s].

    Raises:
        InputError: another signal.
    """
    if signal not in ("current", "tau"):
        raise InputError(f"signal must be 'current' or 'tau', got {signal!r}", field="signal")
    if signal == "current" and drive is None:
        nv = robot.nv
        drive = DriveModel(tuple(robot.joint_names), np.ones(nv), np.zeros(nv), np.zeros(nv))
    inputs = JointTorqueInput(robot, drive=drive if signal == "current" else None)
    return MomentumObserver(robot, inputs, gain=gain)


def model_based_tau_ext(
    robot: RobotModel, recordings: Sequence[Recording], *, signal: str = "current",
    drive: DriveModel | None = None, gain: ArrayLike = 50.0,
) -> list[FloatArray]:  # fmt: skip
    """The momentum observer's τ̂_ext (N, nv) [N·m] for each recording, in its joint order.

    Args:
        robot: the nominal model.
        recordings: recordings of that robot.
        signal: ``"current"`` or ``"tau"`` (:func:`model_based_observer`).
        drive: the drive model for currents, or None (the default drive).
        gain: the observer gain K_O [1/s].

    Raises:
        InputError: another signal; a recording without it.
    """
    obs = model_based_observer(robot, signal=signal, drive=drive, gain=gain)
    out = []
    for rec in recordings:
        tau = np.asarray(obs.run(rec).tau_ext, dtype=np.float64)
        if tuple(rec.joint_names) != tuple(robot.joint_names):
            order = [list(robot.joint_names).index(j) for j in rec.joint_names]
            tau = tau[:, order]
        out.append(tau)
    return out

"""Sensorless, model-based force estimation: external torques, contact wrenches, collisions.

One class per step (the modules hold the details and the lower-level functions)::

    from forcesense.robot import load_robot
    from forcesense.sensorless import (CollisionDetector, ContactMonitor, ContactWrenchEstimator,
                                       JointTorqueInput, MomentumObserver)

    robot = load_robot("panda")
    observer = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05), gain=50.0)
    monitor = ContactMonitor(observer, contact=ContactWrenchEstimator(
        robot, "panda_link8", [0.0, 0.0, 0.0], "force", torque_noise=0.05))
    state = monitor.update(sample)        # τ_ext, the flange force, collisions (with a detector)
"""

from forcesense.sensorless.collision import (
    CollisionDetector,
    CollisionEvent,
    CollisionThresholds,
    calibrate_thresholds,
)
from forcesense.sensorless.contact import (
    ContactWrenchEstimate,
    ContactWrenchEstimator,
    contact_jacobian,
    end_effector_wrench,
    estimate_contact_wrench,
)
from forcesense.sensorless.gestures import (
    ButtonPanel,
    StrokeClassifier,
    StrokeRecorder,
    VirtualButton,
)
from forcesense.sensorless.inputs import JointTorqueInput, KnownPayload
from forcesense.sensorless.intent import ContactClassifier
from forcesense.sensorless.localization import (
    ContactLocalization,
    ContactLocalizer,
    SurfaceSampling,
    localize_contact,
)
from forcesense.sensorless.monitor import ContactMonitor, MonitorLog, MonitorState
from forcesense.sensorless.observer import MomentumObserver
from forcesense.sensorless.residual import InverseDynamicsResidual
from forcesense.sensorless.samples import ExternalTorqueEstimate, JointSample, samples_of
from forcesense.sensorless.tracking import ContactTracker, TrackState

__all__ = [
    "ButtonPanel",
    "CollisionDetector",
    "CollisionEvent",
    "CollisionThresholds",
    "ContactClassifier",
    "ContactLocalization",
    "ContactLocalizer",
    "ContactMonitor",
    "ContactTracker",
    "ContactWrenchEstimate",
    "ContactWrenchEstimator",
    "ExternalTorqueEstimate",
    "InverseDynamicsResidual",
    "JointSample",
    "JointTorqueInput",
    "KnownPayload",
    "MomentumObserver",
    "MonitorLog",
    "MonitorState",
    "StrokeClassifier",
    "StrokeRecorder",
    "SurfaceSampling",
    "TrackState",
    "VirtualButton",
    "calibrate_thresholds",
    "contact_jacobian",
    "end_effector_wrench",
    "estimate_contact_wrench",
    "localize_contact",
    "samples_of",
]

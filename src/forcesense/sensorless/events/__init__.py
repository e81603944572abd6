"""Contact events: collision thresholds and detection with isolation, intent, one monitor.

Modules, each one concept: :mod:`.thresholds` (θ = c·φ), :mod:`.calibration` (θ from free
motion), :mod:`.reports` (what the detector reports), :mod:`.collision` (the detector),
:mod:`.intent` (intentional or accidental) and :mod:`.monitor` (τ_ext, the contact wrench and
collisions per sample, for any :class:`~forcesense.sensorless.estimation.TorqueEstimator`).
"""

from __future__ import annotations

from forcesense.sensorless.events.calibration import (
    calibrate_thresholds,
)
from forcesense.sensorless.events.collision import (
    CollisionDetector,
    step_detection_latency,
)
from forcesense.sensorless.events.intent import (
    LABELS,
    Classification,
    ContactClassifier,
)
from forcesense.sensorless.events.monitor import (
    ContactMonitor,
    MonitorLog,
    MonitorState,
)
from forcesense.sensorless.events.reports import (
    CollisionEvent,
    CollisionLog,
    CollisionState,
    Isolation,
)
from forcesense.sensorless.events.thresholds import (
    FEATURES,
    CollisionThresholds,
    ThresholdFeatures,
)

__all__ = [
    "Classification",
    "CollisionDetector",
    "CollisionEvent",
    "CollisionLog",
    "CollisionState",
    "CollisionThresholds",
    "ContactClassifier",
    "ContactMonitor",
    "FEATURES",
    "Isolation",
    "LABELS",
    "MonitorLog",
    "MonitorState",
    "ThresholdFeatures",
    "calibrate_thresholds",
    "step_detection_latency",
]

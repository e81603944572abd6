"""Contact events: collision detection and isolation, intent, one per-sample monitor."""

from __future__ import annotations

from forcesense.sensorless.events.collision import (
    FEATURES,
    CollisionDetector,
    CollisionEvent,
    CollisionLog,
    CollisionState,
    CollisionThresholds,
    Isolation,
    calibrate_thresholds,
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
    "calibrate_thresholds",
    "step_detection_latency",
]

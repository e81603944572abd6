"""ContactClassifier on synthetic residuals with the detector's states given directly."""

import numpy as np
import pytest

from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate
from forcesense.sensorless.events import CollisionState
from forcesense.sensorless.events.intent import ContactClassifier

DT, THETA = 1e-3, np.full(7, 1.0)


def classify(tau, onset, detected_at, released_at, seed=0):
    """Run the classifier over τ̂ (N, 7) with a detector that fired at ``detected_at`` [s]
    for a contact whose onset it put at ``onset`` [s]; return the first decision."""
    tau = tau + np.random.default_rng(seed).normal(0.0, 0.05, tau.shape)
    clf, first = ContactClassifier(), None
    for k, x in enumerate(tau):
        t = k * DT
        on = detected_at <= t < released_at
        ev = int(t >= detected_at)
        state = CollisionState(t, on, onset if ev else None, detected_at if ev else None,
                               None, (), 0.0, THETA, None, ev)  # fmt: skip
        c = clf.update(ExternalTorqueEstimate(t, x), state)
        if first is None and c.decided_at is not None:
            first = c
    return first


def test_a_slow_contact_detected_long_after_its_onset_is_intentional():
    # A push ramping up over 0.6 s crosses the threshold 0.25 s after it starts; the features
    # count from the onset (no step of its size at the detection: regression).
    t = np.arange(0.0, 3.0, DT)
    u = np.clip((t - 1.0) / 0.6, 0.0, 1.0)
    tau = np.zeros((len(t), 7))
    tau[:, 1] = 2.5 * (3 * u**2 - 2 * u**3)
    c = classify(tau, onset=1.0, detected_at=1.25, released_at=2.5)
    assert c is not None and c.label == "intentional", c
    assert c.onset == pytest.approx(1.0) and c.latency == pytest.approx(0.3, abs=2e-3)
    assert c.hf_ratio < 0.1


def test_an_impact_is_accidental_with_high_frequency_content():
    t = np.arange(0.0, 2.0, DT)
    pulse = np.where((t >= 1.0) & (t < 1.05), np.sin(np.pi * (t - 1.0) / 0.05), 0.0)
    a = np.exp(-50.0 * DT)  # through a K = 50 /s observer
    r = np.zeros_like(pulse)
    for k in range(1, len(t)):
        r[k] = a * r[k - 1] + (1 - a) * 6.0 * pulse[k]
    tau = np.zeros((len(t), 7))
    tau[:, 2] = r
    c = classify(tau, onset=1.005, detected_at=1.012, released_at=1.15)
    assert c is not None and c.label == "accidental", c
    assert c.latency < 0.1 and c.hf_ratio > 0.25

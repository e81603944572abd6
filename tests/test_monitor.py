"""ContactMonitor: the observer, the contact wrench and the detector joined give the numbers of
the three parts run one after the other, and the detected push's wrench matches the twin."""

from dataclasses import replace

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.robot import load_robot
from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.estimation.samples import samples_of
from forcesense.sensorless.events import CollisionDetector, CollisionThresholds
from forcesense.sensorless.events.monitor import ContactMonitor
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home

POINT = np.array([0.0, 0.0, 0.06])  # on panda_link7's axis, below the flange [m]
FORCE = np.array([8.0, -5.0, 3.0])  # world axes [N]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def recording(panda):
    push = ScriptedForce("panda_link7", POINT, FORCE, Push(1.0, 1.0, 0.1), contact_id="push")
    return simulate(panda, duration=2.5, reference=JointReference.hold(home(panda)),
                    sensors=SensorSuite(torque_noise=0.05), contacts=[push],
                    seed=3)  # fmt: skip


def parts(robot, events):
    obs = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05), gain=50.0)
    cwe = ContactWrenchEstimator(robot, "panda_link7", POINT, "force", torque_noise=0.05)
    thr = CollisionThresholds(robot.joint_names, base=1.0)
    det = CollisionDetector(robot, thr, on_collision=events.append)
    return obs, cwe, det


def test_same_numbers_as_the_parts_and_the_true_force(panda, recording):
    seen: list = []
    mon = ContactMonitor(*parts(panda, seen)[:1], contact=parts(panda, seen)[1],
                         detector=parts(panda, seen)[2])  # fmt: skip
    obs, cwe, det = parts(panda, [])
    log = mon.run(recording)
    for k, s in enumerate(samples_of(recording)):
        e = obs.update(s)
        w = cwe.update(s.q, e)
        c = det.update(e, s)
        # run() takes the batch paths (compiled sums): the same numbers to rounding
        np.testing.assert_allclose(log.estimates.tau_ext[k], e.tau_ext, rtol=0, atol=1e-12)
        np.testing.assert_allclose(log.wrench[k], w.vector, rtol=1e-12, atol=1e-13)
        assert log.detected[k] == c.detected
        assert log.level[k] == pytest.approx(c.level, rel=1e-12, abs=1e-15)
    assert len(seen) == 1 == len(log.events)  # the push, once
    ev = log.events[0]
    assert 1.0 <= ev.detected_at < 1.1 and ev.released_at is not None
    # mid-push the estimated force equals the applied one within a few noise levels
    mid = (recording.t > 1.4) & (recording.t < 1.8)
    err = log.wrench[mid, :3] - FORCE
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.5
    assert np.all(log.wrench[:, 3:] == 0.0)  # a point force: no moment about the point


def test_update_equals_run_and_bad_samples_change_nothing(panda, recording):
    obs, cwe, det = parts(panda, [])
    mon = ContactMonitor(obs, contact=cwe, detector=det)
    log = mon.run(recording)
    mon.reset()
    smp = list(samples_of(recording))
    states = []
    for k, s in enumerate(smp[:1500]):
        if k == 1200:  # a NaN sample, a short one, and ddq of the wrong size: refused
            bad = s.q.copy()
            bad[3] = np.nan
            with pytest.raises(NonFiniteError):
                mon.update(replace(s, q=bad))
            with pytest.raises(ShapeError):
                mon.update(replace(s, dq=s.dq[:6]))
            with pytest.raises(ShapeError):
                mon.update(replace(s, ddq=np.zeros(6)))
        states.append(mon.update(s))
    got = np.array([x.estimate.tau_ext for x in states])
    np.testing.assert_allclose(got, log.estimates.tau_ext[:1500], rtol=0, atol=1e-12)
    W = np.array([x.wrench.vector for x in states])
    np.testing.assert_allclose(W, log.wrench[:1500], rtol=1e-12, atol=1e-13)


def test_parts_of_other_robots_are_refused(panda):
    ur5 = load_robot("ur5", load_meshes=False)
    obs = MomentumObserver(panda)
    with pytest.raises(InputError, match="same robot"):
        ContactMonitor(obs, detector=CollisionDetector(ur5, CollisionThresholds(
            ur5.joint_names, base=1.0)))  # fmt: skip
    mon = ContactMonitor(obs)  # the estimator alone works too
    rec = simulate(panda, duration=0.1, reference=JointReference.hold(home(panda)), seed=0)
    log = mon.run(rec)
    assert log.wrench is None and log.detected is None and log.events == ()


class Wrapped:
    """A TorqueEstimator that is not a model-based one (the monitor's generic path)."""

    def __init__(self, inner):
        self.inner = inner
        self.joint_names, self.nv = inner.joint_names, inner.nv

    def reset(self):
        self.inner.reset()

    def update(self, sample):
        return self.inner.update(sample)

    def run(self, recording):
        return self.inner.run(recording)


def test_the_tare_on_the_generic_path_equals_the_fast_one(panda):
    """A held pose with mismatch, then the push: the automatic tare acts the same for any
    estimator (the generic path corrects the estimator's series) and removes the model error."""
    from forcesense.sensorless.estimation.tare import SensorlessTare, TareSettings
    from forcesense.sim import ModelMismatch

    push = ScriptedForce("panda_link7", POINT, FORCE, Push(1.2, 0.6, 0.1))
    rec = simulate(panda, duration=1.9, reference=JointReference.hold(home(panda)),
                   sensors=SensorSuite(torque_noise=0.05), contacts=[push],
                   mismatch=ModelMismatch.random(panda, seed=2), seed=2)  # fmt: skip
    logs = []
    for wrap in (False, True):
        obs, cwe, det = parts(panda, [])
        est = Wrapped(obs) if wrap else obs
        tare = SensorlessTare(panda, TareSettings(auto=True))
        mon = ContactMonitor(est, contact=cwe, detector=det, tare=tare)
        logs.append(mon.run(rec))
        assert tare.tare_times and max(tare.tare_times) < 1.2
    np.testing.assert_allclose(logs[1].wrench, logs[0].wrench, atol=1e-9)
    np.testing.assert_allclose(logs[1].estimates.tau_ext, logs[0].estimates.tau_ext, atol=1e-9)
    assert len(logs[0].events) == 1  # the push, detected on the tared estimate
    hold = (rec.t > 1.4) & (rec.t < 1.65)
    err = logs[0].wrench[hold, :3] - FORCE
    assert np.sqrt(np.mean(np.sum(err**2, axis=1))) < 0.3

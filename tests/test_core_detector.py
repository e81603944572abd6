"""The collision detector's compiled steady step against its Python implementation.

The Python step (``backend="numpy"``) is the reference: on a twin recording with pushes and
taps during motion and at rest, with the model terms of the thresholds on and off, the
standstill channel on and off, q̈ given and differenced, the compiled detector must give the
same detections, the same events (onset, detection, release, isolation) and per-sample levels
and thresholds equal to 1e-12 relative (the regressor's sums may round differently).
"""

import numpy as np
import pytest

import forcesense._core as core
from forcesense.robot import load_robot
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.estimation.samples import samples_of
from forcesense.sensorless.events import CollisionDetector, CollisionThresholds

pytest.importorskip("mujoco")
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce, Tap

if core.BACKEND != "compiled":
    pytest.skip("the compiled core is not built here", allow_module_level=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda", load_meshes=False)


@pytest.fixture(scope="module")
def recording(robot):
    """4 s: motion with two pushes and a tap, then a hold with a push (the standstill channel)."""
    contacts = [
        ScriptedForce("panda_link7", (0.0, 0.0, 0.05), (15.0, 0.0, 0.0), Push(0.6, 0.3)),
        ScriptedForce("panda_link5", (0.0, 0.03, 0.0), (0.0, 0.0, -20.0), Tap(1.4, 0.04)),
        ScriptedForce("panda_link4", (0.05, 0.0, 0.0), (0.0, 12.0, 0.0), Push(2.0, 0.25)),
    ]
    moving = simulate(robot, duration=2.6, sensors=SensorSuite(torque_noise=0.05), seed=2,
                      reference=JointReference.random_smooth(robot, seed=2),
                      contacts=contacts)  # fmt: skip
    return moving


def thresholds(robot, model_terms):
    nv = robot.nv
    return CollisionThresholds(
        robot.joint_names, base=np.full(nv, 1.0), velocity=0.5, acceleration=0.02,
        mass=0.05 if model_terms else 0.0, com=0.005 if model_terms else 0.0,
        release_time=0.05, kind="manual", noise=np.full(nv, 0.08),
        smooth_noise=np.full(nv, 0.05),
    )  # fmt: skip


def detect(robot, rec, th, backend, with_ddq, **kw):
    series = MomentumObserver(robot, JointTorqueInput(robot), gain=50.0).run(rec)
    samples = list(samples_of(rec))
    if not with_ddq:
        from dataclasses import replace

        samples = [replace(s, ddq=None) for s in samples]
    det = CollisionDetector(robot, th, backend=backend, **kw)
    states = [det.update(series.estimate(k), s) for k, s in enumerate(samples)]
    log = CollisionDetector(robot, th, backend=backend, **kw).run(series, samples)
    return states, log


@pytest.mark.parametrize("model_terms", [True, False])
@pytest.mark.parametrize("with_ddq", [True, False])
@pytest.mark.parametrize("still", [0.02, None])
def test_the_compiled_detector_is_the_python_one(robot, recording, model_terms, with_ddq, still):
    th = thresholds(robot, model_terms)
    assert th.needs_model is model_terms
    a, log_a = detect(robot, recording, th, "numpy", with_ddq, still_velocity=still)
    b, log_b = detect(robot, recording, th, "compiled", with_ddq, still_velocity=still)
    assert [s.detected for s in a] == [s.detected for s in b]
    assert [s.joints for s in a] == [s.joints for s in b]
    np.testing.assert_allclose([s.level for s in b], [s.level for s in a], rtol=1e-12)
    np.testing.assert_allclose(np.array([s.threshold for s in b]),
                               np.array([s.threshold for s in a]), rtol=1e-12)  # fmt: skip
    assert [(s.onset, s.detected_at, s.latency, s.event) for s in a] == [
        (s.onset, s.detected_at, s.latency, s.event) for s in b
    ]
    assert len(log_a.events) >= 2  # the pushes are found (no vacuous agreement)
    for ea, eb in zip(log_a.events, log_b.events, strict=True):
        assert (ea.onset, ea.detected_at, ea.released_at, ea.joints) == (
            eb.onset, eb.detected_at, eb.released_at, eb.joints)  # fmt: skip
        assert ea.isolation.link == eb.isolation.link
    np.testing.assert_array_equal(log_a.detected, log_b.detected)
    np.testing.assert_allclose(log_b.level, log_a.level, rtol=1e-12)


def test_hooks_and_a_bad_time_stamp_keep_the_two_in_step(robot, recording):
    th = thresholds(robot, True)
    series = MomentumObserver(robot, JointTorqueInput(robot), gain=50.0).run(recording)
    samples = list(samples_of(recording))
    seen = {"numpy": [], "compiled": []}
    dets = {b: CollisionDetector(robot, th, backend=b, on_collision=seen[b].append)
            for b in seen}  # fmt: skip
    for k, s in enumerate(samples):
        e = series.estimate(k)
        out = {b: d.update(e, s) for b, d in dets.items()}
        assert out["numpy"].level == pytest.approx(out["compiled"].level, rel=1e-12)
        if k == 500:  # a stamp back in time: refused by both, nothing changed
            for d in dets.values():
                with pytest.raises(Exception, match="time"):
                    d._step(e.t - 0.01, s.q, s.dq, s.ddq, e.tau_ext, True)
        if k == 1200:
            for d in dets.values():
                d.reset()
    assert [e.detected_at for e in seen["numpy"]] == [e.detected_at for e in seen["compiled"]]
    assert seen["numpy"]


@pytest.mark.parametrize("model_terms", [True, False])
def test_the_monitors_batch_run_is_its_per_sample_path(robot, recording, model_terms):
    from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
    from forcesense.sensorless.events.monitor import ContactMonitor

    th = thresholds(robot, model_terms)
    inputs = JointTorqueInput(robot, torque_noise=0.05)

    def monitor(backend):
        return ContactMonitor(
            MomentumObserver(robot, inputs, gain=50.0, backend=backend),
            contact=ContactWrenchEstimator(robot, "panda_link7", (0.0, 0.0, 0.05), "force",
                                           torque_noise=0.05, max_std=5.0),
            detector=CollisionDetector(robot, th, backend=backend),
        )  # fmt: skip

    batch = monitor("compiled").run(recording)
    assert batch.estimates is not None
    ref_mon = monitor("numpy")
    states = [ref_mon.update(s) for s in samples_of(recording)]
    tau = np.array([s.estimate.tau_ext for s in states])
    np.testing.assert_allclose(batch.estimates.tau_ext, tau, atol=1e-12)
    W = np.array([s.wrench.vector for s in states])
    np.testing.assert_allclose(batch.wrench, W, rtol=1e-10, atol=1e-10, equal_nan=True)
    assert list(batch.wrench_valid) == [s.wrench.valid for s in states]
    assert list(batch.detected) == [s.collision.detected for s in states]
    np.testing.assert_allclose(batch.level, [s.collision.level for s in states], rtol=1e-10)
    per_sample = monitor("numpy").run(recording)
    assert [(e.onset, e.detected_at, e.released_at) for e in batch.events] == [
        (e.onset, e.detected_at, e.released_at) for e in per_sample.events
    ]
    assert len(batch.events) >= 2


def same_state(a, b):
    np.testing.assert_allclose(b.estimate.tau_ext, a.estimate.tau_ext, rtol=0, atol=1e-12)
    assert (a.estimate.gap, a.estimate.valid) == (b.estimate.gap, b.estimate.valid)
    if a.wrench is None:
        assert b.wrench is None
    else:
        np.testing.assert_allclose(b.wrench.vector, a.wrench.vector, rtol=1e-10, atol=1e-10,
                                   equal_nan=True)  # fmt: skip
        np.testing.assert_allclose(b.wrench.jacobian, a.wrench.jacobian, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(b.wrench.tau_ext, a.wrench.tau_ext, rtol=1e-12, atol=1e-12)
        assert b.wrench.valid == a.wrench.valid and b.wrench.link == a.wrench.link
        assert (a.wrench.weights is None) == (b.wrench.weights is None)
        np.testing.assert_allclose(b.wrench.covariance, a.wrench.covariance, rtol=1e-9,
                                   atol=1e-12, equal_nan=True)  # fmt: skip
    if a.collision is None:
        assert b.collision is None
    else:
        assert (a.collision.detected, a.collision.joints, a.collision.event) == (
            b.collision.detected, b.collision.joints, b.collision.event)  # fmt: skip
        assert b.collision.level == pytest.approx(a.collision.level, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize(
    "contact_kw",
    [
        None,
        {},
        {"weighted": True},
        {"max_std": 3.0},
        {"weighted": True, "max_std": 3.0},
        {"model": "wrench", "weighted": True},
    ],
)
@pytest.mark.parametrize("with_detector", [True, False])
def test_the_fused_monitor_step_is_the_python_chain(robot, recording, contact_kw, with_detector):
    from dataclasses import replace

    from forcesense.errors import ForcesenseError
    from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
    from forcesense.sensorless.events.monitor import ContactMonitor

    th = thresholds(robot, True)
    inputs = JointTorqueInput(robot, torque_noise=0.05)
    seen = {"numpy": [], "compiled": []}

    def monitor(backend):
        contact = (
            None
            if contact_kw is None
            else ContactWrenchEstimator(
                robot,
                "panda_link7",
                (0.0, 0.0, 0.05),
                torque_noise=0.05,
                **{"model": "force", **contact_kw},
            )
        )
        detector = (
            CollisionDetector(robot, th, backend=backend, on_collision=seen[backend].append)
            if with_detector
            else None
        )
        return ContactMonitor(MomentumObserver(robot, inputs, gain=50.0, backend=backend),
                              contact=contact, detector=detector)  # fmt: skip

    mons = {b: monitor(b) for b in seen}
    assert mons["compiled"]._fusable
    samples = list(samples_of(recording))
    for k, s in enumerate(samples):
        if k == 900:  # malformed samples: refused the same way, nothing changed
            for bad in (replace(s, ddq=s.ddq[:3]), replace(s, q=s.q * np.nan),
                        replace(s, t=samples[10].t)):  # fmt: skip
                for m in mons.values():
                    with pytest.raises(ForcesenseError):
                        m.update(bad)
        if k == 1500 and contact_kw is not None:  # the point moves (after a localization)
            for m in mons.values():
                m.contact.set_point((0.0, 0.02, 0.04))
        a, b = mons["numpy"].update(s), mons["compiled"].update(s)
        same_state(a, b)
    assert mons["compiled"]._fused is not None and mons["compiled"]._fused.steps > 0
    if with_detector:
        assert len(seen["numpy"]) >= 2
        assert [e.detected_at for e in seen["numpy"]] == [e.detected_at for e in seen["compiled"]]

"""Hostile time stamps and recordings: refused with a ForcesenseError, never a poisoned state.

Truth: the same estimator on the same seeded synthetic stream (a Panda's Pinocchio model on
sines, no MuJoCo) without the bad sample, bit for bit; after a clock restart, a fresh
estimator started on the new clock, bit for bit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from forcesense.errors import ForcesenseError
from forcesense.recording import Recording
from forcesense.robot import load_robot
from forcesense.sensorless import (
    CollisionDetector,
    CollisionThresholds,
    ContactMonitor,
    ContactWrenchEstimator,
    InverseDynamicsResidual,
    JointSample,
    JointTorqueInput,
    MomentumObserver,
    replay,
)
from forcesense.sensorless.estimation import ImplausibleSampleError, TimeStampError
from forcesense.sensorless.estimation.estimator import RESTART_SAMPLES, checked_time
from forcesense.sensorless.estimation.inputs import plausible_bounds

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from fuzz_estimators import PERIOD, synthetic_stream

N = 80


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", load_meshes=False)


@pytest.fixture(scope="module")
def stream(panda):
    return synthetic_stream(panda, N, seed=4)


def observer(robot):
    return MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05), period=PERIOD)


def residual(robot):
    return InverseDynamicsResidual(robot, JointTorqueInput(robot, torque_noise=0.05),
                                   period=PERIOD)  # fmt: skip


def monitor(robot):
    cwe = ContactWrenchEstimator(robot, "panda_link7", [0.0, 0.0, 0.06], "force",
                                 torque_noise=0.05)  # fmt: skip
    det = CollisionDetector(robot, CollisionThresholds(robot.joint_names, base=1.0))
    return ContactMonitor(observer(robot), contact=cwe, detector=det)


def tau_of(out):
    return out.estimate.tau_ext if hasattr(out, "estimate") else out.tau_ext


_OWN = object()


def sample(s, k, t=_OWN):
    return JointSample(float(s.t[k]) if t is _OWN else t, s.q[k], s.dq[k], s.tau[k], None,
                       s.ddq[k])  # fmt: skip


@pytest.mark.parametrize("t", [None, "0.1", "١٢", np.array([0.1, 0.2]), np.nan, np.inf,
                               -np.inf, True, 1 + 2j, [0.1], {"t": 1}])  # fmt: skip
@pytest.mark.parametrize("make", [observer, residual, monitor])
def test_a_time_stamp_that_is_no_number_is_a_time_stamp_error(panda, stream, make, t):
    est, ref = make(panda), make(panda)
    for k in range(30):
        want = ref.update(sample(stream, k))
        if k == 20:
            with pytest.raises(TimeStampError, match="time stamp") as err:
                est.update(sample(stream, k, t))
            assert err.value.field in ("t", "estimate.t")
        got = est.update(sample(stream, k))
        np.testing.assert_array_equal(tau_of(got), tau_of(want))


def test_checked_time_accepts_real_numbers_as_they_are():
    assert checked_time(0.5) == 0.5
    assert checked_time(np.float64(0.25)) == 0.25 and checked_time(np.float32(0.5)) == 0.5
    assert checked_time(np.array(2.0)) == 2.0 and checked_time(3) == 3.0
    assert checked_time(np.int64(7)) == 7.0 and checked_time(np.array([1.5])) == 1.5
    with pytest.raises(TimeStampError, match="missing"):
        checked_time(None)


@pytest.mark.parametrize("jump", [100.0, -100.0, 1e308])
@pytest.mark.parametrize("make", [observer, residual, monitor])
def test_one_stamp_off_the_clock_changes_nothing(panda, stream, make, jump):
    """A stamp 100 s ahead (held, invalid) or behind (refused): later samples as without it."""
    est, ref = make(panda), make(panda)
    bad = 40
    for k in range(N):
        if k == bad:
            t = jump if jump == 1e308 else float(stream.t[k]) + jump
            if jump < 0:
                with pytest.raises(TimeStampError, match="restarts if 3 samples"):
                    est.update(sample(stream, k, t))
            else:
                out = est.update(sample(stream, k, t))
                e = out.estimate if hasattr(out, "estimate") else out
                assert not e.valid and e.gap and np.all(np.isfinite(e.tau_ext))
            continue
        got, want = est.update(sample(stream, k)), ref.update(sample(stream, k))
        np.testing.assert_array_equal(tau_of(got), tau_of(want))
        e = got.estimate if hasattr(got, "estimate") else got
        assert not e.restarted
    assert e.valid


@pytest.mark.parametrize("shift", [100.0, -60.0])
@pytest.mark.parametrize("make", [observer, residual, monitor])
def test_a_clock_that_restarts_restarts_the_estimator(panda, stream, make, shift):
    """Every stamp from sample 40 on shifted: after 3 samples on the new clock, a clean restart
    equal to a fresh estimator started there; said by ``restarted`` and ``valid=False``."""
    est, fresh = make(panda), make(panda)
    at = 40
    outs = []
    for k in range(N):
        t = float(stream.t[k]) + (shift if k >= at else 0.0)
        s = sample(stream, k, t)
        if k >= at:
            want = fresh.update(s)
        if at <= k < at + RESTART_SAMPLES - 1 and shift < 0:
            with pytest.raises(TimeStampError):
                est.update(s)
            continue
        outs.append((k, est.update(s)))
        if k >= at + RESTART_SAMPLES - 1:
            np.testing.assert_array_equal(tau_of(outs[-1][1]), tau_of(want))
    first = dict(outs)[at + RESTART_SAMPLES - 1]
    e = first.estimate if hasattr(first, "estimate") else first
    assert e.restarted and not e.valid
    last = outs[-1][1]
    e = last.estimate if hasattr(last, "estimate") else last
    assert e.valid and not e.restarted  # settled again on the new clock
    if hasattr(last, "collision"):
        assert last.collision is not None and last.collision.t == e.t


def test_a_monitor_survives_one_bad_sample_of_each_kind(panda, stream):
    """After each hostile sample the monitor goes on as if it had not come (issue 19, item 4)."""
    mon, ref = monitor(panda), monitor(panda)
    bad = {20: ("t", None), 25: ("q", np.nan), 30: ("dq", 1e160), 35: ("tau", "x"),
           40: ("t", 1e9), 45: ("ddq", np.inf), 50: ("tau", 1e6)}  # fmt: skip
    for k in range(N):
        if k in bad:
            field, value = bad[k]
            s = sample(stream, k)
            kw = {"t": s.t, "q": s.q, "dq": s.dq, "tau": s.tau, "ddq": s.ddq}
            if field == "t" or isinstance(value, str):
                kw[field] = value
            else:
                arr = np.array(kw[field], dtype=float)
                arr[3] = value
                kw[field] = arr
            try:
                out = mon.update(JointSample(kw["t"], kw["q"], kw["dq"], kw["tau"], None,
                                             kw["ddq"]))  # fmt: skip
                assert not out.estimate.valid  # held (the stamp far ahead)
            except ForcesenseError:
                pass
            continue
        got, want = mon.update(sample(stream, k)), ref.update(sample(stream, k))
        np.testing.assert_array_equal(got.estimate.tau_ext, want.estimate.tau_ext)
        np.testing.assert_array_equal(got.wrench.vector, want.wrench.vector)
        assert got.collision.level == want.collision.level


def test_a_non_finite_output_is_never_reported_nor_kept(panda, stream, monkeypatch):
    """A model term that turns NaN once (forced here): the estimate repeats the last one,
    invalid, and the next samples go on as if the sample had not come."""
    import forcesense._core.numpy_core as obs_mod  # the observer's NumPy core calls Pinocchio
    import forcesense.sensorless.estimation.residual as res_mod

    def numpy_observer(robot):
        return MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05), period=PERIOD,
                                backend="numpy")  # fmt: skip

    for make, mod in ((numpy_observer, obs_mod), (residual, res_mod)):
        est, ref = make(panda), make(panda)
        real = mod.pin.computeGeneralizedGravity

        def poisoned(*args, real=real):
            return real(*args) * np.nan

        last = None
        for k in range(N):
            if k == 40:
                monkeypatch.setattr(mod.pin, "computeGeneralizedGravity", poisoned)
                out = est.update(sample(stream, k))
                monkeypatch.setattr(mod.pin, "computeGeneralizedGravity", real)
                assert not out.valid and last is not None
                np.testing.assert_array_equal(out.tau_ext, last.tau_ext)
                continue
            last = est.update(sample(stream, k))
            np.testing.assert_array_equal(last.tau_ext, ref.update(sample(stream, k)).tau_ext)
            assert np.all(np.isfinite(last.tau_ext))


def test_a_recording_in_degrees_is_refused_up_front(panda, stream):
    """q in degrees (|q| up to 200 rad) gave an RMSE of 587 N without a word (issue 19)."""
    rec = Recording(t=stream.t, joint_names=panda.joint_names, q=np.degrees(stream.q),
                    dq=stream.dq, tau=stream.tau)  # fmt: skip
    for run in (lambda: replay(rec, panda), lambda: observer(panda).run(rec),
                lambda: monitor(panda).run(rec)):  # fmt: skip
        with pytest.raises(ImplausibleSampleError, match=r"panda_joint\d.*degrees\?.*radians"):
            run()
    far = (np.abs(rec.q) > plausible_bounds(panda)[0]).any(axis=1).sum()
    with pytest.raises(ImplausibleSampleError, match=f"in {far} of {len(rec)} samples"):
        replay(rec, panda)  # samples, not joint values
    ok = Recording(t=stream.t, joint_names=panda.joint_names, q=stream.q, dq=stream.dq,
                   tau=stream.tau)  # fmt: skip
    log, _ = replay(ok, panda)
    assert np.all(np.isfinite(log.estimates.tau_ext))

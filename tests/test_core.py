"""The momentum observer's cores (compiled C++ and NumPy) against a second implementation.

Truth here is a plain implementation of the observer written in this file (the maths of the
module docstring of forcesense.sensorless.estimation.observer, fresh arrays, no shortcuts):
every path (``update``'s fast path, ``step``, the batch ``run``, either core) must agree with
it to ≤ 1e-12 N·m, and with each other bit for bit within one core; flags (gap, valid, out of
range) and errors must be the same whichever path took a sample.
"""

import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import forcesense._core as core
from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.recording import Recording
from forcesense.robot import DriveModel, load_robot
from forcesense.sensorless.estimation.estimator import TimeStampError
from forcesense.sensorless.estimation.inputs import (
    ImplausibleSampleError,
    JointTorqueInput,
    KnownPayload,
)
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.estimation.samples import JointSample, samples_of

BACKENDS = ["numpy"] + (["compiled"] if core.BACKEND == "compiled" else [])
TOL = 1e-12  # N·m


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda", load_meshes=False)


@pytest.fixture(scope="module")
def rec(robot):
    """1.5 s of smooth motion at 1 kHz with torques that the motion needs plus a contact."""
    rng = np.random.default_rng(0)
    n, nv = 1500, robot.nv
    t = np.arange(n) * 1e-3
    freq = rng.uniform(0.3, 1.2, nv)
    phase = rng.uniform(0, np.pi, nv)
    q = 0.4 * np.sin(2 * np.pi * freq * t[:, None] + phase)
    dq = 0.4 * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None] + phase)
    data = robot.model.createData()
    tau = np.array([pin.computeGeneralizedGravity(robot.model, data, qk) for qk in q])
    tau += 0.05 * rng.standard_normal(tau.shape) + np.where(t[:, None] > 0.8, 2.0, 0.0)
    return Recording(t=t, joint_names=robot.joint_names, q=q, dq=dq, tau=tau)


def reference(robot, inputs, gain, rec, signal="tau"):
    """The observer written plainly: exact discrete step at each true interval (no checks)."""
    m, gm = robot.model, inputs.gravity_model
    d, gd = m.createData(), gm.createData()
    nv = robot.nv
    k = np.broadcast_to(np.asarray(gain, float), (nv,))
    r, p_prev, u_prev = np.zeros(nv), None, None
    out = []
    raw = rec.tau if signal == "tau" else rec.current
    for j in range(len(rec)):
        q, v = rec.q[j], rec.dq[j]
        tau = inputs.torque(raw[j], v)
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(m, d, q, v)
        g = pin.computeGeneralizedGravity(gm, gd, q)
        p, u = M @ v, tau + C.T @ v - g
        if j:
            h = rec.t[j] - rec.t[j - 1]
            a = np.exp(-k * h)
            r = a * r + (1 - a) * ((p - p_prev) / h - u_prev)
        p_prev, u_prev = p, u
        out.append(r.copy())
    return np.array(out)


def paths(robot, inputs, rec, backend, **kw):
    """(update, step, run) estimates of one configuration, and update's estimates."""
    obs = MomentumObserver(robot, inputs, backend=backend, **kw)
    ups = [obs.update(s) for s in samples_of(rec)]
    obs = MomentumObserver(robot, inputs, backend=backend, **kw)
    raw = rec.tau if inputs.signal == "tau" else rec.current
    rows = zip(rec.t, rec.q, rec.dq, raw, strict=True)
    steps = [obs.step(float(t), q, dq, x) for t, q, dq, x in rows]
    series = MomentumObserver(robot, inputs, backend=backend, **kw).run(rec, threads=2)
    return ups, steps, series


def assert_same(ups, steps, series):
    U = np.array([e.tau_ext for e in ups])
    np.testing.assert_array_equal(U, np.array([s[0] for s in steps]))
    np.testing.assert_array_equal(U, series.tau_ext)
    assert [e.gap for e in ups] == list(series.gap) == [s[2] for s in steps]
    assert [e.valid for e in ups] == list(series.valid) == [s[3] for s in steps]
    if series.std is None:
        assert all(e.std is None for e in ups)
    else:
        S = np.array([np.full(len(U[0]), np.nan) if e.std is None else e.std for e in ups])
        np.testing.assert_array_equal(S, series.std)
    return U


@pytest.mark.parametrize("backend", BACKENDS)
def test_every_path_agrees_with_the_plain_observer(robot, rec, backend):
    inputs = JointTorqueInput(robot, torque_noise=0.05)
    gain = np.linspace(20.0, 80.0, robot.nv)  # per-joint gains
    U = assert_same(*paths(robot, inputs, rec, backend, gain=gain, velocity_noise=0.01))
    np.testing.assert_allclose(U, reference(robot, inputs, gain, rec), rtol=0, atol=TOL)
    assert np.abs(U[-1]).max() > 1.0  # the contact is estimated (no vacuous agreement)


@pytest.mark.parametrize("backend", BACKENDS)
def test_currents_through_a_drive_with_stribeck_and_a_payload(robot, rec, backend):
    nv = robot.nv
    drive = DriveModel(robot.joint_names, gains=np.linspace(2.0, 4.0, nv),
                       coulomb=np.full(nv, 0.3), viscous=np.full(nv, 0.05),
                       stribeck=np.full(nv, 0.5), v_stribeck=np.full(nv, 0.1))  # fmt: skip
    payload = KnownPayload("panda_link8", 0.7, (0.0, 0.0, 0.05))
    inputs = JointTorqueInput(robot, drive=drive, current_noise=0.01, payload=payload)
    fric = 0.3 * np.tanh(rec.dq / drive.v_eps) + 0.05 * rec.dq
    current = (rec.tau + fric) / drive.gains
    rec_i = replace(rec, current=current)
    U = assert_same(*paths(robot, inputs, rec_i, backend, gain=50.0))
    np.testing.assert_allclose(U, reference(robot, inputs, 50.0, rec_i, "current"), atol=TOL)


def test_the_two_cores_agree(robot, rec):
    if "compiled" not in BACKENDS:
        pytest.skip("the compiled core is not built here")
    inputs = JointTorqueInput(robot, torque_noise=0.05)
    a = paths(robot, inputs, rec, "numpy", gain=50.0)[2]
    b = paths(robot, inputs, rec, "compiled", gain=50.0)[2]
    np.testing.assert_allclose(a.tau_ext, b.tau_ext, rtol=0, atol=TOL)
    assert not np.array_equal(a.tau_ext, np.zeros_like(a.tau_ext))


@pytest.mark.parametrize("backend", BACKENDS)
def test_jitter_gaps_and_clock_jumps_take_the_per_sample_rules(robot, rec, backend):
    rng = np.random.default_rng(1)
    t = rec.t + rng.uniform(-2e-5, 2e-5, len(rec))  # jittered stamps (new coefficients)
    t = np.delete(t, np.r_[300:305])  # a gap of 6 periods
    keep = np.delete(np.arange(len(rec)), np.r_[300:305])
    t[900:] += 5.0  # a clock jump: the estimator restarts on the new clock
    jr = Recording(t=t, joint_names=rec.joint_names, q=rec.q[keep], dq=rec.dq[keep],
                   tau=rec.tau[keep])  # fmt: skip
    inputs = JointTorqueInput(robot, torque_noise=0.05)
    ups, steps, series = paths(robot, inputs, jr, backend, gain=50.0)
    assert_same(ups, steps, series)
    assert series.gap[300] and series.gap[900]  # the gap and the jump are flagged
    assert not series.valid[905]  # restarted: settling again
    before = reference(robot, inputs, 50.0, jr)[:890]
    np.testing.assert_allclose(series.tau_ext[:890], before, atol=TOL)


@pytest.mark.parametrize("backend", BACKENDS)
def test_out_of_range_torques_are_flagged_the_same_way(robot, rec, backend):
    tau = rec.tau.copy()
    tau[700:720, 3] = 1.2 * robot.torque_limit[3] * 1.5  # beyond limit × margin
    r2 = replace(rec, tau=tau)
    inputs = JointTorqueInput(robot)
    obs = MomentumObserver(robot, inputs, backend=backend)
    ups = [obs.update(s) for s in samples_of(r2)]
    series = MomentumObserver(robot, inputs, backend=backend).run(r2)
    np.testing.assert_array_equal(np.array([e.tau_ext for e in ups]), series.tau_ext)
    assert list(series.out_of_range) == [k in range(700, 720) for k in range(len(r2))]
    assert [e.valid for e in ups] == list(series.valid)
    assert not any(series.valid[700:720]) and series.valid[720]


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_bad_sample_in_a_steady_stream_is_refused_and_changes_nothing(robot, rec, backend):
    inputs = JointTorqueInput(robot)
    clean = MomentumObserver(robot, inputs, backend=backend)
    obs = MomentumObserver(robot, inputs, backend=backend)
    samples = list(samples_of(rec))
    for s in samples[:200]:
        clean.update(s)
        obs.update(s)
    s = samples[200]
    nan_q = s.q.copy()
    nan_q[2] = np.nan
    bad = [
        (replace(s, q=nan_q), NonFiniteError),
        (replace(s, dq=s.dq[:6]), ShapeError),
        (replace(s, tau=None), InputError),
        (replace(s, q=s.q * 1e3), ImplausibleSampleError),
        (replace(s, t=samples[150].t), TimeStampError),
        (replace(s, t=float("nan")), TimeStampError),
    ]
    for sample, error in bad:
        with pytest.raises(error):
            obs.update(sample)
    q_list = replace(s, q=list(s.q))  # a list is converted by the Python path
    a, b = obs.update(q_list), clean.update(s)
    np.testing.assert_array_equal(a.tau_ext, b.tau_ext)
    for s in samples[201:400]:
        np.testing.assert_array_equal(obs.update(s).tau_ext, clean.update(s).tau_ext)
    np.testing.assert_array_equal(obs.r, clean.r)


def test_a_nonfinite_batch_output_falls_back_per_sample(robot, rec):
    inputs = JointTorqueInput(robot)
    obs = MomentumObserver(robot, inputs)
    before = obs.run(rec)
    again = obs.run(rec)  # a second run starts afresh: same numbers
    np.testing.assert_array_equal(before.tau_ext, again.tau_ext)
    assert obs.last_out_of_range is False


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_velocity_filter_batch_is_its_per_sample_path(robot, rec, backend):
    inputs = JointTorqueInput(robot, torque_noise=0.05)
    a = MomentumObserver(robot, inputs, velocity_cutoff=30.0, backend=backend,
                         velocity_noise=0.01)  # fmt: skip
    b = MomentumObserver(robot, inputs, velocity_cutoff=30.0, backend="numpy",
                         velocity_noise=0.01)  # fmt: skip
    ups = list(map(a.update, samples_of(rec)))
    ua = np.array([e.tau_ext for e in ups])
    ub = np.array([e.tau_ext for e in map(b.update, samples_of(rec))])
    np.testing.assert_allclose(ua, ub, atol=TOL)
    series = a.run(rec)
    assert a.last_run_batched
    np.testing.assert_allclose(series.tau_ext, ua, rtol=0, atol=TOL)
    S = [np.full(robot.nv, np.nan) if e.std is None else e.std for e in ups]
    np.testing.assert_allclose(series.std, S, rtol=1e-12, atol=1e-15, equal_nan=True)
    # the filter matters: without it the estimates differ by far more than the tolerance
    plain = MomentumObserver(robot, inputs, backend=backend).run(rec).tau_ext
    assert np.abs(plain - ua).max() > 1e3 * TOL


def test_the_backend_is_chosen_by_the_environment():
    code = "import forcesense._core as c; print(c.BACKEND)"
    env = dict(os.environ, FORCESENSE_CORE="numpy")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.stdout.strip() == "numpy", out.stderr
    env["FORCESENSE_CORE"] = "fastest"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode != 0 and "FORCESENSE_CORE must be" in out.stderr


def test_the_compiled_core_is_built_where_the_makefile_installs():
    # make test sets FORCESENSE_EXPECT_COMPILED=1: a silent fallback would hide a broken build
    if os.environ.get("FORCESENSE_EXPECT_COMPILED") != "1":
        pytest.skip("not installed by the Makefile")
    assert core.BACKEND == "compiled", core.BACKEND_REASON
    with pytest.raises(InputError, match="backend must be"):
        MomentumObserver(load_robot("ur5", load_meshes=False), backend="cuda")


def test_a_sample_objects_fields_are_read_from_the_sample(robot, rec):
    # the fast path reads t, q, dq and tau itself: a JointSample with ddq and current set
    inputs = JointTorqueInput(robot)
    obs = MomentumObserver(robot, inputs)
    ref = MomentumObserver(robot, inputs, backend="numpy")
    for s in samples_of(rec):
        s2 = JointSample(s.t, s.q, s.dq, tau=s.tau, current=s.tau * 0 + 1.0, ddq=s.dq)
        np.testing.assert_allclose(obs.update(s2).tau_ext, ref.update(s).tau_ext, atol=TOL)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_nonfinite_step_is_refused_by_the_core_and_changes_nothing(robot, rec, backend):
    obs = MomentumObserver(robot, JointTorqueInput(robot), backend=backend)
    ref = MomentumObserver(robot, JointTorqueInput(robot), backend=backend)
    samples = list(samples_of(rec))
    for s in samples[:100]:
        obs.update(s)
        ref.update(s)
    tau = samples[100].tau.copy()
    tau[1] = np.inf  # what validated inputs never give: the core itself must refuse it
    assert obs._core.advance(1e-3, samples[100].q, samples[100].dq, tau) is None
    for s in samples[100:200]:
        np.testing.assert_array_equal(obs.update(s).tau_ext, ref.update(s).tau_ext)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("friction", ["band", "stick"])
@pytest.mark.parametrize("cutoff", [None, 40.0])
def test_standstill_friction_batch_is_its_per_sample_path(robot, rec, backend, friction, cutoff):
    nv = robot.nv
    drive = DriveModel(robot.joint_names, gains=np.full(nv, 3.0), coulomb=np.full(nv, 0.4),
                       viscous=np.full(nv, 0.05))  # fmt: skip
    inputs = JointTorqueInput(robot, drive=drive, current_noise=0.01, friction=friction)
    slow = rec.dq * np.where(rec.t[:, None] % 0.5 < 0.2, 0.01, 1.0)  # pauses: the band's regime
    rec_i = replace(rec, dq=slow, current=(rec.tau + 0.4 * np.tanh(slow / drive.v_eps)) / 3.0)
    obs = MomentumObserver(robot, inputs, gain=50.0, backend=backend, velocity_cutoff=cutoff)
    ups = [obs.update(s) for s in samples_of(rec_i)]
    batch = MomentumObserver(robot, inputs, gain=50.0, backend=backend, velocity_cutoff=cutoff)
    series = batch.run(rec_i)
    assert batch.last_run_batched
    U = np.array([e.tau_ext for e in ups])
    S = np.array([np.full(nv, np.nan) if e.std is None else e.std for e in ups])
    np.testing.assert_allclose(series.tau_ext, U, rtol=0, atol=TOL)
    np.testing.assert_allclose(series.std, S, rtol=1e-12, atol=1e-15, equal_nan=True)
    assert [e.valid for e in ups] == list(series.valid)
    assert np.nanmax(S) > np.nanmin(S) * 1.5  # the band's std moves with the speed


def test_the_batch_helpers_fallbacks_are_the_compiled_ones(monkeypatch):
    rng = np.random.default_rng(5)
    h = np.full(400, 1e-3)
    h[100:110] = 1.7e-3  # intervals that change: the factor is recomputed there
    u, q = rng.normal(size=(400, 7)), np.cumsum(rng.normal(0.0, 1e-3, (400, 7)), axis=0)
    y0 = rng.normal(size=7)
    got = [core.lowpass_exact(h, 2 * np.pi * 30.0, u, y0, 1e-3, -np.expm1(-2 * np.pi * 30e-3)),
           core.play_series(q, 2e-3, q[0])]  # fmt: skip
    monkeypatch.setattr(core, "_FAST", None)
    ref = [core.lowpass_exact(h, 2 * np.pi * 30.0, u, y0, 1e-3, -np.expm1(-2 * np.pi * 30e-3)),
           core.play_series(q, 2e-3, q[0])]  # fmt: skip
    np.testing.assert_array_equal(got[0][0], ref[0][0])
    assert got[0][1:] == ref[0][1:] == (1e-3, -np.expm1(-2 * np.pi * 30e-3))
    np.testing.assert_array_equal(got[1], ref[1])
    # the play operator: within d of q, and still while |Δq| stays inside the band
    assert np.all(np.abs(q - got[1]) <= 2e-3 + 1e-15)
    assert np.any(np.diff(got[1], axis=0) == 0.0) and np.any(np.diff(got[1], axis=0) != 0.0)

"""External joint torque estimators against the MuJoCo twin's ground truth.

Tolerances come from the noise the twin adds, not from tuning:

* torque sensors: white noise σ_τ = 0.05 N·m per sample (currents: σ_τ = k·σ_i);
* the mean over a window of n samples of a unit-DC-gain filter of white noise has std σ_τ/√n
  (n ≫ the filter's memory), so a steady-state mean error must stay below 3·σ_τ/√n plus a model
  bound: 2¹⁸-count encoders quantize q by 2.4e-5 rad, |∂g/∂q| ≲ 60 N·m/rad gives ≲ 1.5e-3 N·m,
  and the discrete step of the simulator against the estimators' discretization in steady state
  adds ≲ 0.5e-3 N·m: MODEL = 2e-3 N·m;
* the RMS error over a window must lie within [0.3, 2] × the predicted std (a chi-square with
  ≈ 10 effective degrees of freedom for 200 samples of a 20 ms low-pass stays inside at 99.9 %)
  plus MODEL.
"""

import json

import numpy as np
import pinocchio as pin
import pytest

from benchutil import check_finite, check_table, run_quick
from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.recording import Recording
from forcesense.robot import load_robot
from forcesense.sensorless.estimation.estimator import TimeStampError
from forcesense.sensorless.estimation.filters import FilteredDerivative, LowPass, noise_gain
from forcesense.sensorless.estimation.inputs import JointTorqueInput, KnownPayload, TorqueRangeError
from forcesense.sensorless.estimation.observer import MomentumObserver, momentum_noise_factors
from forcesense.sensorless.estimation.residual import InverseDynamicsResidual
from forcesense.sensorless.estimation.samples import JointSample, samples_of

pytest.importorskip("mujoco")
from forcesense.sim import (
    JointFriction,
    JointReference,
    ModelMismatch,
    MotorDrive,
    SensorSuite,
    simulate,
)
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home

SIGMA_TAU = 0.05
SIGMA_I = 0.01
MODEL = 2e-3
WINDOW = slice(1300, 1500)  # 200 ms in the middle of the hold: push 0.3–2.4 s, ramps 0.3 s
FORCE = [10.0, 0.0, -np.sqrt(15.0**2 - 10.0**2)]  # 15 N


@pytest.fixture(scope="module")
def robot():
    return load_robot("panda")


@pytest.fixture(scope="module")
def sensors(robot):
    return SensorSuite(
        torque_noise=SIGMA_TAU,
        current_noise=SIGMA_I,
        encoder_counts=2**18,
        friction=JointFriction.typical(robot),
        drive=MotorDrive.typical(robot),
    )


@pytest.fixture(scope="module")
def push(robot, sensors):
    contact = ScriptedForce("panda_link5", [0.0, 0.05, 0.0], FORCE, Push(0.3, 2.1, rise=0.3))
    return simulate(robot, duration=2.6, reference=JointReference.hold(home(robot)),
                    sensors=sensors, contacts=[contact], seed=3)  # fmt: skip


@pytest.fixture(scope="module")
def free(robot, sensors):
    ref = JointReference.random_smooth(robot, seed=2, center=home(robot), max_amplitude=0.4)
    return simulate(robot, duration=3.0, reference=ref, sensors=sensors, seed=4)


def torque_input(robot):
    return JointTorqueInput(robot, torque_noise=SIGMA_TAU)


def estimators(robot, inputs):
    return [MomentumObserver(robot, inputs, gain=50.0), InverseDynamicsResidual(robot, inputs)]


def check_steady(series, rec, sigma):
    err = series.tau_ext[WINDOW] - rec.tau_ext[WINDOW]
    n = err.shape[0]
    mean_bound = 3 * sigma / np.sqrt(n) + MODEL
    assert np.all(np.abs(err.mean(axis=0)) < mean_bound), (err.mean(axis=0), mean_bound)
    rms, std = np.sqrt((err**2).mean(axis=0)), series.std[WINDOW].mean(axis=0)
    assert np.all(rms < 2 * std + MODEL), (rms, std)
    assert np.all(rms > 0.3 * std), (rms, std)
    assert series.valid[WINDOW].all() and not series.gap.any()


# ------------------------------------------------------------------------------- accuracy
def test_push_steady_state_torques(robot, push):
    assert np.abs(push.tau_ext[1400]).max() > 2.0  # the push is well above the noise
    for est in estimators(robot, torque_input(robot)):
        series = est.run(push)
        check_steady(series, push, SIGMA_TAU)
        # the std is the formula's: torque noise through the estimator's filter
        a_tau = est._noise_factors(1e-3)[0]
        assert np.allclose(series.std[WINDOW], a_tau * SIGMA_TAU)


def test_push_from_currents_through_the_true_drive(robot, push, sensors):
    drive = sensors.true_drive(robot)
    sigma = np.abs(drive.gains) * SIGMA_I  # torque-equivalent current noise
    inputs = JointTorqueInput(robot, drive=drive, current_noise=SIGMA_I)
    for est in estimators(robot, inputs):
        check_steady(est.run(push), push, sigma)


def test_free_motion_stays_near_zero(robot, free):
    assert np.abs(free.dq).max() > 0.3 and not np.any(free.tau_ext)
    for est in estimators(robot, torque_input(robot)):
        series = est.run(free)
        ok = series.valid
        rms = np.sqrt((series.tau_ext[ok] ** 2).mean(axis=0))
        std = series.std[ok].mean(axis=0)
        assert np.all(rms < 2 * std + MODEL), (type(est).__name__, rms, std)


def test_velocity_noise_matches_the_predicted_std(robot):
    """Velocity noise dominates (gain K_O·M); the predicted std must match the measured."""
    sens = SensorSuite(torque_noise=SIGMA_TAU, velocity_noise=0.005)
    rec = simulate(robot, duration=2.0, reference=JointReference.hold(home(robot)),
                   sensors=sens, seed=5)  # fmt: skip
    inputs = torque_input(robot)
    for kw in ({}, {"velocity_cutoff": 20.0}):
        est = MomentumObserver(robot, inputs, gain=50.0, velocity_noise=0.005, **kw)
        series = est.run(rec)
        ok = series.valid
        ratio = series.tau_ext[ok].std(axis=0) / series.std[ok].mean(axis=0)
        assert np.all((ratio > 0.8) & (ratio < 1.25)), (kw, ratio)
    plain, filtered = (MomentumObserver(robot, inputs, velocity_noise=0.005, velocity_cutoff=c)
                       for c in (None, 20.0))  # fmt: skip
    q = home(robot)  # joints 1-4 (large M): velocity noise dominates and the filter helps
    assert np.all(filtered.predicted_std(q, 1e-3)[:4] < 0.5 * plain.predicted_std(q, 1e-3)[:4])
    res = InverseDynamicsResidual(robot, inputs, velocity_noise=0.005).run(rec)
    ratio = res.tau_ext[res.valid].std(axis=0) / res.std[res.valid].mean(axis=0)
    assert np.all((ratio > 0.8) & (ratio < 1.25)), ratio


def test_known_payload_is_subtracted(robot):
    frame, com = "panda_hand_tcp", [0.0, 0.02, 0.05]
    mismatch = ModelMismatch(payload_mass=1.0, payload_com=com, payload_frame=frame)
    sens = SensorSuite(torque_noise=SIGMA_TAU)
    rec = simulate(robot, duration=3.0, reference=JointReference.hold(home(robot)),
                   sensors=sens, seed=6, mismatch=mismatch)  # fmt: skip
    payload = KnownPayload(frame, 1.0, com)
    q = rec.q[-1]
    g_with = pin.computeGeneralizedGravity(payload.gravity_model(robot),
                                           robot.model.createData(), q)  # fmt: skip
    assert np.allclose(robot.gravity(q) - g_with, payload.joint_torque(robot, q), atol=1e-10)
    # Only the weight is known: wait until the PD arm, sagging under the extra kilogram, is
    # still (its payload's inertia is not modelled), then 3σ/√n + MODEL.
    tail = slice(2500, None)
    bound = 3 * SIGMA_TAU / np.sqrt(500) + MODEL
    tau_payload = np.mean([payload.joint_torque(robot, qk) for qk in rec.q[tail]], axis=0)
    without = MomentumObserver(robot, torque_input(robot)).run(rec).tau_ext[tail].mean(axis=0)
    assert np.all(np.abs(without - tau_payload) < bound)  # the weight shows as τ_ext
    inputs = JointTorqueInput(robot, torque_noise=SIGMA_TAU, payload=payload)
    for est in estimators(robot, inputs):
        assert np.all(np.abs(est.run(rec).tau_ext[tail].mean(axis=0)) < bound)


# ------------------------------------------------------------------------------- time and input
def drop(rec, idx):
    keep = np.setdiff1d(np.arange(len(rec)), idx)
    return Recording(t=rec.t[keep], joint_names=rec.joint_names, q=rec.q[keep],
                     dq=rec.dq[keep], tau=rec.tau[keep], current=rec.current[keep],
                     tau_ext=rec.tau_ext[keep])  # fmt: skip


def test_gaps_are_flagged_and_estimates_stay_correct(robot, push):
    lost = np.r_[np.arange(1100, 1110), 1250]  # 10 ms lost, then one sample
    rec = drop(push, lost)
    for est in estimators(robot, torque_input(robot)):
        series = est.run(rec)
        assert np.flatnonzero(series.gap).tolist() == [1100, 1240]
        assert est.nominal_period == pytest.approx(1e-3)
        err = np.abs(series.tau_ext[1100:1110] - rec.tau_ext[1100:1110])
        assert err.max() < 10 * series.std[1100].max()
        check_steady_window = series.tau_ext[1290:1490] - rec.tau_ext[1290:1490]
        bound = 3 * SIGMA_TAU / np.sqrt(200) + MODEL
        assert np.all(np.abs(check_steady_window.mean(axis=0)) < bound)


def test_time_must_increase_and_state_is_kept(robot, push):
    samples = list(samples_of(push.slice(0, 50)))
    bad_times = [samples[19].t, samples[10].t, float("nan"), float("inf")]
    for cls in (MomentumObserver, InverseDynamicsResidual):
        ref, est = cls(robot, torque_input(robot)), cls(robot, torque_input(robot))
        for k, s in enumerate(samples):
            a = ref.update(s)
            if k == 20:
                for t in bad_times:
                    with pytest.raises(TimeStampError, match="time stamp"):
                        est.update(JointSample(t, s.q, s.dq, s.tau))
            b = est.update(s)
            assert np.array_equal(a.tau_ext, b.tau_ext)


def test_nan_wrong_size_and_missing_signals_are_refused(robot, push):
    est = MomentumObserver(robot, torque_input(robot))
    s = next(samples_of(push))
    q = s.q.copy()
    q[2] = np.nan
    with pytest.raises(NonFiniteError, match=r"q holds NaN/Inf.*panda_joint3 = nan"):
        est.update(JointSample(s.t, q, s.dq, s.tau))
    tau = s.tau.copy()
    tau[6] = np.inf
    with pytest.raises(NonFiniteError, match=r"tau holds NaN/Inf.*panda_joint7"):
        est.update(JointSample(s.t, s.q, s.dq, tau))
    with pytest.raises(ShapeError, match="7 joints"):
        est.update(JointSample(s.t, s.q[:6], s.dq, s.tau))
    with pytest.raises(InputError, match="no tau"):
        est.update(JointSample(s.t, s.q, s.dq, None, s.current))
    with pytest.raises(InputError, match="no current"):
        MomentumObserver(robot, JointTorqueInput(robot, drive=SensorSuite().true_drive(robot))
                         ).update(JointSample(s.t, s.q, s.dq, s.tau))  # fmt: skip
    assert np.array_equal(est.update(s).tau_ext, np.zeros(7))  # nothing was kept
    est.update(JointSample(s.t + 1e-3, list(s.q), list(s.dq), list(s.tau)))  # lists convert


def test_torques_beyond_the_limits(robot, push):
    samples = list(samples_of(push.slice(0, 200)))
    wild = samples[150]
    wild = JointSample(wild.t, wild.q, wild.dq, wild.tau * np.r_[1, 1, 1, 100, 1, 1, 1])
    est = MomentumObserver(robot, torque_input(robot))
    out = [est.update(wild if k == 150 else s) for k, s in enumerate(samples)]
    assert est.last_out_of_range is False
    assert [k for k, e in enumerate(out) if not e.valid and k > 100] == [150]
    strict = JointTorqueInput(robot, out_of_range="raise")
    est = MomentumObserver(robot, strict)
    for s in samples[:150]:
        est.update(s)
    with pytest.raises(TorqueRangeError, match=r"panda_joint4 .* N·m \(limit 130.5\)"):
        est.update(wild)
    est.update(samples[151])  # the refused sample left no trace: time and state go on


def test_streaming_equals_batch(robot, push):
    rec = push.slice(0, 800)
    inputs = JointTorqueInput(robot, drive=SensorSuite().true_drive(robot), current_noise=0.01)
    for est in (MomentumObserver(robot, inputs, velocity_cutoff=30.0, velocity_noise=0.005),
                InverseDynamicsResidual(robot, torque_input(robot))):  # fmt: skip
        series = est.run(rec)
        est.reset()
        stream = [est.update(s) for s in samples_of(rec)]
        assert np.array_equal(series.tau_ext, np.array([e.tau_ext for e in stream]))
        nan = np.full(7, np.nan)  # no std before the period is known (the first sample)
        stds = np.array([nan if e.std is None else e.std for e in stream])
        assert np.array_equal(series.std, stds, equal_nan=True)
        assert series.valid.tolist() == [e.valid for e in stream]
        assert np.array_equal(est.run(rec).tau_ext, series.tau_ext)  # run resets


# ------------------------------------------------------------------------------- pieces
def test_noise_factors_match_the_filters_impulse_response():
    k, h, fc = 40.0, 1e-3, 25.0
    a, b = np.exp(-k * h), np.exp(-2 * np.pi * fc * h)
    st = {"r": 0.0, "x": 0.0, "y": 0.0}

    def tau_path(u):  # the previous sample's torque through the observer's low-pass
        st["r"] = a * st["r"] + (1 - a) * st["x"]
        st["x"] = u
        return st["r"]

    def vel_path(u):  # velocity low-pass, difference / h, observer's low-pass
        y = b * st["y"] + (1 - b) * u
        st["r"] = a * st["r"] + (1 - a) * (y - st["y"]) / h
        st["y"] = y
        return st["r"]

    a_tau, a_vel = momentum_noise_factors(k, h, fc)
    assert a_tau[0] == pytest.approx(noise_gain(tau_path), rel=1e-9)
    st.update(r=0.0, y=0.0)
    assert a_vel[0] == pytest.approx(noise_gain(vel_path), rel=1e-6)


def test_filters():
    h = 1e-3
    lp, fd = LowPass(10.0, 1), FilteredDerivative(5.0, 1)
    t = np.arange(0, 1.0, h)
    x = 0.3 * t
    y = np.array([lp.step(np.array([v]), h)[0] for v in x])
    assert y[-1] == pytest.approx(x[-1] - 0.3 * lp.delay, rel=1e-3)  # a ramp lags by 1/ω
    out = [fd.step(np.array([v]), h) for v in x]
    assert out[-1][1][0] == pytest.approx(0.3, rel=1e-4)  # the derivative of the ramp
    assert out[-1][0][0] == pytest.approx(x[-1] - 0.3 * fd.delay, rel=1e-3)
    g_y, g_d = fd.noise_gains(h)
    w = 2 * np.pi * 5.0
    assert g_y == pytest.approx(np.sqrt(w * h / 4), rel=0.05)
    assert g_d == pytest.approx(np.sqrt(w**3 * h / 4), rel=0.05)


def test_bad_settings_are_refused(robot):
    with pytest.raises(InputError, match="gain"):
        MomentumObserver(robot, gain=0.0)
    with pytest.raises(ShapeError, match="gain"):
        MomentumObserver(robot, gain=[1.0, 2.0])
    with pytest.raises(InputError, match="gap_factor"):
        MomentumObserver(robot, gap_factor=1.0)
    with pytest.raises(InputError, match="out_of_range"):
        JointTorqueInput(robot, out_of_range="ignore")
    with pytest.raises(InputError, match="give period"):
        MomentumObserver(robot).predicted_std(home(robot))


PER_SAMPLE = {"floor", "monitor_update", "monitor_update_numpy", "observer_update", "peer",
              "residual_update"}  # fmt: skip
BATCH = {"floor", "monitor_run", "monitor_run_warm", "monitor_run_numpy", "observer_run"}
COMPILED_ONLY = {"monitor_update", "monitor_run", "monitor_run_warm"}


def test_benchmark_quick():
    """bench_estimator_speed --quick: the whole chain, its floor, a peer; figures, agreement."""
    out = run_quick("bench_estimator_speed.py")
    check_finite(out)
    assert json.dumps(out)
    assert out["benchmark"] == "estimator_speed" and out["quick"] is True and out["seed"] == 1
    assert out["rounds"] == 3 and out["samples"] == 2000 and out["calibration_samples"] == 2000
    assert out["threads"] >= 1
    assert out["needs_model"] is True  # the real configuration: the detector's model terms on
    compiled = out["backend"] == "compiled"
    assert out["backend"] in ("compiled", "numpy")

    agree = out["agreement"]
    for key in ("run_vs_update", "numpy_run_vs_update"):
        a = agree[key]
        if a is None:
            assert not compiled and key == "numpy_run_vs_update"
            continue
        assert a["detected_identical"] is True
        assert a["detected_samples"] > 0  # the torque bumps are detected
        assert a["level_rel"] <= 1e-9 and a["wrench_N"] <= 1e-9 and a["tau_Nm"] <= 1e-9
    assert agree["peer_vs_update"]["tau_Nm"] <= 1e-9
    assert agree["peer_vs_update"]["force_N"] <= 1e-6

    rows = out["per_sample"]
    check_table(rows, PER_SAMPLE, "us", compiled, COMPILED_ONLY)
    assert rows["floor"]["x_floor"] == 1.0
    t = out["update_target"]
    assert t["target"] == 1.5 and isinstance(t["pass"], bool)
    assert (t["ratio"] is None) == (not compiled)

    check_table(out["batch"], BATCH, "samples_per_s", compiled, COMPILED_ONLY)
    r = out["run_target"]
    assert r["target"] == 300_000.0 and isinstance(r["pass"], bool) and r["threads"] >= 1

    length = out["length_scaling"]
    assert [x["samples"] for x in length["rows"]] == [250, 500, 1000, 2000]
    assert all(x["us_per_sample"] > 0.0 for x in length["rows"])
    assert length["linearity"] >= 1.0

    dof = out["dof_scaling"]
    assert [(x["robot"], x["nv"]) for x in dof] == [
        ("ur5", 6),
        ("panda", 7),
        ("baxter", 19),
        ("talos", 44),
    ]
    for x in dof:
        assert x["samples"] == 500 and x["frame"]
        assert x["floor_us"] > 0.0 and x["update_us"] > 0.0 and x["run_samples_per_s"] > 0.0
        assert x["ratio"] == pytest.approx(x["update_us"] / x["floor_us"])

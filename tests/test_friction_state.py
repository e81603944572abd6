"""Friction at standstill (``friction="band"`` / ``"stick"``): the stick state and its std.

Analytic checks of :class:`StandstillFriction` (intervals, the play operator, the blend onto the
sliding model), the estimators' wiring (default unchanged bit for bit, refused samples keep the
state, reset forgets it, the std low-pass) and, through the benchmark's quick mode, the MuJoCo
twin with Dahl stiction: the stated std covers the error (spread of z in 0.7–1.3) and the
standstill error falls where the state is known.
"""

import math

import numpy as np
import pytest

from benchutil import run_quick
from forcesense.errors import InputError
from forcesense.robot import load_robot
from forcesense.robot.drive import DriveModel
from forcesense.sensorless.estimation import (
    FRICTION_MODES,
    InverseDynamicsResidual,
    JointSample,
    JointTorqueInput,
    MomentumObserver,
    StandstillFriction,
)
from forcesense.sensorless.estimation.friction_state import DEFAULT_PRESLIDING

FC, FV, K, VE = 2.0, 0.5, 3.0, 0.01


def drive1(stribeck=None):
    return DriveModel(("j",), [K], [FC], [FV], stribeck=stribeck,
                      v_stribeck=None if stribeck is None else [0.1], v_eps=VE)  # fmt: skip


def step(f, i, q, dq):
    tau = f.propose(np.array([i]), np.array([q]), np.array([dq]))
    f.accept()
    return float(tau[0]), float(f.std[0])


def test_unknown_state_is_the_whole_band():
    f = StandstillFriction(drive1(), "stick")
    tau, std = step(f, 1.0, 0.3, 0.0)
    assert tau == pytest.approx(K * 1.0)  # mean of [−f_c, f_c] is 0
    assert std == pytest.approx(FC / math.sqrt(3.0))
    assert f.rho[0] == 0.0


def test_after_sliding_the_friction_is_held_on_the_side_of_the_motion():
    d = DEFAULT_PRESLIDING
    for sign in (1.0, -1.0):
        f = StandstillFriction(drive1(), "stick")
        q = 0.0
        for _ in range(10):  # slide at 0.5 rad/s, 1 ms steps: 5 mm... past d_p
            q += sign * 0.5e-3
            tau, std = step(f, 0.0, q, sign * 0.5)
        assert f.rho[0] == pytest.approx(sign)
        # sliding: exactly the drive model's friction, no friction std
        assert tau == pytest.approx(-float(drive1().friction([sign * 0.5])[0]))
        assert std == 0.0
        # at rest: uniform on sign·[0, f_c]: mean sign·f_c/2, std f_c/√12
        tau, std = step(f, 0.0, q, 0.0)
        assert tau == pytest.approx(-sign * FC / 2)
        assert std == pytest.approx(FC / math.sqrt(12.0))
        # a move back by half the presliding range: ρ = sign·(1 − 0.5·... ) inside the play
        tau, std = step(f, 0.0, q - sign * 0.5 * d, 0.0)
        rho = sign * 0.5
        assert f.rho[0] == pytest.approx(rho)
        a, b = max(rho - 1, -1) * FC, min(rho + 1, 1) * FC
        assert tau == pytest.approx(-(a + b) / 2)
        assert std == pytest.approx((b - a) / math.sqrt(12.0))


def test_the_blend_between_rest_and_sliding():
    f = StandstillFriction(drive1(), "stick")
    q = 0.0
    for _ in range(10):
        q += 0.5e-3
        step(f, 0.0, q, 0.5)
    # ρ = 1; at 2·v_ε the weight is 1/2: halfway between the rest mean and τ_f(q̇)
    tau, std = step(f, 0.0, q, 2 * VE)
    slide = float(drive1().friction([2 * VE])[0])
    assert tau == pytest.approx(-(0.5 * slide + 0.5 * FC / 2))
    assert std == pytest.approx(0.5 * FC / math.sqrt(12.0))
    # below v_ε: at rest (no smooth-sign friction from creep or noise)
    tau, _ = step(f, 0.0, q, 0.9 * VE)
    assert tau == pytest.approx(-FC / 2)


def test_band_keeps_the_smooth_estimate_and_adds_the_band():
    drive = drive1(stribeck=[2.5])
    f = StandstillFriction(drive, "band")
    for dq in (0.0, 0.004, 0.02, -0.3):
        tau, std = step(f, 1.0, 0.0, dq)
        assert tau == pytest.approx(K - float(drive.friction([dq])[0]))
        # the band is the breakaway level f_s = 2.5 N·m
        assert std == pytest.approx((1 - abs(math.tanh(dq / VE))) * 2.5 / math.sqrt(3.0))


def test_bad_options_raise():
    robot = load_robot("panda")
    with pytest.raises(InputError, match="friction must be one of"):
        JointTorqueInput(robot, drive=DriveModel(robot.joint_names, 1.0, 0.5, 0.1),
                         friction="lugre")  # fmt: skip
    with pytest.raises(InputError, match="give a DriveModel"):
        JointTorqueInput(robot, friction="stick")
    with pytest.raises(InputError, match="presliding"):
        JointTorqueInput(robot, drive=DriveModel(robot.joint_names, 1.0, 0.5, 0.1),
                         friction="stick", presliding=0.0)  # fmt: skip
    with pytest.raises(InputError, match="'band' or 'stick'"):
        StandstillFriction(drive1(), "smooth")
    assert FRICTION_MODES == ("smooth", "band", "stick")


# ------------------------------------------------------------------------ the estimators
@pytest.fixture(scope="module")
def robot():
    return load_robot("panda")


@pytest.fixture(scope="module")
def drive(robot):
    return DriveModel(robot.joint_names, 5.0, 0.8, 0.2)


def samples(robot, n=400, seed=0):
    rng = np.random.default_rng(seed)
    q0 = 0.5 * (robot.model.lowerPositionLimit + robot.model.upperPositionLimit)
    t = np.arange(n) * 1e-3
    dq = np.where((t < 0.2)[:, None], 0.3, 0.0) * np.ones(robot.nv)
    q = q0 + np.cumsum(dq, axis=0) * 1e-3
    cur = rng.normal(0.0, 0.1, (n, robot.nv))
    return [JointSample(t[k], q[k], dq[k], None, cur[k]) for k in range(n)]


@pytest.mark.parametrize("Est", [MomentumObserver, InverseDynamicsResidual])
def test_smooth_default_is_unchanged_and_has_no_friction_std(robot, drive, Est):
    a = Est(robot, JointTorqueInput(robot, drive=drive))
    b = Est(robot, JointTorqueInput(robot, drive=drive, friction="smooth"))
    for s in samples(robot, 100):
        ea, eb = a.update(s), b.update(s)
        assert np.array_equal(ea.tau_ext, eb.tau_ext) and ea.std is None and eb.std is None


@pytest.mark.parametrize("Est", [MomentumObserver, InverseDynamicsResidual])
def test_stick_estimate_std_and_state(robot, drive, Est):
    inputs = JointTorqueInput(robot, drive=drive, friction="stick", current_noise=0.01)
    est = Est(robot, inputs)
    ss = samples(robot)
    out = [est.update(s) for s in ss]
    # after 0.2 s sliding in +q̇ and 0.2 s at rest, ρ = +1 and the std has settled to
    # √(noise² + (f_c/√12)²) (its low-pass settles as e^{−t/τ}, τ = settle_time/3)
    assert np.allclose(est._fstate.rho, 1.0)
    noise = est.predicted_std(ss[-1].q)
    assert np.allclose(out[-1].std, np.hypot(noise, 0.8 / math.sqrt(12.0)), rtol=1e-3)
    # against the smooth model: at rest the held friction f_c/2 is subtracted from k·i, so
    # the joint torque is f_c/2 lower and τ_ext (= model − τ) f_c/2 higher
    smooth = Est(robot, JointTorqueInput(robot, drive=drive, current_noise=0.01))
    ref = [smooth.update(s) for s in ss]
    assert np.allclose(out[-1].tau_ext - ref[-1].tau_ext, 0.8 / 2, atol=1e-4)
    # run() is the same numbers; reset() forgets the state
    series = est.run(JointSampleRecording(robot, ss))
    assert np.allclose(series.tau_ext[-1], out[-1].tau_ext)
    est.reset()
    assert np.all(est._fstate.rho == 0.0)


def JointSampleRecording(robot, ss):
    from forcesense.recording import Recording

    return Recording(t=np.array([s.t for s in ss]), q=np.array([s.q for s in ss]),
                     dq=np.array([s.dq for s in ss]), current=np.array([s.current for s in ss]),
                     joint_names=robot.joint_names)  # fmt: skip


def test_a_refused_sample_leaves_the_stick_state(robot, drive):
    inputs = JointTorqueInput(robot, drive=drive, friction="stick", out_of_range="raise")
    est = MomentumObserver(robot, inputs)
    ss = samples(robot, 250)
    for s in ss:
        est.update(s)
    rho, y = est._fstate.rho.copy(), est._fstate._y.copy()
    bad = ss[-1]
    huge = JointSample(bad.t + 1e-3, bad.q - 0.01, -np.ones(robot.nv), None,
                       np.full(robot.nv, 1e6))  # fmt: skip
    with pytest.raises(InputError):
        est.update(huge)
    assert np.array_equal(est._fstate.rho, rho) and np.array_equal(est._fstate._y, y)


# ------------------------------------------------------------------------ the twin
def test_twin_with_stiction_std_covers_the_error_and_the_rest_error_falls():
    out = run_quick("bench_standstill_friction.py")
    assert all(out["verdict"].values()), out["verdict"]
    for key, row in out["table"].items():
        if key.startswith("stiction"):
            st, sm = row["stick"], row["smooth"]
            assert 0.7 <= st["z_std_all"] <= 1.3, (key, st)
            assert st["err_rest_over_fc"] < 0.75 * sm["err_rest_over_fc"], (key, st, sm)
            assert st["z_over_3"] < 0.02, (key, st)
            # the smooth model's noise-only std does not cover friction at rest
            assert sm["z_std_rest"] > 5.0, (key, sm)
        else:  # no stiction: the default smooth model is right, its std covers its error
            assert 0.7 <= row["smooth"]["z_std_all"] <= 1.3, (key, row["smooth"])


def test_replay_and_the_cli_pass_the_friction_model(robot, drive, tmp_path):
    """``ReplayOptions(friction=)`` and ``forcesense estimate --friction`` reach the estimator."""
    from forcesense.cli.main import main
    from forcesense.recording import Recording
    from forcesense.sensorless import ContactMonitor
    from forcesense.sensorless.replay import ReplayOptions, replay

    ss = samples(robot, 300)
    rec = Recording(np.array([s.t for s in ss]), robot.joint_names, np.array([s.q for s in ss]),
                    np.array([s.dq for s in ss]), current=np.array([s.current for s in ss]),
                    robot="panda")  # fmt: skip
    logs = {}
    for mode in ("smooth", "stick"):
        logs[mode], _ = replay(rec, robot, drive=drive, options=ReplayOptions(friction=mode))
        by_hand = ContactMonitor(MomentumObserver(robot, JointTorqueInput(
            robot, drive=drive, current_noise=0.01, friction=mode))).run(rec)  # fmt: skip
        np.testing.assert_allclose(logs[mode].estimates.tau_ext, by_hand.estimates.tau_ext,
                                   rtol=0, atol=1e-12)  # fmt: skip
    rest = slice(250, 300)  # at rest after sliding in +q̇: the stick state shifts the estimate
    assert np.abs(logs["stick"].estimates.tau_ext[rest] - logs["smooth"].estimates.tau_ext[rest]
                  ).max() > 0.1  # fmt: skip
    rec.save(tmp_path / "rec.npz")
    drive.save(tmp_path / "drive.json")
    for mode in ("smooth", "stick"):
        out = tmp_path / f"{mode}.npz"
        code = main(["estimate", str(tmp_path / "rec.npz"), "--drive", str(tmp_path / "drive.json"),
                     "--friction", mode, "--no-reference", "-o", str(out)])  # fmt: skip
        assert code in (0, None)
        with np.load(out) as z:
            got = np.column_stack([z[f"tau_ext_{name}"] for name in robot.joint_names])
        np.testing.assert_allclose(got, logs[mode].estimates.tau_ext, rtol=0, atol=1e-9)

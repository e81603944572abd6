"""The sensorless tare on the MuJoCo twin with model mismatch: the static push's force error
before and after, no tare during a contact, no output jump, the offset model after a move,
reset, the replay and CLI options, and bad input."""

import json

import numpy as np
import pytest

from forcesense.cli.main import main
from forcesense.errors import InputError
from forcesense.io.table import read_table
from forcesense.robot import load_robot
from forcesense.sensorless import (
    ContactMonitor,
    ContactWrenchEstimator,
    JointTorqueInput,
    MomentumObserver,
    ReplayOptions,
    SensorlessTare,
    TareSettings,
    replay,
)
from forcesense.sensorless.estimation.samples import samples_of
from forcesense.sim import JointReference, ModelMismatch, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home

POINT = np.array([0.0, 0.0, 0.06])  # on panda_link7's axis [m]
FORCE = np.array([8.0, -5.0, 3.0])  # world axes [N]
SEEDS = (0, 1, 2, 3)  # ±5 % link masses, 5 mm CoMs (ModelMismatch.random)
SUITE = SensorSuite(torque_noise=0.05, encoder_counts=2**18)


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", load_meshes=False)


def push_recording(robot, seed, start, duration=2.0):
    """A hold at home with the seed's mismatch, a push on link 7 from ``start`` for 0.8 s."""
    push = ScriptedForce("panda_link7", POINT, FORCE, Push(start, 0.8, 0.1))
    return simulate(robot, duration=duration, reference=JointReference.hold(home(robot)),
                    sensors=SUITE, mismatch=ModelMismatch.random(robot, seed=seed),
                    contacts=[push], seed=seed)  # fmt: skip


@pytest.fixture(scope="module")
def late(panda):
    """Quiet hold 0–1.2 s, then the push (one recording per mismatch seed)."""
    return {s: push_recording(panda, s, 1.2) for s in SEEDS}


def monitor(robot, settings=None, tare=True):
    obs = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05))
    cwe = ContactWrenchEstimator(robot, "panda_link7", POINT, "force", torque_noise=0.05)
    return ContactMonitor(obs, contact=cwe,
                          tare=SensorlessTare(robot, settings) if tare else None)  # fmt: skip


def rmse(err):
    return float(np.sqrt(np.mean(np.sum(np.square(err), axis=1))))


def test_auto_tare_takes_the_static_push_error_below_0_2_N(panda, late):
    before, after = [], []
    for rec in late.values():
        hold = (rec.t > 1.4) & (rec.t < 1.9)
        raw = monitor(panda, tare=False).run(rec).wrench[hold, :3] - FORCE
        mon = monitor(panda, TareSettings(auto=True))
        tared = mon.run(rec).wrench[hold, :3] - FORCE
        # tared at rest only: every tare before the push's onset (1.2 s)
        assert mon.tare_model.tare_times and max(mon.tare_model.tare_times) < 1.2
        before.append(rmse(raw) ** 2)
        after.append(rmse(tared) ** 2)
    before_n, after_n = np.sqrt(np.mean(before)), np.sqrt(np.mean(after))
    assert before_n > 1.0  # the mismatch's error (≈ 1.6 N over these seeds)
    assert after_n < 0.2  # ≈ 0.09 N: the noise and the observer's lag
    assert max(after) < 0.2**2


def test_an_explicit_interval_and_a_manual_tare_do_the_same(panda, late):
    rec = late[1]
    hold = (rec.t > 1.4) & (rec.t < 1.9)
    mon = monitor(panda, TareSettings(interval=(0.4, 1.0)))
    log = mon.run(rec)  # offline: tared from the start
    assert rmse(log.wrench[hold, :3] - FORCE) < 0.2
    assert rmse(log.wrench[(rec.t > 0.3) & (rec.t < 1.1), :3]) < 0.15  # ≈ 0 before the push
    man = monitor(panda)
    for s in samples_of(rec):
        st = man.update(s)
        if abs(s.t - 1.0) < 5e-4:
            man.tare()  # on the last quiet_time (0.5 s)
        if s.t > 1.4 and s.t < 1.9:
            assert np.linalg.norm(st.wrench.vector[:3] - FORCE) < 0.5
    stream = monitor(panda, TareSettings(interval=(0.4, 1.0)))  # streaming: tared at t1
    for s in samples_of(rec):
        st = stream.update(s)
        if s.t > 1.4 and s.t < 1.9:
            assert np.linalg.norm(st.wrench.vector[:3] - FORCE) < 0.5
    assert stream.tare_model.tare_times == [pytest.approx(1.001)]
    np.testing.assert_allclose(stream.tare_model.parameters, mon.tare_model.parameters,
                               atol=1e-12)  # fmt: skip
    # the same offset as the interval's (both on ≈ 0.5 s at the same pose)
    np.testing.assert_allclose(man.tare_model.offset(rec.q[-1]), mon.tare_model.offset(rec.q[-1]),
                               atol=0.02)  # fmt: skip


def test_a_push_already_there_is_never_tared_away(panda):
    rec = push_recording(panda, 1, 0.3, duration=1.4)  # the push starts before any quiet time
    untared = monitor(panda, tare=False).run(rec)
    mon = monitor(panda, TareSettings(auto=True))
    log = mon.run(rec)
    assert mon.tare_model.tare_times == []
    # (without a tare, run() takes the batch paths: the same numbers to rounding)
    np.testing.assert_allclose(log.wrench, untared.wrench, rtol=1e-12, atol=1e-12)
    hold = (rec.t > 0.5) & (rec.t < 1.0)
    assert rmse(log.wrench[hold, :3] - FORCE) < 3.0  # the push is seen (error = the model's)


def test_no_jump_at_a_tare(panda, late):
    rec = late[1]
    quiet = (rec.t > 0.3) & (rec.t < 1.15)
    raw = monitor(panda, tare=False).run(rec).wrench[quiet, :3]
    mon = monitor(panda, TareSettings(auto=True))
    tared = mon.run(rec).wrench[quiet, :3]
    noise_step = np.max(np.abs(np.diff(raw, axis=0)))
    assert np.max(np.abs(np.diff(tared, axis=0))) < 1.5 * noise_step  # ≈ 0.03 N each
    # without the ramp the same tare jumps by the whole offset (≈ 2 N)
    hard = monitor(panda, TareSettings(auto=True, ramp_time=0.0)).run(rec).wrench[quiet, :3]
    assert np.max(np.abs(np.diff(hard, axis=0))) > 20 * noise_step


def test_the_offset_follows_gravity_better_than_a_constant_one(panda):
    """Tared at home, then held at another pose: the stored δπ̂ beats a constant joint offset."""
    q0 = home(panda)
    q1 = q0 + np.array([0.3, 0.25, -0.2, 0.3, 0.2, -0.3, 0.2])
    ours, constant, untared = [], [], []
    for seed in SEEDS:
        mm = ModelMismatch.random(panda, seed=seed)
        mean = []
        for q in (q0, q1):
            rec = simulate(panda, duration=1.0, reference=JointReference.hold(q), sensors=SUITE,
                           mismatch=mm, seed=seed)  # fmt: skip
            tau = MomentumObserver(panda, JointTorqueInput(panda, torque_noise=0.05)).run(rec)
            k = rec.t > 0.4
            mean.append((rec.q[k].mean(axis=0), tau.tau_ext[k].mean(axis=0)))
        tare = SensorlessTare(panda)
        tare.tare_from(*mean[0], ramp=False)
        np.testing.assert_allclose(tare.offset(mean[0][0]), mean[0][1], atol=1e-3)  # exact at q0
        ours.append(np.mean((mean[1][1] - tare.offset(mean[1][0])) ** 2))
        constant.append(np.mean((mean[1][1] - mean[0][1]) ** 2))
        untared.append(np.mean(mean[1][1] ** 2))
    ours_n, const_n, raw_n = (float(np.sqrt(np.mean(v))) for v in (ours, constant, untared))
    assert ours_n < 0.75 * const_n  # ≈ 0.033 against 0.052 N·m
    assert ours_n < 0.2 * raw_n  # the untared error at q1 ≈ 0.25 N·m


def test_reset_forgets_every_tare(panda, late):
    mon = monitor(panda, TareSettings(auto=True))
    mon.run(late[1])
    assert np.any(mon.tare_model.parameters != 0) and mon.tare_model.tare_times
    mon.reset()
    assert np.all(mon.tare_model.parameters == 0) and mon.tare_model.tare_times == []
    np.testing.assert_array_equal(mon.tare_model.offset(home(panda)), 0.0)
    with pytest.raises(InputError, match="needs valid estimates"):
        mon.tare()  # nothing seen since the reset
    with pytest.raises(InputError, match="no tare"):
        monitor(panda, tare=False).tare()
    # a monitor with a tare that never tares gives the numbers of one without
    rec = late[0]
    np.testing.assert_allclose(monitor(panda).run(rec).wrench,
                               monitor(panda, tare=False).run(rec).wrench, rtol=1e-12,
                               atol=1e-12)  # fmt: skip


def test_bad_tare_input(panda, late):
    with pytest.raises(InputError, match="T0 < T1"):
        TareSettings.parse("1.0:0.5")
    with pytest.raises(InputError, match="auto, none or T0:T1"):
        TareSettings.parse("sometimes")
    assert TareSettings.parse("none") is None and TareSettings.parse("auto").auto
    assert TareSettings.parse(" 0.2 : 0.8 ").interval == (0.2, 0.8)
    rec = late[0]
    with pytest.raises(InputError, match="not inside the recording"):
        monitor(panda, TareSettings(interval=(1.5, 3.0))).run(rec)
    with pytest.raises(InputError, match="not inside the recording"):
        replay(rec, panda, options=ReplayOptions(tare="-1:0.5"))
    with pytest.raises(InputError, match="still settling"):
        monitor(panda, TareSettings(interval=(0.0, 0.005))).run(rec)


def test_replay_and_the_cli_tare(panda, late, tmp_path, capsys):
    rec = late[1]
    hold = (rec.t > 1.4) & (rec.t < 1.9)
    truth = np.where(rec.contacts[0].active[:, None], rec.contacts[0].force_in_world, 0.0)
    log, _ = replay(rec, panda, options=ReplayOptions(frame="panda_link7", tare="auto"))
    assert log.estimates.tau_ext.shape == rec.q.shape
    path = tmp_path / "push.npz"
    rec.save(path)
    errs = {}
    for spec in ("none", "auto", "0.4:1.0"):
        out = tmp_path / f"est_{spec.replace(':', '_')}.csv"
        assert main(["estimate", str(path), "--tare", spec, "-o", str(out), "--json"]) == 0
        json.loads(capsys.readouterr().out)
        table = read_table(out, allow_nan=True)
        # the end-effector wrench (6 unknowns on 7 joints): the force only is compared
        f = np.stack([table[f"wrench_f{a}"] for a in "xyz"], axis=1)
        errs[spec] = rmse(f[hold] - truth[hold])
    assert errs["auto"] < 0.5 * errs["none"] and errs["0.4:1.0"] < 0.5 * errs["none"]
    assert main(["estimate", str(path), "--tare", "2:1"]) == 2
    assert "T0 < T1" in capsys.readouterr().err


def test_a_slowly_growing_contact_is_not_absorbed_past_the_level(panda):
    """Synthetic samples at rest: τ̂_ext = model error + a contact growing 0.1 N·m/s on
    joint 4, slower than the automatic tares follow; the offset stops at the contact level."""
    settings = TareSettings(auto=True)
    tare = SensorlessTare(panda, settings)
    q, dq = home(panda), np.zeros(panda.nv)
    error = np.array([0.0, 0.5, 0.0, -0.4, 0.1, 0.05, 0.0])  # a model error [N·m]
    g = np.abs(panda.gravity(q))
    level = settings.level_base + settings.level_gravity * g
    out = None
    for k in range(6000):  # 60 s at 100 Hz, the contact from 5 s on
        t = 0.01 * k
        tau = error.copy()
        tau[3] += 0.1 * max(t - 5.0, 0.0)
        out = tare.correct(t, q, dq, tau)
        assert np.all(np.abs(tare.offset(q)) <= level + 0.35)  # one window's steady band
    assert len(tare.tare_times) > 10  # it kept taring while below the level
    assert out[3] > error[3] + 5.5 - level[3] - 0.35  # the contact shows (5.5 N·m applied)


def test_the_replay_says_when_it_tared(panda, late):
    _, s = replay(late[1], panda, options=ReplayOptions(tare="auto"))
    assert any(n.startswith("τ_ext tared at 0.") for n in s.notes)
    _, s = replay(late[1], panda, options=ReplayOptions(tare="0.4:1.0"))
    assert "τ_ext tared on 0.4:1 s (from the start)" in s.notes
    moving = simulate(panda, duration=0.6, sensors=SUITE, seed=0,
                      reference=JointReference.sinusoid(home(panda), 0.2, 0.5))  # fmt: skip
    _, s = replay(moving, panda, options=ReplayOptions(tare="auto"))
    assert any("not tared" in n for n in s.notes)

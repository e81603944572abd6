"""One sign convention end to end, and references compared, never skipped (issue 16, items 1, 3).

The twin pushes the Panda's hand with a known force (world axes); ``forcesense estimate``'s
CSV must hold that force, with its sign, in world axes. An F/T reading logged in a frame that
is no URDF frame must be mounted (``--ft-mount`` or a mapping's ``[mounts.<stream>]``) or
declined (``--no-reference``); a mount that is no signed rotation is refused before any file
is written. On the real UR5 subset the controller's ``log_tcp_force``, negated by its mount,
agrees in sign with the F/T sensor.
"""

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from forcesense.cli.main import main
from forcesense.errors import InputError
from forcesense.io.logs import bundled_mapping, read_log
from forcesense.io.logs.mapping import mapping_from_dict
from forcesense.io.logs.mount import WrenchMount, mount_recording, parse_mount
from forcesense.io.table import read_table
from forcesense.recording import Recording
from forcesense.robot import load_robot
from forcesense.robot.drive import DriveModel
from forcesense.sensorless.reference import force_error_table, quiet_interval
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home
from forcesense.spatial import Wrench, make_transform

FORCE = np.array([5.0, -4.0, -7.0])  # on the hand, world axes [N]: the environment's push
NO10 = Path(__file__).parent / "data" / "ur5_kkufieta" / "Movement_No10_Standstill_ForceSensor_Fx"
R_SENSOR = Rotation.from_euler("xyz", [0.3, -0.5, 1.1]).as_matrix()  # R_tcp_sensor


@pytest.fixture(scope="module")
def twin(tmp_path_factory):
    robot = load_robot("panda", load_meshes=False)
    d = tmp_path_factory.mktemp("ref")
    push = ScriptedForce("panda_hand_tcp", np.zeros(3), FORCE, Push(1.0, 0.8, 0.1))
    rec = simulate(robot, duration=2.2, reference=JointReference.hold(home(robot)),
                   sensors=SensorSuite(torque_noise=0.05, ft_frame="panda_hand_tcp"),
                   contacts=[push], seed=11)  # fmt: skip
    rec.save(d / "push.npz")
    # the same reading logged by a sensor turned R_SENSOR on the TCP that reads the reaction
    w = np.asarray(rec.wrench)
    w_sensor = -np.hstack([w[:, :3] @ R_SENSOR, w[:, 3:] @ R_SENSOR])  # R_SENSOR.T @ w, negated
    odd = dataclasses.replace(rec, wrench=w_sensor, ft_frame="my_sensor")
    odd.save(d / "odd.npz")
    return robot, rec, d


def test_the_csv_holds_the_pushing_force_in_world_axes(twin, tmp_path, capsys):
    robot, rec, d = twin
    out = tmp_path / "est.csv"
    assert main(["estimate", str(d / "push.npz"), "-o", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)["recordings"][0]
    table = read_table(out, allow_nan=True)
    t = np.asarray(table["t"])
    np.testing.assert_allclose(t, rec.t, atol=1e-12)  # the recording's clock
    mid = (t > 1.4) & (t < 1.75)
    f = np.column_stack([table[f"wrench_f{a}"] for a in "xyz"])[mid].mean(axis=0)
    # sign and frame: the environment's force, world axes (the hand's axes are turned
    # against the world's at home, so a frame mix-up or a sign flip is off by > 8 N)
    np.testing.assert_allclose(f, FORCE, atol=0.3)
    R = robot.frame_pose(rec.q[0], "panda_hand_tcp")[:3, :3]
    assert np.linalg.norm(R.T @ FORCE - FORCE) > 8.0
    before = (t > 0.3) & (t < 0.9)
    f0 = np.column_stack([table[f"wrench_f{a}"] for a in "xyz"])[before].mean(axis=0)
    assert np.linalg.norm(f0) < 0.3  # no push, no force
    ref = s["reference"]
    assert ref["samples"]["contact"] > 0.3 * len(rec)
    assert ref["errors"]["forcesense"]["tared"]["contact"]["norm"] < 1.0
    assert "controller" not in ref["errors"]  # a .npz has no controller estimate


def test_a_reference_in_an_unknown_frame_is_an_error_naming_the_fix(twin, tmp_path, capsys):
    d = twin[2]
    out = tmp_path / "est.csv"
    assert main(["estimate", str(d / "odd.npz"), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "my_sensor" in err and "--ft-mount" in err and "--no-reference" in err
    assert not out.exists()  # no partial file
    assert main(["estimate", str(d / "odd.npz"), "-o", str(out), "--no-reference", "--json"]) == 0
    assert "reference" not in json.loads(capsys.readouterr().out)["recordings"][0]
    assert out.exists()


def test_a_signed_rotated_mount_recovers_the_reference(twin, capsys):
    d = twin[2]
    rot = ",".join(f"{v:.15g}" for v in R_SENSOR.ravel())
    mount = f"parent=panda_hand_tcp rotation={rot} sign=-1"
    assert main(["estimate", str(d / "odd.npz"), "--ft-mount", mount, "--json"]) == 0
    odd = json.loads(capsys.readouterr().out)["recordings"][0]["reference"]
    assert main(["estimate", str(d / "push.npz"), "--json"]) == 0
    ok = json.loads(capsys.readouterr().out)["recordings"][0]["reference"]
    for kind in ("tared", "as_estimated"):
        for sel in ("all", "contact"):
            assert odd["errors"]["forcesense"][kind][sel]["norm"] == pytest.approx(
                ok["errors"]["forcesense"][kind][sel]["norm"], rel=1e-6, abs=1e-9
            )
    # the same matrix given as det −1 (−R), sign +1: the same map
    neg = ",".join(f"{v:.15g}" for v in (-R_SENSOR).ravel())
    assert main(["estimate", str(d / "odd.npz"), "--ft-mount",
                 f"parent=panda_hand_tcp rotation={neg}", "--json"]) == 0  # fmt: skip
    neg_ref = json.loads(capsys.readouterr().out)["recordings"][0]["reference"]
    assert neg_ref["errors"] == odd["errors"]


@pytest.mark.parametrize("mount, field", [
    ("parent=panda_hand_tcp rotation=1,0,0,0,2,0,0,0,1", "rotation"),
    ("parent=panda_hand_tcp rotation=1,0,0,0,1,0", "rotation"),
    ("parent=panda_hand_tcp sign=2", "sign"),
    ("rotation=1,0,0,0,1,0,0,0,1", "parent"),
    ("parent=panda_hand_tcp shift=1", "unknown keys"),
])  # fmt: skip
def test_bad_mounts_are_refused_before_any_file(twin, tmp_path, capsys, mount, field):
    d = twin[2]
    out, png = tmp_path / "est.csv", tmp_path / "r.png"
    code = main(["estimate", str(d / "odd.npz"), "--ft-mount", mount, "-o", str(out),
                 "--report", str(png)])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert field in err and "--ft-mount" in err
    assert not out.exists() and not png.exists()


def test_mount_maps_force_and_moment_with_a_lever():
    p = np.array([0.01, -0.02, 0.05])
    m = WrenchMount("tool0", R_SENSOR, p, sign=-1)
    w = np.array([[1.0, 2.0, -3.0, 0.1, -0.2, 0.3]])
    # the same through the library's frame change of the negated wrench
    expect = Wrench.from_vector(-w[0], frame="sensor").in_frame(make_transform(R_SENSOR, p),
                                                                  "tool0")  # fmt: skip
    np.testing.assert_allclose(m.apply(w)[0], expect.vector, atol=1e-12)
    np.testing.assert_allclose(m.apply(w[:, :3])[0], -R_SENSOR @ w[0, :3], atol=1e-12)
    assert parse_mount("tool0").parent == "tool0" and parse_mount("tool0").sign == 1.0
    with pytest.raises(InputError, match="not a rotation"):
        WrenchMount("tool0", np.diag([1.0, 1.0, 1.1]))


def test_mapping_mounts_round_trip_and_refuse_non_wrench_streams():
    m = bundled_mapping("ur5_kkufieta")
    assert m.mounts["tcp_wrench"].sign == -1.0 and m.mounts["tcp_wrench"].parent == "base"
    assert m.mounts["ft"].parent == "tool0"
    assert mapping_from_dict(tomllib.loads(m.to_toml())) == m
    d = tomllib.loads(m.to_toml())
    d["mounts"]["q"] = {"parent": "tool0"}
    with pytest.raises(InputError, match=r"mounts\.q.*wrench stream"):
        mapping_from_dict(d)
    d = tomllib.loads(m.to_toml())
    d["mounts"]["ft"]["rotation"] = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]
    with pytest.raises(InputError, match=r"\[mounts\.ft\]: rotation is not a rotation"):
        mapping_from_dict(d)


def test_read_log_mounts_the_ft_sensor():
    rec = read_log(NO10, "ur5_kkufieta")
    assert rec.ft_frame == "tool0" and rec.metadata["ft_mount"]["sensor_frame"] == "ft_sensor"
    raw = read_log(NO10, dataclasses.replace(bundled_mapping("ur5_kkufieta"), mounts={}))
    np.testing.assert_allclose(rec.wrench, raw.wrench)  # the identity mount, sign +1
    with pytest.raises(InputError, match="no F/T reading"):
        mount_recording(dataclasses.replace(raw, wrench=None), WrenchMount("tool0"))


def test_quiet_interval_and_error_table_on_a_known_signal():
    t = np.arange(0.0, 3.0, 0.01)
    ref = np.tile([1.0, -2.0, 0.5], (len(t), 1))  # the bias
    push = (t > 1.5) & (t < 2.5)
    ref[push] += [0.0, 0.0, 10.0]
    t0, t1, thr = quiet_interval(t, ref)
    assert t0 == 0.0 and t1 == pytest.approx(1.26, abs=0.011) and thr == 1.0
    est = np.where(push[:, None], np.array([0.0, 0.0, 10.0]), 0.0) + np.array(
        [0.3, 0.0, 0.0]
    )  # a 0.3 N offset
    R = np.tile(np.eye(3), (len(t), 1, 1))
    ctrl = -est  # a controller of the opposite sign: far off
    tab = force_error_table(t, est, np.ones(len(t), bool), ref, R, controller_world=ctrl)
    e = tab["errors"]
    assert tab["samples"]["contact"] == push.sum()
    assert e["forcesense"]["tared"]["contact"]["norm"] == pytest.approx(0.0, abs=1e-12)
    assert e["forcesense"]["as_estimated"]["all"]["norm"] == pytest.approx(0.3)
    assert e["controller"]["tared"]["contact"]["norm"] == pytest.approx(20.0)
    assert not tab["reference_constant"]
    flat = force_error_table(t, est, np.ones(len(t), bool), np.zeros((len(t), 3)), R)
    assert flat["reference_constant"] and flat["samples"]["contact"] == 0
    assert flat["errors"]["forcesense"]["as_estimated"]["all"]["norm"] == pytest.approx(
        np.sqrt(np.mean(np.sum(est**2, axis=1)))
    )  # the phantom force
    with pytest.raises(InputError, match="no contact-free interval"):
        quiet_interval(t, np.where((t > 0.3)[:, None], ref + np.array([0, 0, 10.0]), ref))


def test_real_ur5_controller_estimate_is_scored_in_our_sign(tmp_path, capsys):
    """UR's log_tcp_force, negated by its mount, agrees with the F/T sensor (measured 12.35 N
    RMS on the contact samples, tared); as logged it would be off by 32.2 N."""
    robot = load_robot("ur5", load_meshes=False)
    nv = robot.nv
    drive = DriveModel(robot.joint_names, np.full(nv, 10.0), np.zeros(nv), np.zeros(nv))
    drive.save(tmp_path / "drive.json")
    png = tmp_path / "r.png"
    assert main(["estimate", str(NO10), "--map", "ur5_kkufieta", "--robot", "ur5", "--drive",
                 str(tmp_path / "drive.json"), "--json", "--report", str(png)]) == 0  # fmt: skip
    s = json.loads(capsys.readouterr().out)["recordings"][0]
    ref = s["reference"]
    assert ref["samples"]["contact"] == 134
    ur = ref["errors"]["controller"]["tared"]["contact"]
    assert 11.0 < ur["norm"] < 13.5  # measured 12.35 N; with UR's own sign 32.2 N
    assert "ratio" in ref and png.exists()


def test_a_bag_mapping_mounts_its_ft_topic(tmp_path):
    from forcesense.io.bags import (
        BagMapping,
        TopicSpec,
        bag_mapping_from_dict,
        read_bag,
        write_recording_bag,
    )

    rng = np.random.default_rng(3)
    n = 200
    t = np.arange(n) / 500.0
    rec = Recording(t, ("j0", "j1"), rng.normal(size=(n, 2)), rng.normal(size=(n, 2)),
                    tau=rng.normal(size=(n, 2)), wrench=rng.normal(size=(n, 6)),
                    ft_frame="ft_sensor")  # fmt: skip
    write_recording_bag(tmp_path / "r.mcap", rec)
    mount = WrenchMount("flange", R_SENSOR, [0.0, 0.0, 0.04], sign=-1)
    m = BagMapping((TopicSpec("js", "/joint_states"), TopicSpec("ft", "/ft_sensor/wrench")),
                   mounts={"ft": mount})  # fmt: skip
    back = read_bag(tmp_path / "r.mcap", m)
    assert back.ft_frame == "flange" and back.metadata["ft_mount"]["sensor_frame"] == "ft_sensor"
    np.testing.assert_allclose(back.wrench, mount.apply(rec.wrench), atol=1e-12)
    assert bag_mapping_from_dict(tomllib.loads(m.to_toml())) == m
    with pytest.raises(InputError, match=r"mounts\.fx.*wrench topic"):
        BagMapping((TopicSpec("js", "/joint_states"),), mounts={"fx": mount})

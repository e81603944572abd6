"""``forcesense estimate`` and sensorless.replay over twin recordings with ground truth."""

import json

import numpy as np
import pytest

from forcesense.cli.main import main
from forcesense.io.table import read_table
from forcesense.recording import Recording
from forcesense.robot import load_robot
from forcesense.sensorless.replay import ReplayOptions, replay, thresholds_from
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home

FORCE = np.array([0.0, 6.0, -8.0])  # on the tool, world axes [N]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    robot = load_robot("panda", load_meshes=False)
    d = tmp_path_factory.mktemp("est")
    sensors = SensorSuite(torque_noise=0.05, ft_frame="panda_hand_tcp")
    push = ScriptedForce("panda_hand_tcp", np.zeros(3), FORCE, Push(1.0, 1.0, 0.1))
    rec = simulate(robot, duration=2.5, reference=JointReference.hold(home(robot)),
                   sensors=sensors, contacts=[push], seed=4)  # fmt: skip
    free = simulate(robot, duration=6.0, sensors=sensors, seed=5,
                    reference=JointReference.random_smooth(robot, seed=5))  # fmt: skip
    rec.save(d / "push.npz")
    free.save(d / "free.npz")
    return robot, rec, free, d


def test_replay_matches_the_truth(files):
    robot, rec, free, _ = files
    thr = thresholds_from(free, robot)
    log, s = replay(rec, robot, thresholds=thr, options=ReplayOptions(frame="panda_hand_tcp"))
    assert s.samples == len(rec) and s.signal == "tau" and s.frame == "panda_hand_tcp"
    assert np.all(s.tau_ext_rmse < 0.3)  # observer lag at the push's ramps + noise
    assert s.force_rmse_norm < 1.0  # the tool force against the F/T sensor, both tared
    assert len(s.events) == 1 and 1.0 <= s.events[0]["detected_at"] < 1.2
    mid = (rec.t > 1.4) & (rec.t < 1.9)
    np.testing.assert_allclose(log.wrench[mid, :3].mean(axis=0), FORCE, atol=0.3)


def test_cli_writes_estimates_and_json(files, tmp_path, capsys):
    robot, rec, _, d = files
    out = tmp_path / "est.csv"
    code = main(["estimate", str(d / "push.npz"), "--calibrate", str(d / "free.npz"),
                 "-o", str(out), "--json"])  # fmt: skip
    assert code == 0
    payload = json.loads(capsys.readouterr().out)
    (summary,) = payload["recordings"]
    assert summary["samples"] == len(rec) and len(summary["events"]) == 1
    assert summary["events"][0]["point_in_world"] is not None  # localized on the link meshes
    table = read_table(out, allow_nan=True)
    assert len(table["t"]) == len(rec)
    log, _ = replay(Recording.load(d / "push.npz"), robot)
    np.testing.assert_allclose(table["tau_ext_panda_joint2"], log.estimates.tau_ext[:, 1],
                               rtol=1e-9, atol=1e-9)  # fmt: skip
    assert "wrench_fz" in table and "collision" in table


def test_rrd_and_report(files, tmp_path, capsys):
    d = files[3]
    rrd, png = tmp_path / "push.rrd", tmp_path / "push.png"
    code = main(["estimate", str(d / "push.npz"), "--calibrate", str(d / "free.npz"),
                 "--rrd", str(rrd), "--report", str(png), "--json"])  # fmt: skip
    assert code == 0
    (s,) = json.loads(capsys.readouterr().out)["recordings"]
    assert s["rrd"] == str(rrd) and s["report"] == str(png)
    import matplotlib.image as mpimg
    import rerun as rr

    img = mpimg.imread(png)
    assert img.shape[:2] == (s["report_image"]["height"], s["report_image"]["width"])
    paths = {str(c.entity_path) for c in rr.chunk.RrdReader(rrd).stream()}
    assert any("tau_ext" in p for p in paths) and any(p.startswith("/world/robot") for p in paths)
    assert main(["estimate", str(d / "push.npz"), "--report", str(tmp_path / "r.jpg")]) == 2


def test_several_recordings_in_parallel(files, capsys):
    _, _, _, d = files
    code = main(["estimate", str(d / "push.npz"), str(d / "free.npz"), "--workers", "2",
                 "--json"])  # fmt: skip
    assert code == 0
    names = [s["name"] for s in json.loads(capsys.readouterr().out)["recordings"]]
    assert names == ["push", "free"]


def test_on_a_local_ray_instance(files):
    pytest.importorskip("ray")
    from forcesense.sensorless.replay import replay_many

    _, _, _, d = files
    local = replay_many([d / "push.npz"], "panda", workers=1)
    on_ray = replay_many([d / "push.npz"], "panda", ray_address="local")
    assert on_ray[0]["tau_ext_rms"] == local[0]["tau_ext_rms"]  # same numbers, other engine


def test_a_real_recording_end_to_end(capsys):
    """The README's replay: the real Panda in free motion (tests/data subset), τ_ext near 0."""
    from pathlib import Path

    folder = Path(__file__).parent / "data" / "panda_freespace_cognetti"
    assert main(["estimate", str(folder), "--map", "panda_cognetti", "--robot", "panda",
                 "--json"]) == 0  # fmt: skip
    (s,) = json.loads(capsys.readouterr().out)["recordings"]
    assert s["samples"] == 1500 and s["signal"] == "tau"
    rms = np.array(s["tau_ext_rms"])
    assert np.all(rms < 5.0) and rms[4:].max() < 1.0  # the nominal model's error, no contact


def test_a_libfranka_csv_log_through_a_bundled_mapping(files, tmp_path, capsys):
    """The same push written as franka::logToCSV: the same estimates within CSV precision."""
    from test_log_presets import _write_logtocsv

    robot, rec = files[:2]
    _write_logtocsv(tmp_path / "log.csv", rec)
    assert main(["estimate", str(tmp_path / "log.csv"), "--map", "franka_logtocsv",
                 "--json"]) == 0  # fmt: skip
    (s,) = json.loads(capsys.readouterr().out)["recordings"]
    _, direct = replay(rec, robot)
    assert s["samples"] == len(rec) and s["signal"] == "tau"
    np.testing.assert_allclose(s["tau_ext_rms"], direct.tau_ext_rms, rtol=0.02, atol=0.01)


def test_a_real_ros_bag_in_and_the_estimates_out_as_a_bag(tmp_path, capsys):
    """The UR3 bag cut (tests/data) in, the estimates out as MCAP, read back with rosbags."""
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    data = Path(__file__).parent / "data" / "ur3_bags_aspectum"
    out = tmp_path / "est.mcap"
    csv = tmp_path / "est.csv"
    args = ["estimate", str(data / "id1_cut.bag"), "--map", str(data / "ur3_aspectum.toml")]
    assert main([*args, "-o", str(out), "--json"]) == 0
    (s,) = json.loads(capsys.readouterr().out)["recordings"]
    assert s["samples"] == 700 and s["joint_names"][0] == "shoulder_pan_joint"
    assert main([*args, "-o", str(csv), "--json"]) == 0
    capsys.readouterr()
    table = read_table(csv, allow_nan=True)
    with AnyReader([out]) as reader:
        conns = [c for c in reader.connections if c.topic == "/forcesense/tau_ext"]
        msgs = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(conns)]
    assert len(msgs) == 700 and list(msgs[0].name) == s["joint_names"]
    effort = np.array([m.effort for m in msgs])
    np.testing.assert_allclose(effort[:, 2], table["tau_ext_elbow_joint"], rtol=1e-9, atol=1e-9)


def test_bad_inputs(files, tmp_path, capsys):
    _, _, _, d = files
    assert main(["estimate", str(tmp_path)]) == 2  # a folder without --map
    assert "--map" in capsys.readouterr().err
    (tmp_path / "log.csv").write_text("a,b\n1,2\n")
    assert main(["estimate", str(tmp_path / "log.csv")]) == 2  # a CSV without --map
    assert "--map" in capsys.readouterr().err
    assert main(["estimate", str(d / "push.npz"), "--robot", "ur5"]) == 2
    assert "missing" in capsys.readouterr().err
    assert main(["estimate", str(d / "push.npz"), "-o", str(tmp_path / "x.txt")]) == 2
    assert "ending in .csv" in capsys.readouterr().err
    assert not (tmp_path / "x.txt").exists()


def test_cli_runs_a_learned_estimator_beside_the_observer(files, tmp_path, capsys):
    """--learned: a hybrid τ_ext estimator's columns equal LearnedEstimator.estimate."""
    pytest.importorskip("torch")
    from forcesense.learned import LearnedEstimator, make_training_set, model_based_tau_ext
    from forcesense.learned.features import FeatureSpec
    from forcesense.learned.models import MLPConfig
    from forcesense.learned.train import TrainConfig

    robot, rec, free, d = files
    spec = FeatureSpec.for_recording(free, ("current", "q", "dq"))
    base_free = model_based_tau_ext(robot, [free])
    data = make_training_set([free], spec, "tau_ext", base=base_free)
    half = len(data) // 2
    rows = np.arange(len(data))
    est = LearnedEstimator.fit(data.subset(rows < half), data.subset(rows >= half),
                               model=MLPConfig(hidden=(16,)), config=TrainConfig(epochs=2),
                               n_members=2)  # fmt: skip
    model = est.save(tmp_path / "hybrid.npz")
    out = tmp_path / "est.csv"
    code = main(["estimate", str(d / "push.npz"), "--learned", str(model), "-o", str(out),
                 "--json", "--learned-fallback"])  # fmt: skip
    assert code == 0
    (summary,) = json.loads(capsys.readouterr().out)["recordings"]
    le = summary["learned"]
    assert le["hybrid"] and le["target"] == "tau_ext" and le["rows"] == len(rec)
    assert len(le["rmse"]) == robot.nv and len(le["model_based_rmse"]) == robot.nv
    assert 0.0 <= le["ood_share"] <= 1.0 and le["fallback_share"] == pytest.approx(le["ood_share"])
    want = est.estimate(rec, base=model_based_tau_ext(robot, [rec])[0], on_ood="base")
    table = read_table(out, allow_nan=True)
    np.testing.assert_allclose(table["learned_panda_joint2"], want.value[:, 1], atol=1e-6)
    np.testing.assert_array_equal(table["learned_ood"], want.ood.astype(float))
    # a model of another robot, or --learned with several recordings, is refused
    assert main(["estimate", str(d / "push.npz"), "--learned", str(model), "--robot", "ur5"]) == 2
    assert main(["estimate", str(d / "push.npz"), str(d / "free.npz"), "--learned",
                 str(model)]) == 2  # fmt: skip

"""Loaders of the two real free-space datasets, on the small subsets in tests/data.

The subsets are unmodified excerpts (see tests/data/*/README.md): the UR5 files keep their
original cut-off last lines and unequal row counts; truncated Panda copies are made here.
"""

import shutil
from pathlib import Path

import numpy as np
import pytest

from benchutil import run_quick
from forcesense.io.realdata import (
    PANDA_JOINTS,
    UR5_JOINTS,
    load_panda_cognetti,
    load_ur5_kkufieta,
    read_ur_log,
)
from forcesense.recording import RecordingError
from forcesense.robot.identify import identify_drive
from forcesense.robot.model import load_robot

DATA = Path(__file__).resolve().parent / "data"
UR5 = DATA / "ur5_kkufieta" / "Movement_No9_Singularity_Free_NoDist"
PANDA = DATA / "panda_freespace_cognetti"


def test_subsets_carry_licence_and_attribution():
    for folder in (DATA / "ur5_kkufieta", PANDA):
        assert (folder / "LICENSE").stat().st_size > 1000
        readme = (folder / "README.md").read_text()
        assert "github.com" in readme and "licen" in readme.lower()


def test_joint_names_match_the_bundled_robots():
    assert load_robot("ur5", load_meshes=False).joint_names == UR5_JOINTS
    assert load_robot("panda", load_meshes=False).joint_names == PANDA_JOINTS


def test_ur_log_drops_the_cut_off_last_line():
    # log_qd_actual's last line "..., -0" parses as 7 numbers but has no final newline
    raw = (UR5 / "log_qd_actual.csv").read_text()
    assert not raw.endswith("\n") and raw.rsplit("\n", 1)[1].count(",") == 6
    arr, rep = read_ur_log(UR5 / "log_qd_actual.csv")
    assert rep["truncated_last_line"] is True
    assert len(arr) == raw.count("\n")  # every complete line, not the cut one
    assert arr.shape[1] == 7
    _, rep_q = read_ur_log(UR5 / "log_q_actual.csv")  # last line has 5 fields only
    assert rep_q["truncated_last_line"] and rep_q["malformed_lines"] == []


def test_load_ur5_joins_logs_of_unequal_length():
    rec = load_ur5_kkufieta(UR5)
    rows = {r["file"]: r["rows"] for r in rec.metadata["logs"]}
    assert len(set(rows.values())) == 4  # four different row counts
    assert len(rec) == min(rows.values()) == rec.metadata["joined_rows"]
    assert rec.robot == "ur5" and rec.joint_names == UR5_JOINTS
    assert rec.current is not None and rec.tau_cmd is not None and rec.tau is None
    assert rec.rate == pytest.approx(125.0, rel=1e-3)
    assert rec.t[0] == pytest.approx(15.0)
    # the joined rows carry the values of their own time stamp in every log
    qd, _ = read_ur_log(UR5 / "log_qd_actual.csv")
    i = int(np.searchsorted(qd[:, 0], rec.t[100]))
    assert np.array_equal(rec.dq[100], qd[i, 1:])
    assert rec.metadata["license"] == "Apache-2.0"


def test_ur5_time_join_tolerates_microsecond_offsets(tmp_path):
    # Movement_No1's logs stamp the same sample a few µs apart: shift one log by 5 µs.
    for f in UR5.iterdir():
        shutil.copy(f, tmp_path / f.name)
    lines = (UR5 / "log_i_actual.csv").read_text().split("\n")
    shifted = [f"{float(ln.split(',')[0]) + 5e-6:.6f}," + ln.split(",", 1)[1] for ln in lines[:-1]]
    (tmp_path / "log_i_actual.csv").write_text("\n".join(shifted) + "\n")
    rec = load_ur5_kkufieta(tmp_path)
    assert len(rec) == load_ur5_kkufieta(UR5).metadata["joined_rows"]


def test_ur5_errors(tmp_path):
    with pytest.raises(RecordingError, match="not a folder"):
        load_ur5_kkufieta(tmp_path / "nope")
    shutil.copy(UR5 / "log_q_actual.csv", tmp_path)
    with pytest.raises(RecordingError, match=r"log_qd_actual\.csv is missing"):
        load_ur5_kkufieta(tmp_path)
    lines = (UR5 / "log_qd_actual.csv").read_text().split("\n")[:-1]
    lines[10], lines[11] = lines[11], lines[10]
    (tmp_path / "log_qd_actual.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match="not increasing"):
        load_ur5_kkufieta(tmp_path, current=False, target_torque=False)
    lines = (UR5 / "log_qd_actual.csv").read_text().split("\n")[:-1]
    (tmp_path / "log_qd_actual.csv").write_text("\n".join(["garbage"] * 50 + lines) + "\n")
    with pytest.raises(RecordingError, match="malformed"):
        load_ur5_kkufieta(tmp_path, current=False, target_torque=False)


def test_load_panda():
    rec = load_panda_cognetti(PANDA)
    assert len(rec) == 1500 and rec.robot == "panda" and rec.joint_names == PANDA_JOINTS
    assert rec.tau is not None and rec.current is None
    assert rec.rate == pytest.approx(1000, rel=0.05)
    first = [float(x) for x in (PANDA / "exciting_traj_positions.txt").read_text().split()[:7]]
    assert np.array_equal(rec.q[0], first)
    assert rec.metadata["license"] == "GPL-3.0"


def test_panda_truncated_and_unequal_files(tmp_path):
    for f in PANDA.iterdir():
        shutil.copy(f, tmp_path / f.name)
    tor = (PANDA / "exciting_traj_torques.txt").read_text().split("\n")[:-1]
    # cut the last sample mid-way, and the last value mid-number, without a final newline
    (tmp_path / "exciting_traj_torques.txt").write_text("\n".join(tor[:-3]) + "\n0.12")
    rec = load_panda_cognetti(tmp_path)
    assert len(rec) == 1499
    rep = {r["file"]: r for r in rec.metadata["files"]}["exciting_traj_torques.txt"]
    assert rep["truncated_last_line"] and rep["dropped_values"] == 4
    (tmp_path / "exciting_traj_time.txt").write_text("1\n2\n2\n3\n" * 400)
    with pytest.raises(RecordingError, match="duplicated"):
        load_panda_cognetti(tmp_path)
    (tmp_path / "exciting_traj_velocity.txt").unlink()
    with pytest.raises(RecordingError, match=r"velocity\.txt is missing"):
        load_panda_cognetti(tmp_path)


def test_identification_runs_on_the_subsets():
    ur5 = load_robot("ur5", load_meshes=False)
    rec = load_ur5_kkufieta(UR5)
    ident = identify_drive(
        rec, ur5, joints=UR5_JOINTS[1:3], nominal_gains=np.ones(6), max_gain_rel_std=0.2
    )
    assert 5 < ident.drive.gains[1] < 20 and 5 < ident.drive.gains[2] < 20
    assert ident.drive.coulomb[1] > 0
    panda = load_robot("panda", load_meshes=False)
    prec = load_panda_cognetti(PANDA)
    pid = identify_drive(prec, panda, signal="tau", min_reversals=0, min_velocity_span=0.0)
    assert np.all(pid.drive.gains == 1.0)
    assert pid.evaluate(prec, panda).rmse.shape == (7,)


def test_bench_real_drive_quick():
    out = run_quick("bench_real_drive.py")
    assert out["benchmark"] == "real_drive" and out["quick"] is True
    assert len(out["ur5"]["gains"]) == 6 and any(out["ur5"]["identified"])
    test = next(iter(out["ur5"]["tests"].values()))
    assert len(test["rmse"]) == 6 and len(test["baseline_m_target"]) == 6
    assert len(out["panda"]["residual_no_friction"]) == 7
    assert out["seconds"] < 30
    # The quick figures (tests/data subsets) are deterministic; bounded near today's values so
    # that a sign, unit or frame bug in the identification or the dynamics breaks them.
    # UR5: only the shoulder lift and the elbow are identified, at 11.99 and 8.45 N·m/A (the
    # UR5's are 10-12); their held-out RMSE 3.05 and 2.15 N·m against the model torque, where
    # predicting zero gives 54.8 and 14.6 and gains without friction 27.3 and 10.7.
    ur5 = out["ur5"]
    assert ur5["identified"] == [False, True, True, False, False, False]
    assert 11.0 < ur5["gains"][1] < 13.0 and 7.5 < ur5["gains"][2] < 9.5
    assert ur5["gains_std"][1] < 0.2 and ur5["gains_std"][2] < 0.3  # 0.046, 0.085
    rmse, zero = test["rmse"], test["baseline_zero"]
    assert 2.5 < rmse[1] < 3.6 and 1.8 < rmse[2] < 2.6
    assert rmse[1] < 0.1 * zero[1] and rmse[2] < 0.25 * zero[2]  # 0.056, 0.147 today
    for j in (1, 2):
        assert rmse[j] < 0.5 * test["baseline_no_friction"][j]
    # Panda: the nominal model explains the measured torque on every joint, residual / RMS of
    # τ 0.19-0.92 (mean 0.45); a sign bug in gravity or a frame bug exceeds 1
    rel = np.array(out["panda"]["residual_no_friction"]) / out["panda"]["measured_torque_rms"]
    assert rel.max() < 1.0 and rel.mean() < 0.55

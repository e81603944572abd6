"""The per-signal CSV log loader (forcesense.io.logs) and the real UR5 force benchmark.

Real data: the unmodified Movement_No10 excerpt in tests/data/ur5_kkufieta (see its README);
defects the excerpt does not have (cut-off lines, NaN, backwards stamps) are made in tmp_path.
"""

import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from benchutil import check_finite, run_quick
from forcesense.errors import InputError, UnitError
from forcesense.io.logs import (
    LogMapping,
    StreamSpec,
    align_streams,
    bundled_mapping,
    estimate_clock_offset,
    load_log,
    mapping_from_dict,
    read_log,
    read_mapping_toml,
)
from forcesense.recording import RecordingError

DATA = Path(__file__).resolve().parent / "data" / "ur5_kkufieta"
NO10 = DATA / "Movement_No10_Standstill_ForceSensor_Fx"
JOINTS = ("j1", "j2")


def _mapping(**streams):
    # the synthetic rows below step by 1 time unit: ms, so that 1 kHz is a plausible rate
    return LogMapping(
        tuple(StreamSpec(name, **{"time_unit": "ms", **kw}) for name, kw in streams.items()),
        reference=next(iter(streams)),
        joint_names=JOINTS,
    )


def _write(path, rows, *, cut=None):
    text = "".join(", ".join(f"{v:.6f}" for v in row) + "\n" for row in rows)
    if cut is not None:
        text += cut  # a last line cut off mid-way, no final newline
    path.write_text(text)


# ------------------------------------------------------------------------------ mapping
def test_bundled_mapping_round_trips_through_toml(tmp_path):
    m = bundled_mapping("ur5_kkufieta")
    assert m.reference == "q" and m.robot == "ur5" and len(m.joint_names) == 6
    assert m.stream("ft").start_time_file == "log_force_sensor_start_time.csv"
    assert m.stream("ft").kind == "wrench" and not m.stream("ft").required
    assert m.stream("tcp_wrench").frame == "base"
    path = tmp_path / "copy.toml"
    path.write_text(m.to_toml())
    assert read_mapping_toml(path) == m
    with pytest.raises(InputError, match="bundled"):
        bundled_mapping("nope")


def test_mapping_toml_with_defaults_units_and_patterns(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text(
        """
format = "forcesense-log-mapping"
version = 1
joint_names = ["a", "b"]
reference = "q"
[defaults]
delimiter = ";"
time_unit = "ms"
[streams.q]
file = "pos_*.txt"
kind = "q"
unit = "deg"
columns = [2, 1]
[streams.ft]
file = "ft.txt"
kind = "wrench"
force_unit = "lbf"
torque_unit = "lbf-in"
scale = 2.0
required = false
"""
    )
    m = read_mapping_toml(path)
    q, ft = m.stream("q"), m.stream("ft")
    assert q.delimiter == ";" and q.time_unit == "ms" and q.columns == (2, 1)
    np.testing.assert_allclose(q.unit_factors(2), np.pi / 180)
    np.testing.assert_allclose(ft.unit_factors(6)[[0, 3]], [2 * 4.4482216152605, 2 * 0.11298482902])
    (tmp_path / "pos_001.txt").write_text("0;10;20\n1000;11;21\n")
    s = load_log(tmp_path, m)
    assert set(s) == {"q"}  # the optional F/T file is missing: skipped
    np.testing.assert_allclose(s["q"].t, [0.0, 1.0])
    np.testing.assert_allclose(s["q"].values, np.radians([[20, 10], [21, 11]]))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ('reference = "q"\n[streams.q]\nfile = "a"\nkind = "q"\ncolour = 1\n', "colour"),
        ('[streams.q]\nfile = "a"\nkind = "position"\n', "kind"),
        ('[streams.q]\nfile = "a"\nkind = "q"\nunit = "furlong"\n', "furlong"),
        ('[streams.q]\nfile = "a"\nkind = "q"\ntime_column = 1.5\n', "time_column"),
        ('format = "other"\n[streams.q]\nfile = "a"\nkind = "q"\n', "format"),
        ('version = 9\n[streams.q]\nfile = "a"\nkind = "q"\n', "version"),
        ('reference = "x"\n[streams.q]\nfile = "a"\nkind = "q"\n', "reference"),
        ('[streams.q]\nkind = "q"\n', "file"),
        ('[streams.f]\nfile = "a"\nkind = "wrench"\nunit = "N"\n', "force_unit"),
        ("this is = not toml [", "TOML"),
    ],
)
def test_bad_mappings_are_refused_with_the_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    head = 'joint_names = ["a"]\n' if "joint_names" not in text else ""
    path.write_text(head + text)
    with pytest.raises(InputError, match=match):
        read_mapping_toml(path)


def test_log_and_bag_mappings_share_one_schema_check(tmp_path):
    from forcesense.io.bags import read_bag_mapping_toml

    path = tmp_path / "bad.toml"
    path.write_text('joint_names = ["a"]\n[streams.q]\nfile = "a"\nkind = "q"\nscale = "x"\n')
    with pytest.raises(InputError, match=r"bad\.toml: \[streams\.q\] scale must be a number"):
        read_mapping_toml(path)
    path.write_text('[topics.arm]\ntopic = "/a"\nscale = "x"\n')
    with pytest.raises(InputError, match=r"bad\.toml: \[topics\.arm\] scale must be a number"):
        read_bag_mapping_toml(path)
    for text in ('joint_names = "a"\n', 'robot = 5\njoint_names = ["a"]\n'):
        path.write_text(text + '[streams.q]\nfile = "a"\nkind = "q"\n')
        with pytest.raises(InputError, match=r"bad\.toml: (joint_names|robot) must be"):
            read_mapping_toml(path)


def test_unknown_unit_is_a_unit_error():
    with pytest.raises(UnitError):
        StreamSpec("i", "i.csv", "current", unit="kA")


def test_joint_streams_need_joint_names():
    with pytest.raises(InputError, match="joint_names"):
        mapping_from_dict({"streams": {"q": {"file": "q.csv", "kind": "q"}}})


# ------------------------------------------------------------------------------ reading
def test_real_subset_loads_with_clocks_from_start_files():
    m = bundled_mapping("ur5_kkufieta")
    s = load_log(NO10, m)
    assert {"q", "dq", "current", "tau_cmd", "tcp_wrench", "ft"} <= set(s)
    assert "tool_pose" not in s  # optional and not in the excerpt
    ft, q = s["ft"], s["q"]
    assert ft.report["offset_source"] == "start-time files"
    # log_force_sensor_start_time.csv 1386687253.988850 − start_time.csv 1386687253.99
    assert ft.offset == pytest.approx(-0.00115, abs=1e-6)
    assert ft.report["start_time_resolution"] == pytest.approx(0.01)
    assert q.offset == 0.0 and ft.values.shape == (519, 6) and q.values.shape == (312, 6)
    # repeated rows are kept and counted: every line is a sample
    raw_rows = (NO10 / "log_force_sensor.csv").read_text().count("\n")
    assert ft.report["rows"] == len(ft) == raw_rows
    assert ft.report["repeated_rows"] > 0 and ft.report["dropped_repeats"] == 0
    assert 1 / np.median(np.diff(ft.t)) == pytest.approx(208, rel=0.02)
    assert 1 / np.median(np.diff(q.t)) == pytest.approx(125, rel=1e-6)


def test_truncated_last_line_is_dropped_and_reported(tmp_path):
    shutil.copytree(NO10, tmp_path / "m")
    f = tmp_path / "m" / "log_force_sensor.csv"
    lines = f.read_text().splitlines(keepends=True)
    f.write_text("".join(lines[:-1]) + lines[-1][:25])  # cut the last line mid-number
    s = load_log(tmp_path / "m", bundled_mapping("ur5_kkufieta"))
    assert s["ft"].report["truncated_last_line"] is True
    assert len(s["ft"]) == len(lines) - 1


def test_damaged_end_of_a_real_file_is_cut_off_and_reported(tmp_path):
    shutil.copytree(NO10, tmp_path / "m")
    f = tmp_path / "m" / "log_force_sensor.csv"
    lines = f.read_bytes().splitlines(keepends=True)
    f.write_bytes(b"".join(lines[:400]) + b"\x00" * 64 + b"\n1386687255.1, 0.1\n")  # power loss
    s = load_log(tmp_path / "m", bundled_mapping("ur5_kkufieta"))
    assert len(s["ft"]) == 400 and s["ft"].report["truncated_at_line"] == 401
    a = align_streams(s, reference="q")
    assert "damaged from line 401 on" in a.report.summary()
    assert a.report.streams["ft"].coverage < 0.9 and a.report.streams["q"].problems == []


def test_read_log_reads_the_real_subset_in_one_call():
    rec = read_log(NO10, "ur5_kkufieta")
    # the mapping's [mounts.ft] puts the reading on tool0 (it was "ft_sensor", no URDF frame)
    assert rec.robot == "ur5" and rec.wrench is not None and rec.ft_frame == "tool0"
    ft = rec.metadata["log_report"]["streams"]["ft"]
    assert ft["offset"] == pytest.approx(-0.00115, abs=1e-6)
    assert ft["offset_source"] == "start-time files" and ft["rate"] == pytest.approx(208, rel=0.02)


def test_read_log_is_the_faces_name_and_load_recording_names_it():
    import forcesense.io
    import forcesense.io.logs

    assert forcesense.io.read_log is read_log is forcesense.io.logs.read_log
    for face in (forcesense.io, forcesense.io.logs):
        with pytest.raises(ImportError, match="renamed read_log"):
            face.load_recording  # noqa: B018
    with pytest.raises(ImportError, match="read_log"):
        from forcesense.io import load_recording  # noqa: F401


def test_repeats_can_be_dropped(tmp_path):
    rows = [[0, 1, 2], [1, 1, 2], [2, 1, 2], [3, 5, 6], [4, 5, 7]]
    _write(tmp_path / "q.csv", rows)
    keep = load_log(tmp_path, _mapping(q={"file": "q.csv", "kind": "q"}))["q"]
    drop = load_log(tmp_path, _mapping(q={"file": "q.csv", "kind": "q", "repeats": "drop"}))["q"]
    assert len(keep) == 5 and keep.report["repeated_rows"] == 2
    assert len(drop) == 3 and drop.report["dropped_repeats"] == 2
    np.testing.assert_allclose(drop.t, [0, 3e-3, 4e-3])


@pytest.mark.parametrize(
    ("rows", "cut", "match"),
    [
        ([[0, 1, 2], [1, 1, 2], [0.5, 1, 2]], None, r"line 3: the time stamp goes back"),
        ([[0, 1, 2], [1, 1, 2], [1, 1, 2]], None, r"line 3: the time stamp repeats"),
        ([[0, 1, 2], [1, np.nan, 2]], None, r"line 2, column 1: 'nan'"),
        ([[0, 1, 2], [1, 1, 2]], "2, 1, 2, 3, 4\n3, x, 4\n4, 1, 2\n", r"line 3: not 3 fields"),
    ],
)
def test_bad_files_raise_recording_errors(tmp_path, rows, cut, match):
    _write(tmp_path / "q.csv", rows, cut=cut)
    with pytest.raises(RecordingError, match=match):
        load_log(tmp_path, _mapping(q={"file": "q.csv", "kind": "q"}))


def test_missing_and_ambiguous_files(tmp_path):
    _write(tmp_path / "q1.csv", [[0, 1, 2], [1, 1, 2]])
    with pytest.raises(RecordingError, match=r"no file matches 'dq\.csv'"):
        load_log(tmp_path, _mapping(q={"file": "q1.csv", "kind": "q"},
                                    dq={"file": "dq.csv", "kind": "dq"}))  # fmt: skip
    _write(tmp_path / "q2.csv", [[0, 1, 2], [1, 1, 2]])
    with pytest.raises(RecordingError, match="matches 2 files"):
        load_log(tmp_path, _mapping(q={"file": "q*.csv", "kind": "q"}))
    with pytest.raises(RecordingError, match="not a folder"):
        load_log(tmp_path / "nothing", _mapping(q={"file": "q1.csv", "kind": "q"}))


def test_wrong_column_count_for_the_joints(tmp_path):
    _write(tmp_path / "q.csv", [[0, 1, 2, 3], [1, 1, 2, 3]])
    with pytest.raises(RecordingError, match="3 value columns but the mapping names 2 joints"):
        load_log(tmp_path, _mapping(q={"file": "q.csv", "kind": "q"}))


def test_missing_start_time_files(tmp_path):
    _write(tmp_path / "q.csv", [[0, 1, 2], [1, 1, 2]])
    _write(tmp_path / "ft.csv", [[0, 1, 2, 3], [1, 1, 2, 3]])
    (tmp_path / "start.csv").write_text("100.5\n")
    spec = {"file": "ft.csv", "kind": "wrench", "start_time_file": "ft_start.csv"}
    q = {"file": "q.csv", "kind": "q", "start_time_file": "start.csv"}
    with pytest.raises(RecordingError, match=r"ft_start\.csv"):
        load_log(tmp_path, _mapping(q=q, ft=spec))
    s = load_log(tmp_path, _mapping(q=q, ft={**spec, "required": False, "clock_offset": 0.2}))
    assert s["ft"].offset == 0.2 and "missing" in s["ft"].report["offset_source"]
    (tmp_path / "ft_start.csv").write_text("100.25\n")
    s = load_log(tmp_path, _mapping(q=q, ft=spec))
    assert s["ft"].offset == pytest.approx(-0.25)


# ------------------------------------------------------------------------------ aligning
def test_align_interpolates_and_reports_gaps(tmp_path):
    t = np.arange(0.0, 1.0, 0.01)
    _write(tmp_path / "q.csv", np.column_stack([t, t, 2 * t]))
    tf = np.r_[np.arange(0.004, 0.5, 0.005), np.arange(0.7, 0.9, 0.005)]  # a gap, an early end
    _write(tmp_path / "ft.csv", np.column_stack([tf, *(k * tf for k in range(1, 7))]))
    m = _mapping(q={"file": "q.csv", "kind": "q", "time_unit": "s"},
                 ft={"file": "ft.csv", "kind": "wrench", "time_unit": "s"})  # fmt: skip
    a = align_streams(load_log(tmp_path, m), reference="q")
    ok = a.valid["ft"]
    np.testing.assert_allclose(a.values["ft"][ok, 2], 3 * t[ok], atol=1e-5)
    assert np.all(np.isnan(a.values["ft"][~ok]))
    assert not ok[0] and ok[1]  # before the first F/T sample (4 ms > a quarter interval)
    assert not np.any(ok[(t > 0.5) & (t < 0.7)]) and not np.any(ok[t > 0.9])
    starts = [g[0] for g in a.gaps["ft"]]
    assert any(abs(s - 0.499) < 1e-3 for s in starts) and a.gaps["q"] == ()


def test_to_recording_needs_q_and_dq_and_keeps_valid_samples():
    m = bundled_mapping("ur5_kkufieta")
    a = align_streams(load_log(NO10, m), reference="q")
    rec = a.to_recording(m.joint_names, robot="ur5")
    assert rec.current is not None and rec.tau_cmd is not None and rec.wrench is not None
    assert rec.ft_frame == "ft_sensor" and len(rec) == int(a.all_valid(
        ["q", "dq", "current", "tau_cmd", "ft"]).sum())  # fmt: skip
    assert rec.metadata["clock_offsets"]["ft"] == pytest.approx(-0.00115, abs=1e-6)
    with pytest.raises(RecordingError, match="needs a dq stream"):
        a.to_recording(m.joint_names, streams=["q", "current"])


def test_clock_offset_by_cross_correlation_recovers_a_known_shift():
    rng = np.random.default_rng(3)
    t_ref = np.arange(0.0, 6.0, 0.008)  # 125 Hz
    push = lambda t: 40 * np.exp(-(((t - 2.0) / 0.3) ** 2)) + 25 * np.exp(-(((t - 4.1) / 0.2) ** 2))  # noqa: E731
    x_ref = push(t_ref) + rng.normal(0, 0.3, len(t_ref))
    true = 0.0123  # the stream's clock runs 12.3 ms behind: add it to its stamps
    t_s = np.arange(0.0, 6.0, 0.0048)  # 208 Hz on its own clock
    x_s = push(t_s + true) + rng.normal(0, 0.3, len(t_s))
    est = estimate_clock_offset(t_ref, x_ref, t_s, x_s, initial=0.0, max_lag=0.1)
    assert est.offset == pytest.approx(true, abs=5e-4)
    assert est.correlation > 0.95 and est.refinement == est.offset
    with pytest.raises(InputError, match="constant"):
        estimate_clock_offset(t_ref, np.ones_like(t_ref), t_s, x_s)


def test_align_streams_estimates_an_offset_from_a_match_signal():
    m = bundled_mapping("ur5_kkufieta")
    s = load_log(NO10, m)
    base = align_streams(s, reference="q", names=["ft"])
    f = base.values["ft"][:, :3]
    sig = np.linalg.norm(np.where(base.valid["ft"][:, None], f, f[base.valid["ft"]][0]) -
                         np.median(f[base.valid["ft"]], axis=0), axis=1)  # fmt: skip
    shifted = {**s, "ft": s["ft"].with_offset(s["ft"].offset + 0.03)}  # a wrong clock
    a = align_streams(shifted, reference="q", names=["ft"], match={"ft": sig}, max_lag=0.1)
    assert a.offsets["ft"] == pytest.approx(s["ft"].offset, abs=2e-3)
    assert a.offset_estimates["ft"].refinement == pytest.approx(-0.03, abs=2e-3)


def test_align_refuses_unknown_streams():
    s = load_log(NO10, bundled_mapping("ur5_kkufieta"), streams=["q", "ft"])
    assert set(s) == {"q", "ft"}
    with pytest.raises(InputError, match="no stream"):
        align_streams(s, reference="q", names=["dq"])


# ------------------------------------------------------------------------------ benchmark
def test_benchmark_quick():
    out = run_quick("bench_real_ur5_force.py")
    check_finite(out["rmse"])
    assert out["quick"] is True and out["test"] == "Movement_No10_Standstill_ForceSensor_Fx"
    rows = out["rmse"]["all"]
    for key in ("forcesense (tared)", "UR log_tcp_force (tared)", "forcesense (as estimated)"):
        assert len(rows[key]["axes"]) == 3 and rows[key]["vector"] >= 0
    assert out["clock"]["offset_from_start_files_s"] == pytest.approx(-0.00115, abs=1e-6)
    frame = out["frames"]["vs log_tcp_force"]
    R = np.array(frame["R_flange_sensor"])
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert "message" in frame["sign_report"]
    assert set(out["gain_source"]) == {
        "shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
        "wrist_1_joint", "wrist_2_joint", "wrist_3_joint",
    }  # fmt: skip
    # Quick (the tests/data subsets: 262 test samples, 134 in contact). Measured, truth the
    # F/T sensor through the mapping's mount, UR's estimate negated into our convention
    # (issue 16; before, with τ_ext = k·i − RNEA, UR as logged and a frame fitted to it on the
    # test movement: 7.04 / 8.48 / 10.03 / 7.06 / 9.82 N): forcesense tared 7.42 N RMS
    # against the F/T sensor (error vector), the UR's own log_tcp_force 8.84 N; as they come
    # 10.37 N (the nominal model's static offset); the identified model 7.43 N; in contact
    # 10.35 N. A sign or frame bug in the Jacobian, the gains or the sensor's mount is far
    # off these.
    assert out["contact_samples"] == 134 and out["samples"] == 262
    ours, ur = rows["forcesense (tared)"]["vector"], rows["UR log_tcp_force (tared)"]["vector"]
    assert 6.0 < ours < 8.0 and ours < ur
    assert 8.0 < ur < 9.0  # the UR's own estimate, independent of forcesense
    assert 9.0 < rows["forcesense (as estimated)"]["vector"] < 11.0
    assert 6.0 < rows["forcesense, identified model (tared)"]["vector"] < 8.0
    assert 8.5 < out["rmse"]["contact"]["forcesense (tared)"]["vector"] < 11.0
    # identified gains: shoulder lift 11.70 N·m/A, elbow 9.16 (the others take the controller's
    # ratio, 10.2-10.7); the frame fitted on the test movement (a diagnostic) sits 7.8° off
    # the nominal mounting; the hand pushes the tool towards the flange: the environment's
    # force on the robot along the flange's -z (-0.999)
    gains = out["gains"]
    assert 11.0 < gains[1] < 12.5 and 8.5 < gains[2] < 10.0
    assert all(9.5 < g < 11.5 for g in (gains[0], *gains[3:]))
    assert frame["tilt_from_nominal_deg"] < 10.0
    assert frame["push_in_flange"][2] < -0.99
    assert out["ft_mount"]["parent"] == "tool0" and out["ft_mount"]["sign"] == 1


def test_mapping_toml_file_is_valid_toml():
    from importlib.resources import files

    text = files("forcesense.io").joinpath("mappings", "ur5_kkufieta.toml").read_text()
    assert tomllib.loads(text)["format"] == "forcesense-log-mapping"

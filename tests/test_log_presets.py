"""The bundled robot-log layouts (libfranka, franka_ros, UR RTDE, KUKA FRI), clocks and bad input.

Each layout test writes a known recording in the layout's exact shape (header names, delimiter,
number format and time unit of the writer named in the mapping), reads it back through the
bundled mapping and checks the values within the file's precision.
"""

import csv
import dataclasses
import io

import numpy as np
import pytest

from forcesense.errors import ForcesenseError, InputError
from forcesense.io.logs import (
    LogMapping,
    StreamSpec,
    align_streams,
    bundled_mapping,
    bundled_mappings,
    load_log,
    read_log,
    read_mapping_toml,
)
from forcesense.recording import Recording, RecordingError

UR = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
      "wrist_2_joint", "wrist_3_joint")  # fmt: skip
PANDA = tuple(f"panda_joint{k}" for k in range(1, 8))
KUKA = tuple(f"A{k}" for k in range(1, 8))
PRESETS = ("ur_rtde", "franka_logtocsv", "franka_rostopic", "franka_generic", "kuka_fri")


def _push(t, t0=0.6, width=0.12):
    """A contact force profile [N]: a smooth push and release."""
    return 30 * np.exp(-(((t - t0) / width) ** 2)) + 12 * np.exp(-(((t - 1.3) / 0.08) ** 2))


def _truth(joints, t, seed=0):
    """A known recording: smooth joint motion, torques, currents and a contact wrench."""
    rng = np.random.default_rng(seed)
    nv = len(joints)
    w = 2 * np.pi * rng.uniform(0.3, 1.2, nv)
    ph = rng.uniform(0, np.pi, nv)
    q = 0.6 * np.sin(np.outer(t - t[0], w) + ph)
    dq = 0.6 * w * np.cos(np.outer(t - t[0], w) + ph)
    tau = 4.0 * np.sin(np.outer(t - t[0], 0.5 * w) + 1.0) + np.arange(nv)
    f = _push(t - t[0])
    wrench = np.column_stack([0.3 * f, -0.5 * f, f - 2.0, 0.01 * f, 0.02 * f, -0.005 * f])
    return Recording(t, joints, q, dq, tau=tau, current=0.25 * tau, tau_cmd=tau + 0.1,
                     wrench=wrench)  # fmt: skip


def _close(a, b, rtol):
    np.testing.assert_allclose(a, b, rtol=rtol, atol=rtol * np.max(np.abs(b)) * 1e-3)


def _g6(v):
    """A C++ stream's default output of a double: 6 significant digits."""
    return f"{v:.6g}"


# ------------------------------------------------------------------------------ writers
def _write_ur_record_py(path, rec):
    """UR's RTDE_Python_Client_Library record.py: CSVWriter, space-separated, names X_j."""
    recipe = [("timestamp", 1), ("target_q", 6), ("target_qd", 6), ("target_current", 6),
              ("target_moment", 6), ("actual_q", 6), ("actual_qd", 6), ("actual_current", 6),
              ("joint_control_output", 6), ("actual_TCP_pose", 6), ("actual_TCP_force", 6),
              ("robot_mode", 1), ("joint_mode", 6), ("actual_tool_accelerometer", 3),
              ("speed_scaling", 1)]  # fmt: skip
    header = [n if k == 1 else f"{n}_{j}" for n, k in recipe for j in range(k)]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, delimiter=" ")
        w.writerow(header)
        for i in range(len(rec)):
            w.writerow([rec.t[i], *rec.q[i], *rec.dq[i], *rec.current[i], *rec.tau_cmd[i],
                        *rec.q[i], *rec.dq[i], *rec.current[i], *rec.current[i], *np.zeros(6),
                        *rec.wrench[i], 7, *[1] * 6, 0.0, 9.81, 0.0, 1.0])  # fmt: skip
    return header


def _write_ur_rtde_recording(path, rec, duplicate_row=None):
    """SDU ur_rtde's startFileRecording: comma-separated, std::fixed with 6 decimals."""
    fields = ["timestamp", "target_q", "actual_q", "actual_qd", "actual_current", "target_moment",
              "actual_TCP_force", "runtime_state"]  # fmt: skip
    cols = {"timestamp": rec.t[:, None], "target_q": rec.q, "actual_q": rec.q,
            "actual_qd": rec.dq, "actual_current": rec.current, "target_moment": rec.tau_cmd,
            "actual_TCP_force": rec.wrench,
            "runtime_state": np.full((len(rec), 1), 2.0)}  # fmt: skip
    header = [f if cols[f].shape[1] == 1 else f"{f}_{j}" for f in fields
              for j in range(cols[f].shape[1])]  # fmt: skip
    data = np.hstack([cols[f] for f in fields])
    lines = [",".join(header)]
    for i, row in enumerate(data):
        lines.append(",".join(f"{v:.6f}" for v in row))
        if i == duplicate_row:
            lines.append(lines[-1])  # the recorder wrote one state twice
    path.write_text("\n".join(lines) + "\n")


def _write_logtocsv(path, rec, old=False):
    """libfranka franka::logToCSV: time [ms], state.*[i], cmd.*[i]; 6 significant digits."""
    sep = ", " if old else ","

    def names(n, k):
        return sep.join(f"{n}[{i}]" for i in range(k))

    state = [("state.q", 7), ("state.q_d", 7), ("state.dq", 7), ("state.dq_d", 7),
             ("state.tau_J", 7), ("state.tau_ext_hat_filtered", 7)]  # fmt: skip
    cmd = [("cmd.q_d", 7), ("cmd.dq_d", 7), ("cmd.O_T_EE_d", 16), ("cmd.O_dP_EE_d", 6),
           ("cmd.tau_J_d", 7)]  # fmt: skip
    head = f"time{sep}success_rate{sep}" + ",".join(names(n, k) for n, k in state)
    head += "," + ",".join(names(n, k) for n, k in cmd)
    lines = [head]
    tau_ext = -0.5 * rec.tau
    for i in range(len(rec)):
        vals = [*rec.q[i], *rec.q[i], *rec.dq[i], *rec.dq[i], *rec.tau[i], *tau_ext[i],
                *rec.q[i], *rec.dq[i], *np.eye(4).ravel(), *np.zeros(6),
                *rec.tau_cmd[i]]  # fmt: skip
        ms = round(rec.t[i] * 1000)
        lines.append(f"{ms},1," + ",".join(_g6(v) for v in vals))
    path.write_text("\n".join(lines) + "\n")
    return tau_ext


_FRANKA_STATE = [("cartesian_collision", 6), ("cartesian_contact", 6), ("q", 7), ("q_d", 7),
                 ("dq", 7), ("dq_d", 7), ("theta", 7), ("dtheta", 7), ("tau_J", 7),
                 ("dtau_J", 7), ("tau_J_d", 7), ("K_F_ext_hat_K", 6), ("elbow", 2),
                 ("elbow_d", 2), ("joint_collision", 7), ("joint_contact", 7),
                 ("O_F_ext_hat_K", 6), ("tau_ext_hat_filtered", 7), ("m_ee", 1),
                 ("F_x_Cee", 3), ("I_ee", 9), ("m_load", 1), ("F_x_Cload", 3), ("I_load", 9),
                 ("m_total", 1), ("F_x_Ctotal", 3), ("I_total", 9), ("O_T_EE", 16),
                 ("O_T_EE_d", 16), ("F_T_EE", 16), ("EE_T_K", 16), ("time", 1),
                 ("control_command_success_rate", 1), ("robot_mode", 1)]  # fmt: skip


def _write_rostopic(path, rec):
    """rostopic echo -p of franka_msgs/FrankaState: %time, field.f, field.f0..; ns stamps."""
    header = ["%time", "field.header.seq", "field.header.stamp", "field.header.frame_id"]
    header += [f"field.{n}" if k == 1 else f"field.{n}{i}" for n, k in _FRANKA_STATE
               for i in range(k)]  # fmt: skip
    header += ["field.current_errors.joint_position_limits_violation"]
    ns = np.round(rec.t * 1e9).astype(np.int64)
    src = {"q": rec.q, "dq": rec.dq, "tau_J": rec.tau,
           "dtau_J": np.gradient(rec.tau, rec.t, axis=0), "O_F_ext_hat_K": -rec.wrench,
           "tau_ext_hat_filtered": -0.5 * rec.tau}  # fmt: skip
    lines = [",".join(header)]
    for i in range(len(rec)):
        row = [str(ns[i] + 1500), str(i), str(ns[i]), "panda_link0"]
        for n, k in _FRANKA_STATE:
            v = src[n][i] if n in src else np.full(k, 0.25)
            row += [str(float(x)) for x in np.atleast_1d(v)]
        row.append("0")
        lines.append(",".join(row))
    path.write_text("\n".join(lines) + "\n")
    return src


def _write_pyfri(path, rec, t_sec0=1_712_000_000):
    """lbr-stack/pyfri collect_data: index,time,record_time_nsec,tsec,tnsec,mp*,ip*,mt*,et*,dt."""
    head = ["index", "time", "record_time_nsec", "tsec", "tnsec"]
    for p in ("mp", "ip", "mt", "et"):
        head += [f"{p}{k}" for k in range(1, 8)]
    lines = [",".join([*head, "dt"])]
    tau_ext = 0.1 * rec.tau - 0.3
    for i in range(len(rec)):
        ns_total = round((rec.t[i] - rec.t[0]) * 1e9) + 250_000_000
        tsec, tnsec = t_sec0 + ns_total // 1_000_000_000, ns_total % 1_000_000_000
        vals = [*rec.q[i], *rec.q[i], *rec.tau[i], *tau_ext[i]]
        lines.append(",".join([str(i), _g6(i * 0.001), str(1_712_000_000_000_000_000 + i),
                               str(tsec), str(tnsec), *map(_g6, vals), "0.001"]))  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return tau_ext, t_sec0 + 0.25 - rec.t[0]


# ------------------------------------------------------------------------------ layouts
def test_bundled_presets_are_listed_and_round_trip_through_toml(tmp_path):
    have = bundled_mappings()
    assert set(PRESETS) | {"ur5_kkufieta"} <= set(have)
    for name in PRESETS:
        m = bundled_mapping(name)
        assert m.single_file == "*.csv" and m.stream(m.reference).kind == "q"
        assert all(s.description for s in m.streams), name  # every column says what it is
        assert m.metadata["source"] and m.metadata["clock"]
        path = tmp_path / f"{name}.toml"
        path.write_text(m.to_toml())
        assert read_mapping_toml(path) == m


def test_ur_record_py_layout(tmp_path):
    rec = _truth(UR, 1000.0 + np.arange(300) * 0.008)  # CB3: 125 Hz, controller time [s]
    _write_ur_record_py(tmp_path / "robot_data.csv", rec)
    back = read_log(tmp_path / "robot_data.csv", "ur_rtde")
    np.testing.assert_array_equal(back.t, rec.t)  # repr() of floats: exact
    for f in ("q", "dq", "current", "tau_cmd"):
        np.testing.assert_array_equal(getattr(back, f), getattr(rec, f))
    assert back.joint_names == UR and back.tau is None and back.wrench is None
    s = load_log(tmp_path / "robot_data.csv", bundled_mapping("ur_rtde"))
    np.testing.assert_array_equal(s["tcp_wrench"].values, rec.wrench)
    assert s["q"].report["columns"][0] == "actual_q_0" and "ft_raw" not in s  # optional


def test_ur_rtde_start_file_recording_layout_drops_a_doubled_state(tmp_path):
    rec = _truth(UR, np.arange(400) * 0.002)  # e-Series: 500 Hz
    _write_ur_rtde_recording(tmp_path / "log.csv", rec, duplicate_row=57)
    m = bundled_mapping("ur_rtde")
    s = load_log(tmp_path / "log.csv", m)
    assert s["q"].report["duplicate_lines"] == [60]  # header, then rows 0..57, then the copy
    back = align_streams(s, reference="q").to_recording(m.joint_names)
    np.testing.assert_allclose(back.t, rec.t, atol=5e-7)
    for f in ("q", "dq", "current", "tau_cmd"):
        np.testing.assert_allclose(getattr(back, f), getattr(rec, f), atol=5.1e-7)
    assert back.metadata["log_report"]["streams"]["q"]["duplicate_lines"] == [60]


@pytest.mark.parametrize("old", [False, True])
def test_franka_logtocsv_layout(tmp_path, old):
    rec = _truth(PANDA, 5.0 + np.arange(500) * 0.001)  # 1 kHz, integer ms
    tau_ext = _write_logtocsv(tmp_path / "log.csv", rec, old=old)
    back = read_log(tmp_path / "log.csv", "franka_logtocsv")
    np.testing.assert_allclose(back.t, rec.t, rtol=0, atol=1e-12)
    for f in ("q", "dq", "tau"):
        _close(getattr(back, f), getattr(rec, f), 6e-6)
    assert back.robot == "panda" and back.current is None
    s = load_log(tmp_path / "log.csv", bundled_mapping("franka_logtocsv"))
    _close(s["tau_ext_ref"].values, tau_ext, 6e-6)
    _close(s["cmd_tau_J_d"].values, rec.tau_cmd, 6e-6)
    assert s["q"].report["columns"][:2] == ["state.q[0]", "state.q[1]"]


def test_franka_rostopic_layout(tmp_path):
    rec = _truth(PANDA, 1_700_000_000.0 + np.arange(400) * 0.001)
    src = _write_rostopic(tmp_path / "franka_states.csv", rec)
    m = bundled_mapping("franka_rostopic")
    s = load_log(tmp_path / "franka_states.csv", m)
    np.testing.assert_allclose(s["q"].t_file, rec.t, rtol=0, atol=5e-7)  # ns stamps
    np.testing.assert_array_equal(s["q"].values, rec.q)  # str(float): exact
    np.testing.assert_array_equal(s["tau"].values, rec.tau)
    np.testing.assert_array_equal(s["dtau"].values, src["dtau_J"])
    np.testing.assert_array_equal(s["tau_ext_ref"].values, src["tau_ext_hat_filtered"])
    np.testing.assert_array_equal(s["tcp_wrench"].values, -rec.wrench)
    assert s["tcp_wrench"].spec.frame == "panda_link0"
    assert s["robot_time"].values[0, 0] == 0.25  # field.time, not field.header.stamp
    back = align_streams(s, reference="q").to_recording(m.joint_names)
    np.testing.assert_array_equal(back.dq, rec.dq)


def test_franka_generic_layouts_with_prefixes_and_one_based_names(tmp_path):
    rec = _truth(PANDA, np.arange(300) * 0.001)
    # a python logger: "time" [s], robot_q_0 ..., comma-separated
    cols = {"q": rec.q, "dq": rec.dq, "tau_J": rec.tau, "O_F_ext_hat_K": -rec.wrench}
    head = ["time"] + [f"robot_{n}_{i}" for n, v in cols.items() for i in range(v.shape[1])]
    data = np.column_stack([rec.t, *cols.values()])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(head), comments="", fmt="%.17g")
    (tmp_path / "a.csv").write_text(buf.getvalue())
    a = read_log(tmp_path / "a.csv", "franka_generic")
    np.testing.assert_array_equal(a.q, rec.q)
    np.testing.assert_array_equal(a.tau, rec.tau)
    # another: tab-separated, "timestamp", 1-based q1..q7 without a prefix
    head = ["timestamp"] + [f"{n}{i}" for n in ("q", "dq") for i in range(1, 8)]
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([rec.t, rec.q, rec.dq]), delimiter="\t",
               header="\t".join(head), comments="", fmt="%.17g")  # fmt: skip
    (tmp_path / "b.csv").write_text(buf.getvalue())
    b = read_log(tmp_path / "b.csv", "franka_generic")
    np.testing.assert_array_equal(b.dq, rec.dq)
    s = load_log(tmp_path / "b.csv", bundled_mapping("franka_generic"))
    assert s["q"].report["columns"][0] == "q1" and "tau" not in s


def test_kuka_fri_pyfri_layout_differentiates_q(tmp_path):
    rec = _truth(KUKA, 2.0 + np.arange(1500) * 0.001)
    tau_ext, shift = _write_pyfri(tmp_path / "fri.csv", rec)
    back = read_log(tmp_path / "fri.csv", "kuka_fri")
    np.testing.assert_allclose(back.t, rec.t + shift, rtol=0, atol=1e-6)  # tsec + tnsec
    _close(back.q, rec.q, 6e-6)
    _close(back.tau, rec.tau, 6e-6)
    # no velocities in FRI: central differences of the 6-digit q
    np.testing.assert_allclose(back.dq[1:-1], rec.dq[1:-1], atol=0.01)
    np.testing.assert_allclose(back.dq[[0, -1]], rec.dq[[0, -1]], atol=0.05)
    assert back.metadata["dq"] == "central difference of q (dq_from_q)"
    s = load_log(tmp_path / "fri.csv", bundled_mapping("kuka_fri"))
    _close(s["tau_ext_ref"].values, tau_ext, 6e-6)
    with pytest.raises(RecordingError, match="dq_from_q"):
        read_log(tmp_path / "fri.csv", "kuka_fri", dq_from_q=False)


def test_custom_toml_mapping_for_a_layout_of_ones_own(tmp_path):
    rec = _truth(UR, np.arange(200) * 0.004)
    data = np.column_stack([rec.t * 1e3, np.degrees(rec.q), np.degrees(rec.dq), rec.wrench])
    head = "t_ms;" + ";".join([*(f"J{k}" for k in range(1, 7)), *(f"V{k}" for k in range(1, 7)),
                               "Fx", "Fy", "Fz", "Mx", "My", "Mz"])  # fmt: skip
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=";", header=head, comments="", fmt="%.12g")
    (tmp_path / "mine.csv").write_text(buf.getvalue())
    (tmp_path / "mine.toml").write_text(
        """format = "forcesense-log-mapping"
version = 1
name = "mine"
joint_names = ["a", "b", "c", "d", "e", "f"]
reference = "q"
[defaults]
file = "mine.csv"
delimiter = ";"
time_column = "t_ms"
time_unit = "ms"
[streams.q]
kind = "q"
pattern = "J{j}"
unit = "deg"
[streams.dq]
kind = "dq"
pattern = "V{j}"
unit = "deg"
[streams.ft]
kind = "wrench"
columns = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"]
frame = "sensor"
"""
    )
    back = read_log(tmp_path, tmp_path / "mine.toml")
    np.testing.assert_allclose(back.q, rec.q, rtol=1e-10)
    np.testing.assert_allclose(back.wrench, rec.wrench, rtol=1e-10, atol=1e-12)
    assert back.ft_frame == "sensor" and back.metadata["mapping"] == "mine"


# ------------------------------------------------------------------------------ clocks
def _ft_log(path, rec, offset, rate=1000.0, drop=None, nan_at=None, seed=1):
    """A separate F/T sensor log on its own clock: file time = controller time − offset."""
    rng = np.random.default_rng(seed)
    tau = np.arange(rec.t[0] - offset, rec.t[-1] - offset, 1 / rate)  # sensor clock
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # sensor axes
    f = np.column_stack([np.interp(tau + offset, rec.t, rec.wrench[:, k]) for k in range(3)])
    f = f @ R.T + rng.normal(0, 0.05, f.shape)
    data = np.column_stack([tau, f, np.zeros((len(tau), 3))])
    keep = np.ones(len(tau), bool)
    if drop is not None:
        keep &= ~((tau + offset > drop[0]) & (tau + offset < drop[1]))
    rows = [",".join(f"{v:.9g}" for v in r) for r in data[keep]]
    if nan_at is not None:
        rows[nan_at] = rows[nan_at].split(",")[0] + ",nan" + ",0" * 5
    path.write_text("t,Fx,Fy,Fz,Tx,Ty,Tz\n" + "\n".join(rows) + "\n")
    return R


FT = LogMapping(
    (StreamSpec("ft", "ft.csv", "wrench", time_column="t",
                columns=("Fx", "Fy", "Fz", "Tx", "Ty", "Tz"), frame="ft_sensor", nan="drop"),),
    reference="ft",
)  # fmt: skip


def test_offset_of_a_second_clock_estimated_from_a_shared_signal(tmp_path):
    rec = _truth(UR, 50.0 + np.arange(1000) * 0.002)  # RTDE at 500 Hz
    _write_ur_rtde_recording(tmp_path / "robot.csv", rec)
    true = 0.0173  # the sensor's clock runs 17.3 ms behind the controller's
    R = _ft_log(tmp_path / "ft.csv", rec, true)
    streams = {**load_log(tmp_path / "robot.csv", bundled_mapping("ur_rtde")),
               **load_log(tmp_path / "ft.csv", FT)}  # fmt: skip
    a = align_streams(streams, reference="q", correlate={"ft": "tcp_wrench"}, max_lag=0.1)
    assert a.offsets["ft"] == pytest.approx(true, abs=5e-4)
    assert a.offset_estimates["ft"].correlation > 0.99
    rep = a.report.streams["ft"]
    assert rep.offset_source == "cross-correlation" and rep.rate == pytest.approx(1000)
    ok = a.valid["ft"]
    np.testing.assert_allclose(a.values["ft"][ok, :3], rec.wrench[ok, :3] @ R.T, atol=0.3)
    # given instead of estimated: the same time base, the sensor's values where it covers it
    b = align_streams(streams, reference="q", offsets={"ft": true})
    np.testing.assert_allclose(b.values["ft"][ok, :3], rec.wrench[ok, :3] @ R.T, atol=0.25)
    rec2 = b.to_recording(UR)  # the F/T log ends early: samples it does not cover are left out
    assert rec2.wrench is not None and rec2.ft_frame == "ft_sensor" and len(rec2) == ok.sum()


def test_gaps_duplicates_and_dropped_rows_are_reported(tmp_path):
    rec = _truth(UR, np.arange(1000) * 0.002)
    _write_ur_rtde_recording(tmp_path / "robot.csv", rec, duplicate_row=10)
    _ft_log(tmp_path / "ft.csv", rec, 0.0, drop=(0.8, 0.9), nan_at=300)
    streams = {**load_log(tmp_path / "robot.csv", bundled_mapping("ur_rtde")),
               **load_log(tmp_path / "ft.csv", FT)}  # fmt: skip
    a = align_streams(streams, reference="q", names=["q", "dq", "ft"])
    rep = a.report
    ft = rep.streams["ft"]
    missing = [g for g in ft.gaps if g.reason == "missing_samples"]
    dropped = [g for g in ft.gaps if g.reason == "dropped_rows"]
    assert len(missing) == 1 and missing[0].missing == pytest.approx(100, abs=2)
    assert missing[0].start == pytest.approx(0.8, abs=2e-3)
    assert len(dropped) == 1 and ft.nan_lines == (302,)  # header, then row 300 on line 302
    t_nan = 0.3  # the dropped row's time: not interpolated across
    assert not a.valid["ft"][np.argmin(np.abs(a.t - t_nan))]
    assert not np.any(a.valid["ft"][(a.t > 0.801) & (a.t < 0.899)])
    assert rep.streams["q"].duplicate_lines == (13,) and not rep.ok
    text = rep.summary()
    assert "gap(s)" in text and "NaN/Inf" in text and "duplicate time stamp" in text
    reasons = {g["reason"] for g in rep.to_dict()["streams"]["ft"]["gaps"]}
    assert {"missing_samples", "dropped_rows"} <= reasons


# ------------------------------------------------------------------------------ bad input
def _rtde_file(tmp_path, n=50, **kw):
    rec = _truth(UR, np.arange(n) * 0.008)
    _write_ur_rtde_recording(tmp_path / "log.csv", rec, **kw)
    return tmp_path / "log.csv", rec


def test_damaged_end_is_cut_off_and_reported(tmp_path):
    path, rec = _rtde_file(tmp_path)
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[:41]) + b"\x00" * 300 + b"\n" + b"\xff\xfe garbage\n")
    s = load_log(path, bundled_mapping("ur_rtde"))
    assert len(s["q"]) == 40 and s["q"].report["truncated_at_line"] == 42
    np.testing.assert_allclose(s["q"].values, rec.q[:40], atol=5.1e-7)
    path.write_bytes(b"".join(lines[:41]) + lines[41][:30])  # cut mid-line, no newline
    s = load_log(path, bundled_mapping("ur_rtde"))
    assert len(s["q"]) == 40 and s["q"].report["truncated_last_line"] is True
    a = align_streams(s, reference="q")
    assert "last line cut off" in a.report.summary()


def test_corrupt_line_inside_the_file_names_the_line(tmp_path):
    path, _ = _rtde_file(tmp_path)
    lines = path.read_text().splitlines()
    lines[20] = lines[20][:40]  # a line with too few fields, followed by good lines
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"line 21: not 38 fields"):
        load_log(path, bundled_mapping("ur_rtde"))
    m = bundled_mapping("ur_rtde").with_streams(max_bad_fraction=0.05)
    assert load_log(path, m)["q"].report["malformed_lines"] == [21]


def test_missing_columns_list_the_ones_present(tmp_path):
    path, _ = _rtde_file(tmp_path)
    text = path.read_text().replace("actual_qd_", "qd_")
    path.write_text(text)
    with pytest.raises(RecordingError, match=r"it has the columns: timestamp, target_q_0") as e:
        load_log(path, bundled_mapping("ur_rtde"))
    assert "actual_qd_{i}" in str(e.value) and isinstance(e.value, ForcesenseError)
    text = text.replace("actual_current_", "i_").replace("qd_", "actual_qd_")
    path.write_text(text)
    assert "current" not in load_log(path, bundled_mapping("ur_rtde"))  # optional: skipped


def test_non_monotonic_and_nan_cells(tmp_path):
    path, _ = _rtde_file(tmp_path)
    lines = path.read_text().splitlines()
    good = list(lines)
    lines[30], lines[31] = lines[31], lines[30]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"line 32: the time stamp goes back"):
        load_log(path, bundled_mapping("ur_rtde"))
    cells = good[12].split(",")
    cells[9] = "nan"  # actual_q_2
    good[12] = ",".join(cells)
    path.write_text("\n".join(good) + "\n")
    with pytest.raises(RecordingError, match=r"line 13, column actual_q_2: 'nan'.*nan = \"drop\""):
        load_log(path, bundled_mapping("ur_rtde"))
    cells[9] = "0.1"
    cells[3] = "nan"  # target_q_2: a column the mapping reads as an optional 'other' stream
    good[12] = ",".join(cells)
    path.write_text("\n".join(good) + "\n")
    s = load_log(path, bundled_mapping("ur_rtde"), streams=["q", "dq"])  # not read: no error
    assert len(s["q"]) == 50


def test_values_implausible_for_the_declared_units(tmp_path):
    path, rec = _rtde_file(tmp_path)
    text = path.read_text().splitlines()
    head, rows = text[0], [r.split(",") for r in text[1:]]
    for r in rows:  # actual_q in degrees although the layout says rad
        for j in range(6):
            r[7 + j] = f"{np.degrees(float(r[7 + j])) + 90:.6f}"
    path.write_text("\n".join([head, *(",".join(r) for r in rows)]) + "\n")
    with pytest.raises(RecordingError, match=r"column actual_q_\d.*not a plausible q.*rad"):
        load_log(path, bundled_mapping("ur_rtde"))
    m = bundled_mapping("ur_rtde")
    fixed = dataclasses.replace(m, streams=tuple(
        dataclasses.replace(s, unit="deg") if s.name == "q" else s for s in m.streams))  # fmt: skip
    np.testing.assert_allclose(load_log(path, fixed)["q"].values, rec.q + np.pi / 2, atol=1e-6)
    # a time column in ms read as seconds: 1 kHz looks like 1 Hz
    rec = _truth(PANDA, np.arange(100) * 0.001)
    head = "time," + ",".join(f"{n}_{i}" for n in ("q", "dq") for i in range(7))
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([rec.t * 1e3, rec.q, rec.dq]), delimiter=",", header=head,
               comments="", fmt="%.10g")  # fmt: skip
    (tmp_path / "ms.csv").write_text(buf.getvalue())
    with pytest.raises(RecordingError, match=r"sampled at 1 Hz.*set time_unit"):
        load_log(tmp_path / "ms.csv", bundled_mapping("franka_generic"))
    s = load_log(
        tmp_path / "ms.csv", bundled_mapping("franka_generic").with_streams(time_unit="ms")
    )
    np.testing.assert_allclose(s["q"].t_file, rec.t, atol=1e-12)


def test_ambiguous_prefixes_extra_joints_and_wrong_shapes(tmp_path):
    rec = _truth(PANDA, np.arange(50) * 0.001)
    head = "time," + ",".join(f"{p}q_{i}" for p in ("actual_", "target_") for i in range(7))
    head += "," + ",".join(f"dq_{i}" for i in range(7))
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack([rec.t, rec.q, rec.q, rec.dq]), delimiter=",",
               header=head, comments="", fmt="%.10g")  # fmt: skip
    (tmp_path / "two.csv").write_text(buf.getvalue())
    m = bundled_mapping("franka_generic")
    with pytest.raises(RecordingError, match=r"prefixes \['actual_', 'target_'\]"):
        load_log(tmp_path / "two.csv", m)
    q = dataclasses.replace(m.stream("q"), column_prefix="target_")
    one = dataclasses.replace(m, streams=(q, *(s for s in m.streams if s.name != "q")))
    np.testing.assert_allclose(load_log(tmp_path / "two.csv", one)["q"].values, rec.q, rtol=1e-9)
    six = dataclasses.replace(m, joint_names=PANDA[:6])
    with pytest.raises(RecordingError, match="more joints than the mapping's 6 joint names"):
        load_log(tmp_path / "two.csv", six)
    with pytest.raises(RecordingError, match="reads several files"):
        load_log(tmp_path / "two.csv", bundled_mapping("ur5_kkufieta"))
    (tmp_path / "nohead.csv").write_text("0,1,2\n1,1,2\n")
    with pytest.raises(RecordingError, match="no header"):
        load_log(tmp_path / "nohead.csv", m)


def test_repeated_header_names_matter_only_when_read(tmp_path):
    rec = _truth(PANDA, np.arange(50) * 0.001)
    names = ["time", "note", "note", *(f"q{i}" for i in range(7)), *(f"dq{i}" for i in range(7))]
    data = np.column_stack([rec.t, np.zeros((50, 2)), rec.q, rec.dq])
    buf = io.StringIO()
    np.savetxt(buf, data, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    (tmp_path / "a.csv").write_text(buf.getvalue())
    s = load_log(tmp_path / "a.csv", bundled_mapping("franka_generic"))
    np.testing.assert_array_equal(s["q"].values, rec.q)
    names[-7] = "q0"  # dq0 renamed q0: which q0 is meant?
    (tmp_path / "a.csv").write_text(",".join(names) + buf.getvalue().partition("\n")[2])
    with pytest.raises(RecordingError, match=r"names \['q0'\] more than once"):
        load_log(tmp_path / "a.csv", bundled_mapping("franka_generic"))


def test_bad_stream_specs_are_refused():
    with pytest.raises(InputError, match="exactly one"):
        StreamSpec("q", "a.csv", "q", pattern="q{i}_{j}")
    with pytest.raises(InputError, match="columns or pattern"):
        StreamSpec("q", "a.csv", "q", columns=("a",), pattern="q{i}")
    with pytest.raises(InputError, match="delimiter"):
        StreamSpec("q", "a.csv", "q", delimiter="|")
    with pytest.raises(InputError, match="column_prefix"):
        StreamSpec("q", "a.csv", "q", column_prefix="x_")
    spec = StreamSpec("q", "a.csv", "q", columns=("a", "b"))
    assert spec.header is True  # names imply a header
    with pytest.raises(InputError, match="unknown stream fields"):
        bundled_mapping("ur_rtde").with_streams(colour="red")

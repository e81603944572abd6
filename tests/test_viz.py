"""forcesense.viz: the .rrd reads back with Rerun's own reader (entities, rows, values), the PNG
report is a real PNG of the announced size whose summary numbers match an independent
computation, both files are written whole or not at all, and bad inputs raise clear errors."""

import os
import sys
from collections import defaultdict
from dataclasses import replace

import numpy as np
import pytest

from forcesense.errors import (
    ForcesenseError,
    InputError,
    MissingDependencyError,
    NonFiniteError,
    ShapeError,
)
from forcesense.robot import load_robot
from forcesense.sensorless.contact.localization import ContactLocalizer, SurfaceSampling
from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.events import CollisionDetector, CollisionThresholds
from forcesense.sensorless.events.monitor import ContactMonitor
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home
from forcesense.viz import ENTITY_PATHS, report_summary, write_report, write_rrd

rr = pytest.importorskip("rerun")
pa = pytest.importorskip("pyarrow")
mpl_image = pytest.importorskip("matplotlib.image")

POINT = np.array([0.0, 0.0, 0.06])  # on panda_link7, below the flange [m]
FORCE = np.array([8.0, -5.0, 3.0])  # world axes [N]
RATE = 50.0  # transform rate [Hz]
SCALE = 0.01  # [m/N]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def recording(panda):
    push = ScriptedForce("panda_link7", POINT, FORCE, Push(0.5, 0.5, 0.1), contact_id="push")
    return simulate(panda, duration=1.2, reference=JointReference.hold(home(panda)),
                    sensors=SensorSuite(torque_noise=0.05), contacts=[push],
                    seed=3)  # fmt: skip


@pytest.fixture(scope="module")
def cwe(panda):
    return ContactWrenchEstimator(panda, "panda_link7", POINT, "force", torque_noise=0.05)


@pytest.fixture(scope="module")
def log(panda, recording, cwe):
    obs = MomentumObserver(panda, JointTorqueInput(panda, torque_noise=0.05), gain=50.0)
    links = ["panda_link3", "panda_link4", "panda_link5", "panda_link6", "panda_link7"]
    sampling = SurfaceSampling.from_robot(panda, links, spacing=0.02)
    loc = ContactLocalizer(panda, sampling, torque_noise=0.05)
    det = CollisionDetector(panda, CollisionThresholds(panda.joint_names, base=1.0),
                            localizer=loc)  # fmt: skip
    out = ContactMonitor(obs, contact=cwe, detector=det).run(recording)
    assert len(out.events) == 1 and out.events[0].isolation.localization is not None
    return out


@pytest.fixture(scope="module")
def reference(recording):
    c = recording.contacts[0]
    return np.where(c.active[:, None], c.force_in_world, 0.0)


@pytest.fixture(scope="module")
def rrd(tmp_path_factory, panda, recording, log, reference, cwe):
    path = tmp_path_factory.mktemp("rrd") / "out" / "run.rrd"
    got = write_rrd(path, panda, recording, log=log, reference_wrench=reference,
                    wrench_point=(cwe.link, cwe.point_in_link), transform_rate=RATE,
                    force_scale=SCALE)  # fmt: skip
    assert got == path and path.is_file()
    assert os.listdir(path.parent) == ["run.rrd"]  # no temporary file left
    return path


# ------------------------------------------------------------------------------ reading back
def read_rrd(path):
    """entity path -> {"static": [record batches], "temporal": [record batches]}."""
    out: dict = defaultdict(lambda: {"static": [], "temporal": []})
    for chunk in rr.chunk.RrdReader(path).stream():
        out[chunk.entity_path.lstrip("/")]["static" if chunk.is_static else "temporal"].append(
            chunk.to_record_batch()
        )
    return out


def rows(batches, column):
    """(times [ns], list of (k, ...) arrays per row) of a column, sorted by time."""
    times, values = [], []
    for b in batches:
        if column not in b.schema.names:
            continue
        if "time" in b.schema.names:
            times.extend(b.column("time").cast(pa.int64()).to_pylist())
        for row in b.column(column).to_pylist():
            values.append(np.array(row if row is not None else [], dtype=float))
    order = np.argsort(times, kind="stable") if times else np.arange(len(values))
    return np.asarray(times)[order] if times else None, [values[i] for i in order]


def decimated(t, rate):
    bins = np.floor((t - t[0]) * rate).astype(int)
    return np.flatnonzero(np.diff(bins, prepend=-1) > 0)


def test_rrd_holds_meshes_poses_arrows_and_series(rrd, panda, recording, log, reference):
    data = read_rrd(rrd)
    t_ns = np.round(recording.t * 1e9).astype(np.int64)
    idx = decimated(recording.t, RATE)
    assert len(idx) == 60  # 1.2 s at 50 Hz
    # link meshes: static, the link-frame vertices; poses: one row per decimated sample
    for link, mesh in panda.link_meshes.items():
        e = data[f"{ENTITY_PATHS['links']}/{link}"]
        _, verts = rows(e["static"], "Mesh3D:vertex_positions")
        np.testing.assert_array_equal(verts[0].reshape(-1, 3),
                                      mesh.vertices.astype(np.float32))  # fmt: skip
        _, tris = rows(e["static"], "Mesh3D:triangle_indices")
        np.testing.assert_array_equal(tris[0].reshape(-1, 3), mesh.faces)
        times, trans = rows(e["temporal"], "Transform3D:translation")
        np.testing.assert_array_equal(times, t_ns[idx])
        for k in (0, 30, 59):
            T = panda.frame_pose(recording.q[idx[k]], link)
            np.testing.assert_allclose(trans[k][0], T[:3, 3], atol=1e-6)
    # the true force arrow: on while the push is, force · scale from the point on link 7
    c = recording.contacts[0]
    e = data[f"{ENTITY_PATHS['true_contacts']}/0_panda_link7"]
    times, vec = rows(e["temporal"], "Arrows3D:vectors")
    _, org = rows(e["temporal"], "Arrows3D:origins")
    np.testing.assert_array_equal(times, t_ns[idx])
    on = np.array([len(v) > 0 for v in vec])
    np.testing.assert_array_equal(on, c.active[idx])
    k = int(np.flatnonzero(on)[10])
    np.testing.assert_allclose(vec[k][0], c.force_in_world[idx[k]] * SCALE, rtol=1e-6)
    T = panda.frame_pose(recording.q[idx[k]], "panda_link7")
    np.testing.assert_allclose(org[k][0], T[:3, :3] @ POINT + T[:3, 3], atol=1e-6)
    # the estimated arrow while detected; the localized contact as a point and an arrow
    _, vec = rows(data[ENTITY_PATHS["estimated_contact"]]["temporal"], "Arrows3D:vectors")
    np.testing.assert_array_equal([len(v) > 0 for v in vec], log.detected[idx])
    loc = log.events[0].isolation.localization
    e = data[f"{ENTITY_PATHS['localized']}/event1"]
    _, pts = rows(e["temporal"], "Points3D:positions")
    _, vec = rows(e["temporal"], "Arrows3D:vectors")
    k = int(np.argmin(np.abs(recording.t[idx] - log.events[0].detected_at)))
    T = panda.frame_pose(recording.q[idx[k]], loc.link)
    np.testing.assert_allclose(pts[k][0], T[:3, :3] @ loc.point_in_link + T[:3, 3], atol=1e-6)
    np.testing.assert_allclose(vec[k][0], loc.force_in_world * SCALE, rtol=1e-6)
    # time series: every sample, one value per joint / axis, the numbers written
    n, nv = len(recording), recording.nv
    for name, want in (("tau_ext_estimated", log.estimates.tau_ext),
                       ("tau_ext_true", recording.tau_ext), ("q", recording.q),
                       ("wrench_estimated", log.wrench), ("wrench_reference", reference),
                       ("level", log.level[:, None]),
                       ("detected", log.detected[:, None].astype(float))):  # fmt: skip
        e = data[ENTITY_PATHS[name]]
        times, vals = rows(e["temporal"], "Scalars:scalars")
        assert len(vals) == n, name
        np.testing.assert_array_equal(times, t_ns)
        got = np.array(vals)
        assert got.shape == (n, want.shape[1]), name
        np.testing.assert_allclose(got, want, rtol=1e-7, atol=0, equal_nan=True, err_msg=name)
    (b,) = data[ENTITY_PATHS["tau_ext_estimated"]]["static"]
    assert b.column("SeriesLines:names").to_pylist() == [list(panda.joint_names)]
    assert nv == 7
    texts = [t for b in data[ENTITY_PATHS["events"]]["temporal"]
             for t in b.column("TextLog:text").to_pylist()]  # fmt: skip
    assert any("collision #1 detected" in str(t) for t in texts)


def test_rrd_without_a_log_or_meshes(tmp_path, panda, recording):
    path = write_rrd(tmp_path / "plain.rrd", panda, recording, meshes=False, transform_rate=10)
    data = read_rrd(path)
    assert ENTITY_PATHS["tau_ext_estimated"] not in data
    assert ENTITY_PATHS["estimated_contact"] not in data
    _, trans = rows(data[f"{ENTITY_PATHS['links']}/panda_link7"]["temporal"],
                    "Transform3D:translation")  # fmt: skip
    assert len(trans) == 12  # 1.2 s at 10 Hz
    assert not data[f"{ENTITY_PATHS['links']}/panda_link7"]["static"]  # no mesh
    _, vals = rows(data[ENTITY_PATHS["tau_ext_true"]]["temporal"], "Scalars:scalars")
    np.testing.assert_array_equal(np.array(vals), recording.tau_ext)


# ------------------------------------------------------------------------------ the report
def test_report_png_and_summary(tmp_path, recording, log, reference):
    path = tmp_path / "deep" / "report.png"
    s = write_report(path, recording, log, reference=reference, title="push", dpi=80)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpl_image.imread(path)
    assert img.shape[:2] == (s["image"]["height"], s["image"]["width"])
    assert s["image"]["width"] == 12 * 80 and img.shape[2] in (3, 4)
    assert set(s["image"]["panels"]) == {"tau", "tau_err", "force", "wrench_err", "level"}
    assert float(img[..., :3].std()) > 0.05  # something was drawn
    # the same numbers as an independent computation
    ok = log.estimates.valid
    err = log.estimates.tau_ext[ok] - recording.tau_ext[ok]
    rmse = np.sqrt(np.mean(err**2, axis=0))
    got = s["tau_ext"]["rmse"]
    np.testing.assert_allclose([got[j] for j in recording.joint_names], rmse, rtol=1e-12)
    assert s["tau_ext"]["reference"] == "recording.tau_ext"
    okw = ok & log.wrench_valid
    werr = log.wrench[okw, :3] - reference[okw]
    np.testing.assert_allclose([s["wrench"]["rmse"][a] for a in ("Fx", "Fy", "Fz")],
                               np.sqrt(np.mean(werr**2, axis=0)), rtol=1e-12)  # fmt: skip
    np.testing.assert_allclose([s["wrench"]["max_abs_error"][a] for a in ("Fx", "Fy", "Fz")],
                               np.abs(werr).max(axis=0), rtol=1e-12)  # fmt: skip
    ev = log.events[0]
    start = recording.t[np.flatnonzero(recording.contacts[0].active)[0]]
    assert s["n_events"] == 1 and s["n_missed"] == 0 and s["n_false_alarms"] == 0
    assert s["events"][0]["link"] == ev.isolation.link and s["events"][0]["localized"]
    assert s["latencies"] == [pytest.approx(ev.latency)]
    assert s["detection_delays"] == [pytest.approx(ev.detected_at - start)]
    assert 0 < s["detection_delays"][0] < 0.1
    # report_summary gives the same numbers without drawing
    again = report_summary(recording, log, reference=reference, title="push")
    assert again["tau_ext"] == s["tau_ext"] and again["events"] == s["events"]


def test_report_without_references(tmp_path, recording, log):
    plain = replace(recording, tau_ext=None, contacts=())
    s = write_report(tmp_path / "r.png", plain, log)
    assert s["tau_ext"] is None and s["wrench"] is None and s["contacts"] == []
    assert s["n_false_alarms"] is None and s["n_events"] == 1
    assert s["image"]["panels"] == ["tau", "force", "level"]
    mine = 0.5 * log.estimates.tau_ext  # a reference of the user's own
    s = write_report(tmp_path / "r.png", plain, log, tau_reference=mine)
    assert s["tau_ext"]["reference"] == "tau_reference"
    ok = log.estimates.valid
    want = np.sqrt(np.mean((0.5 * log.estimates.tau_ext[ok]) ** 2, axis=0))
    np.testing.assert_allclose(list(s["tau_ext"]["rmse"].values()), want, rtol=1e-12)


# ------------------------------------------------------------------------------ atomic writes
def test_a_failing_rrd_write_leaves_no_file(tmp_path, monkeypatch, panda, recording, log):
    import forcesense.viz.rrd as mod

    def boom(*args, **kwargs):
        raise RuntimeError("disk on fire")

    old = tmp_path / "old.rrd"
    old.write_bytes(b"previous")
    monkeypatch.setattr(mod, "_write_series", boom)  # after the scene was written
    for path in (tmp_path / "new.rrd", old):
        with pytest.raises(RuntimeError, match="disk on fire"):
            write_rrd(path, panda, recording, log=log)
    assert sorted(os.listdir(tmp_path)) == ["old.rrd"]
    assert old.read_bytes() == b"previous"


def test_a_failing_png_write_leaves_no_file(tmp_path, monkeypatch, recording, log):
    def boom(fd):
        raise OSError("disk full")

    old = tmp_path / "old.png"
    old.write_bytes(b"previous")
    monkeypatch.setattr(os, "fsync", boom)  # mid-write, after the bytes went to the temp file
    for path in (tmp_path / "new.png", old):
        with pytest.raises(OSError, match="disk full"):
            write_report(path, recording, log)
    assert sorted(os.listdir(tmp_path)) == ["old.png"]
    assert old.read_bytes() == b"previous"


def test_rerun_disabled_is_an_error(tmp_path, monkeypatch, panda, recording):
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(ForcesenseError, match="disabled"):
        write_rrd(tmp_path / "x.rrd", panda, recording)
    assert os.listdir(tmp_path) == []


# ------------------------------------------------------------------------------ bad inputs
def test_bad_inputs_raise_clear_errors(tmp_path, panda, recording, log, reference, cwe):
    short = recording.slice(0, 1000)
    shifted = replace(recording, t=recording.t + 1.0)
    for write in (lambda r, **kw: write_rrd(tmp_path / "x.rrd", panda, r, **kw),
                  lambda r, **kw: write_report(tmp_path / "x.png", r, **kw)):  # fmt: skip
        with pytest.raises(ShapeError, match="another recording"):
            write(short, log=log)
        with pytest.raises(InputError, match="another recording"):
            write(shifted, log=log)
        with pytest.raises(InputError, match="Recording"):
            write(recording.q, log=log)
        with pytest.raises(InputError, match="MonitorLog"):
            write(recording, log=log.estimates)
    with pytest.raises(ShapeError, match="reference_wrench"):
        write_rrd(tmp_path / "x.rrd", panda, recording, log=log, reference_wrench=reference[:10])
    bad = reference.copy()
    bad[3, 1] = np.inf
    with pytest.raises(NonFiniteError, match="reference"):
        write_report(tmp_path / "x.png", recording, log, reference=bad)
    with pytest.raises(ShapeError, match="tau_reference"):
        write_report(tmp_path / "x.png", recording, log, tau_reference=np.zeros((5, 7)))
    with pytest.raises(InputError, match="MonitorLog"):
        write_report(tmp_path / "x.png", recording, None)
    with pytest.raises(InputError, match="transform_rate"):
        write_rrd(tmp_path / "x.rrd", panda, recording, transform_rate=0.0)
    with pytest.raises(InputError, match="force_scale"):
        write_rrd(tmp_path / "x.rrd", panda, recording, force_scale=-1.0)
    with pytest.raises(InputError, match="panda_link42"):
        write_rrd(tmp_path / "x.rrd", panda, recording, log=log,
                  wrench_point=("panda_link42", POINT))  # fmt: skip
    with pytest.raises(InputError, match="wrench_point"):
        write_rrd(tmp_path / "x.rrd", panda, recording, log=log, wrench_point="panda_link7")
    ur5 = load_robot("ur5", load_meshes=False)
    with pytest.raises(InputError, match="joints"):
        write_rrd(tmp_path / "x.rrd", ur5, recording)
    with pytest.raises(InputError, match="RobotModel"):
        write_rrd(tmp_path / "x.rrd", "panda", recording)
    assert os.listdir(tmp_path) == []  # nothing written, nothing left behind


def test_missing_packages_name_the_extra(tmp_path, monkeypatch, panda, recording, log):
    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(MissingDependencyError, match=r"forcesense\[viz\]") as err:
        write_rrd(tmp_path / "x.rrd", panda, recording)
    assert err.value.package == "rerun-sdk"
    monkeypatch.setitem(sys.modules, "matplotlib.backends.backend_agg", None)
    with pytest.raises(MissingDependencyError, match=r"forcesense\[viz\]") as err:
        write_report(tmp_path / "x.png", recording, log)
    assert err.value.package == "matplotlib"
    assert os.listdir(tmp_path) == []

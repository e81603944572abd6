"""forcesense.viz.write_touch_rrd: a touch on panda_link5 reads back with Rerun's own reader
(entities, rows, point values, times), the file is written whole or not at all, and bad inputs
raise clear errors and leave no file."""

import math
import os
import sys
from collections import defaultdict

import numpy as np
import pytest

from forcesense.errors import InputError, MissingDependencyError, NonFiniteError, ShapeError
from forcesense.robot import load_robot
from forcesense.sensorless.touch.buttons import VirtualButton
from forcesense.sensorless.touch.strokes import Stroke
from forcesense.viz import TOUCH_ENTITY_PATHS, write_touch_rrd

rr = pytest.importorskip("rerun")
pa = pytest.importorskip("pyarrow")

LINK = "panda_link5"
N = 6  # samples over time


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def touch(panda):
    """t [s], true and estimated points, a stroke and a button on panda_link5 (link frame)."""
    mesh = panda.link_meshes[LINK]
    c = mesh.vertices[mesh.faces].mean(axis=1)[0]
    th = np.linspace(0.0, 0.5 * math.pi, N)
    truth = c + 0.02 * np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], axis=1)
    est = truth + np.random.default_rng(1).normal(0.0, 0.003, truth.shape)
    t = 0.25 + 0.01 * np.arange(N)
    stroke = Stroke.from_samples(LINK, t, truth, mesh=mesh, spacing=0.004)
    button = VirtualButton("ok", LINK, c, radius=0.015)
    return t, truth, est, stroke, button


def read_rrd(path):
    """entity path -> {"static": [record batches], "temporal": [record batches]}."""
    out: dict = defaultdict(lambda: {"static": [], "temporal": []})
    for chunk in rr.chunk.RrdReader(path).stream():
        out[chunk.entity_path.lstrip("/")]["static" if chunk.is_static else "temporal"].append(
            chunk.to_record_batch()
        )
    return out


def rows(batches, column):
    """(times [ns], list of per-row arrays) of a column, sorted by time."""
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


def test_touch_rrd_reads_back(tmp_path, panda, touch):
    t, truth, est, stroke, button = touch
    path = tmp_path / "sub" / "touch.rrd"
    got = write_touch_rrd(path, panda, LINK, t=t, true_points=truth, estimated_points=est,
                          stroke=stroke, buttons=[button], title="a touch")  # fmt: skip
    assert got == path and path.is_file()
    assert os.listdir(path.parent) == ["touch.rrd"]  # no temporary file left
    data = read_rrd(path)
    mesh = panda.link_meshes[LINK]
    # the mesh: static, in the link frame
    e = data[TOUCH_ENTITY_PATHS["mesh"]]
    assert not e["temporal"]
    _, verts = rows(e["static"], "Mesh3D:vertex_positions")
    assert len(verts) == 1
    np.testing.assert_array_equal(verts[0].reshape(-1, 3), mesh.vertices.astype(np.float32))
    _, tris = rows(e["static"], "Mesh3D:triangle_indices")
    np.testing.assert_array_equal(tris[0].reshape(-1, 3), mesh.faces)
    _, normals = rows(e["static"], "Mesh3D:vertex_normals")
    assert normals[0].size == mesh.vertices.size
    # the points: one row per sample at t, one point per row, the values given
    t_ns = np.round(t * 1e9).astype(np.int64)
    for key, P in (("true_points", truth), ("estimated_points", est)):
        e = data[TOUCH_ENTITY_PATHS[key]]
        times, pos = rows(e["temporal"], "Points3D:positions")
        np.testing.assert_array_equal(times, t_ns)
        assert len(pos) == N
        np.testing.assert_allclose(np.stack([p.reshape(-1, 3)[0] for p in pos]), P, atol=1e-6)
        assert all(p.size == 3 for p in pos)
        _, colors = rows(e["temporal"], "Points3D:colors")
        assert len(colors) == N
    green = rows(data[TOUCH_ENTITY_PATHS["true_points"]]["temporal"], "Points3D:colors")[1][0]
    red = rows(data[TOUCH_ENTITY_PATHS["estimated_points"]]["temporal"], "Points3D:colors")[1][0]
    assert green[0] != red[0]
    # the stroke: one static strip, its path
    e = data[TOUCH_ENTITY_PATHS["stroke"]]
    _, strips = rows(e["static"], "LineStrips3D:strips")
    assert len(strips) == 1
    np.testing.assert_allclose(strips[0].reshape(-1, 3), stroke.path, atol=1e-6)
    # the button: its centre and a closed circle of its radius about it, labelled
    e = data[f"{TOUCH_ENTITY_PATHS['buttons']}/ok"]
    _, centre = rows(e["static"], "Points3D:positions")
    assert len(centre) == 1
    np.testing.assert_allclose(centre[0].reshape(-1, 3), [button.center_in_link], atol=1e-6)
    _, ring = rows(e["static"], "LineStrips3D:strips")
    assert len(ring) == 1
    R = ring[0].reshape(-1, 3)
    assert len(R) == 65
    np.testing.assert_allclose(R[0], R[-1], atol=1e-9)
    d = np.linalg.norm(R - button.center_in_link, axis=1)
    np.testing.assert_allclose(d, button.radius, atol=1e-6)
    for arch in ("Points3D", "LineStrips3D"):
        labels = [b.column(f"{arch}:labels").to_pylist() for b in e["static"]
                  if f"{arch}:labels" in b.schema.names]  # fmt: skip
        assert labels == [[["ok"]]]


def test_static_points_and_a_stroke_as_points(tmp_path, panda, touch):
    _, truth, est, stroke, _ = touch
    path = write_touch_rrd(tmp_path / "s.rrd", panda, LINK, true_points=truth,
                           estimated_points=est[0], stroke=stroke.path)  # fmt: skip
    data = read_rrd(path)
    e = data[TOUCH_ENTITY_PATHS["true_points"]]
    assert not e["temporal"]
    _, pos = rows(e["static"], "Points3D:positions")
    assert len(pos) == 1
    np.testing.assert_allclose(pos[0].reshape(-1, 3), truth, atol=1e-6)
    _, pos = rows(data[TOUCH_ENTITY_PATHS["estimated_points"]]["static"], "Points3D:positions")
    np.testing.assert_allclose(pos[0].reshape(-1, 3), est[:1], atol=1e-6)
    assert f"{TOUCH_ENTITY_PATHS['buttons']}/ok" not in data
    # the mesh alone
    data = read_rrd(write_touch_rrd(tmp_path / "m.rrd", panda, LINK))
    assert TOUCH_ENTITY_PATHS["mesh"] in data and TOUCH_ENTITY_PATHS["stroke"] not in data


def test_bad_inputs_raise_and_leave_no_file(tmp_path, panda, touch):
    t, truth, est, stroke, button = touch
    target = tmp_path / "x.rrd"
    with pytest.raises(InputError, match="panda_link5") as err:  # names the links with meshes
        write_touch_rrd(target, panda, "no_such_link")
    assert err.value.field == "link"
    with pytest.raises(InputError, match="RobotModel"):
        write_touch_rrd(target, object(), LINK)  # type: ignore[arg-type]
    with pytest.raises(ShapeError, match="true_points"):
        write_touch_rrd(target, panda, LINK, true_points=np.zeros((4, 2)))
    with pytest.raises(ShapeError, match="estimated_points"):
        write_touch_rrd(target, panda, LINK, estimated_points=np.zeros((0, 3)))
    with pytest.raises(ShapeError, match="estimated_points"):  # not one row per time
        write_touch_rrd(target, panda, LINK, t=t, true_points=truth, estimated_points=est[:3])
    with pytest.raises(ShapeError, match="t"):
        write_touch_rrd(target, panda, LINK, t=np.zeros((2, 2)), true_points=truth[:2])
    with pytest.raises(InputError, match="increasing"):
        write_touch_rrd(target, panda, LINK, t=t[::-1], true_points=truth)
    with pytest.raises(InputError, match="without"):
        write_touch_rrd(target, panda, LINK, t=t)
    bad = truth.copy()
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteError, match="true_points"):
        write_touch_rrd(target, panda, LINK, t=t, true_points=bad)
    bad_t = t.copy()
    bad_t[2] = np.inf
    with pytest.raises(NonFiniteError, match="t"):
        write_touch_rrd(target, panda, LINK, t=bad_t, true_points=truth)
    with pytest.raises(NonFiniteError, match="stroke"):
        write_touch_rrd(target, panda, LINK, stroke=bad)
    with pytest.raises(InputError, match="panda_link6"):  # a stroke of another link
        write_touch_rrd(tmp_path / "y.rrd", panda, "panda_link6", stroke=stroke)
    with pytest.raises(InputError, match="panda_link6"):  # a button of another link
        write_touch_rrd(tmp_path / "y.rrd", panda, "panda_link6", buttons=button)
    with pytest.raises(InputError, match="duplicate"):
        write_touch_rrd(target, panda, LINK, buttons=[button, button])
    with pytest.raises(InputError, match="VirtualButton"):
        write_touch_rrd(target, panda, LINK, buttons=["ok"])  # type: ignore[list-item]
    with pytest.raises(InputError, match="title"):
        write_touch_rrd(target, panda, LINK, title=3)  # type: ignore[arg-type]
    assert os.listdir(tmp_path) == []  # nothing written, nothing left behind


def test_a_failing_write_leaves_no_file(tmp_path, monkeypatch, panda, touch):
    import forcesense.viz.touch_rrd as mod

    t, truth, est, stroke, button = touch

    def boom(*args, **kwargs):
        raise RuntimeError("disk on fire")

    old = tmp_path / "old.rrd"
    old.write_bytes(b"previous")
    monkeypatch.setattr(mod, "_write_touch", boom)  # after the stream was opened on the file
    for path in (tmp_path / "new.rrd", old):
        with pytest.raises(RuntimeError, match="disk on fire"):
            write_touch_rrd(path, panda, LINK, t=t, true_points=truth, estimated_points=est,
                            stroke=stroke, buttons=button)  # fmt: skip
    assert sorted(os.listdir(tmp_path)) == ["old.rrd"]
    assert old.read_bytes() == b"previous"


def test_missing_rerun_names_the_extra(tmp_path, monkeypatch, panda):
    monkeypatch.setitem(sys.modules, "rerun", None)
    with pytest.raises(MissingDependencyError, match=r"forcesense\[viz\]") as err:
        write_touch_rrd(tmp_path / "x.rrd", panda, LINK)
    assert err.value.package == "rerun-sdk"
    assert os.listdir(tmp_path) == []

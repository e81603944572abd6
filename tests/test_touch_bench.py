"""The touch benchmark (strokes and buttons on panda_link5, end to end) and its PNG drawer."""

import math

import numpy as np
import pytest

from benchutil import check_finite, run_quick
from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.robot import load_robot
from forcesense.sensorless.touch import Stroke

LINK = "panda_link5"


def test_bench_touch_quick(tmp_path):
    png, rrd = tmp_path / "touch.png", tmp_path / "touch.rrd"
    out = run_quick("bench_touch.py", "--png", str(png), "--rrd", str(rrd))
    assert png.stat().st_size > 1000 and out["png"] == str(png)
    import rerun as rr

    entities = {c.entity_path for c in rr.chunk.RrdReader(str(rrd)).stream()}
    assert {"/link/mesh", "/link/stroke", "/link/contacts/true"} <= entities, entities
    assert any(e.startswith("/link/buttons/") for e in entities), entities
    out.pop("png")
    out.pop("rrd")
    check_finite(out)
    assert out["strokes"] == 2 and out["presses"] == 2
    for key in ("tracking", "baseline"):
        r = out[key]
        assert 0.0 <= r["recognition"] <= 1.0 and 0.0 <= r["buttons"] <= 1.0
        assert r["ms_per_sample"]["median"] > 0 and r["rate_Hz"] > 0
    tr = out["tracking"]
    # 2 strokes and 2 presses, seeded (targets: ≤ 1 cm, ≥ 90 %, ≥ 95 %); measured: both
    # strokes found and recognized, both presses read, no spurious event, 0.24 cm median RMS
    # (0.37 cm the worse stroke)
    assert tr["strokes_found"] == 1.0
    assert 0.0 < tr["rms_cm"]["median"] < 1.0 and tr["rms_cm"]["max"] < 1.5
    assert tr["recognition"] == 1.0
    assert tr["buttons"] == 1.0 and tr["spurious_button_events"] == 0
    assert out["pass"]["rms"] and out["pass"]["recognition"] and out["pass"]["buttons"]
    assert tr["ms_per_sample"]["median"] < 5.0  # loose for CI (target ≤ 0.5 ms)
    # the same run's baseline (no tracking) is about 9× slower per sample: measured 0.72 ms
    # against 6.7 ms
    assert tr["ms_per_sample"]["median"] < 0.5 * out["baseline"]["ms_per_sample"]["median"]
    assert set(out["pass"]) == {"rms", "recognition", "buttons", "update"}


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def _stroke(panda):
    mesh = panda.link_meshes[LINK]
    th = np.linspace(0, 2 * math.pi, 100)
    c = mesh.vertices[mesh.faces].mean(axis=1)[0]
    pts = c + 0.02 * np.stack([np.cos(th), np.zeros_like(th), np.sin(th)], axis=1)
    return pts, Stroke.from_samples(LINK, np.arange(100) * 0.01, pts, mesh=mesh)


def test_write_touch_png(panda, tmp_path):
    image = pytest.importorskip("matplotlib.image")
    from forcesense.viz.touch import write_touch_png

    pts, st = _stroke(panda)
    rng = np.random.default_rng(0)
    out = write_touch_png(tmp_path / "sub" / "touch.png", panda, LINK, true_points=pts,
                          estimated_points=pts + rng.normal(0, 0.003, pts.shape), stroke=st,
                          title="a circle", size=4.0, dpi=50)  # fmt: skip
    img = image.imread(out)
    assert img.shape[:2] == (200, 200) and img.shape[2] in (3, 4)
    assert float(np.ptp(img[..., :3])) > 0.1  # not blank
    # the mesh alone, a single point, a stroke given as points
    write_touch_png(tmp_path / "mesh.png", panda, LINK)
    write_touch_png(tmp_path / "one.png", panda, LINK, estimated_points=pts[0], stroke=st.path)
    assert image.imread(tmp_path / "mesh.png").ndim == 3
    assert not list(tmp_path.glob(".*.tmp"))


def test_write_touch_png_refuses_bad_inputs(panda, tmp_path):
    pytest.importorskip("matplotlib")
    from forcesense.viz.touch import write_touch_png

    pts, st = _stroke(panda)
    target = tmp_path / "x.png"
    with pytest.raises(InputError):
        write_touch_png(target, panda, "no_such_link")
    with pytest.raises(InputError):
        write_touch_png(target, object(), LINK)
    with pytest.raises(InputError):  # a stroke of another link
        write_touch_png(target, panda, "panda_link6", stroke=st)
    with pytest.raises(ShapeError):
        write_touch_png(target, panda, LINK, true_points=np.zeros((4, 2)))
    with pytest.raises(ShapeError):
        write_touch_png(target, panda, LINK, estimated_points=np.zeros((0, 3)))
    bad = pts.copy()
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteError):
        write_touch_png(target, panda, LINK, true_points=bad)
    with pytest.raises(InputError):
        write_touch_png(target, panda, LINK, dpi=5)
    with pytest.raises(InputError):
        write_touch_png(target, panda, LINK, size=True)
    assert not target.exists()

"""Strokes, virtual buttons and stroke recognition against truth on panda_link5's surface."""

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.robot import load_robot
from forcesense.robot.meshes import point_mesh_distance
from forcesense.sensorless.touch import (
    BUILTIN_TEMPLATES,
    ButtonPanel,
    Stroke,
    StrokeClassifier,
    StrokeRecorder,
    VirtualButton,
    closest_points_on_mesh,
    outward_normal,
    sample_from_localization,
)

LINK = "panda_link5"
NOISE = 0.0025  # point noise per axis [m]: 4.3 mm RMS per point in 3-D
RATE = 200.0  # contact samples per second [Hz]


@pytest.fixture(scope="module")
def mesh():
    return load_robot("panda").link_meshes[LINK]


def _polyline_dense(poly, n=200):
    P = np.asarray(poly, dtype=float)
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(P, axis=0), axis=1))])
    si = np.linspace(0, s[-1], n)
    return np.stack([np.interp(si, s, P[:, k]) for k in range(2)], axis=1)


def tangent_frame(mesh, rng):
    """A random point on the forearm part of the link, its outward normal and an up axis."""
    c = mesh.vertices[mesh.faces].mean(axis=1)
    n = mesh.normals
    sel = np.flatnonzero((np.abs(n[:, 2]) < 0.3) & (c[:, 2] > -0.2) & (c[:, 2] < -0.1))
    j = rng.choice(sel, p=mesh.areas[sel] / mesh.areas[sel].sum())
    a, b, cc = mesh.vertices[mesh.faces[j]]
    u, v = rng.random(2)
    if u + v > 1:
        u, v = 1 - u, 1 - v
    p0 = a + u * (b - a) + v * (cc - a)
    nrm = mesh.normals[j]
    ev = np.array([0.0, 0.0, 1.0]) - nrm[2] * nrm
    ev /= np.linalg.norm(ev)
    eu = np.cross(ev, nrm)
    return p0, eu, ev, nrm


def synth_stroke(mesh, rng, label, *, size=None, noise=NOISE, outliers=0.02):
    """A letter drawn on the link: (t, noisy points, forces, true dense path, outward normal)."""
    p0, eu, ev, nrm = tangent_frame(mesh, rng)
    size = rng.uniform(0.03, 0.05) if size is None else size
    T = np.asarray(BUILTIN_TEMPLATES[label], dtype=float)
    T = T - (T.min(0) + T.max(0)) / 2
    T = T / np.ptp(T, axis=0).max() * size
    ang = np.radians(rng.uniform(-10, 10))
    R = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    T = T @ R.T * rng.uniform(0.9, 1.1, 2)
    dense2 = _polyline_dense(T)
    dense = p0 + dense2[:, :1] * eu + dense2[:, 1:] * ev
    dense = closest_points_on_mesh(mesh, dense)[0]  # snapped onto the mesh: the true path
    seg = np.linalg.norm(np.diff(dense, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    # finger at 5–15 cm/s with a varying speed; samples at ~200 Hz with jitter
    duration = s[-1] / rng.uniform(0.05, 0.15)
    dt = rng.uniform(0.7, 1.3, int(duration * RATE * 1.5) + 10) / RATE
    t = np.cumsum(dt)
    t = t[t <= duration]
    phase = t / duration
    warp = phase + 0.05 * np.sin(2 * np.pi * phase * rng.uniform(1, 3)) * (1 - phase) * phase * 4
    si = np.clip(warp, 0, 1) * s[-1]
    truth = np.stack([np.interp(si, s, dense[:, k]) for k in range(3)], axis=1)
    pts = truth + rng.normal(0.0, noise, truth.shape)
    bad = rng.random(len(pts)) < outliers
    dirs = rng.normal(size=(bad.sum(), 3))
    pts[bad] += 0.025 * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    force = 5.0 + rng.normal(0, 0.3, len(t))
    return t + 1.0, pts, force, dense, nrm


def path_rms(path, dense):
    """Symmetric RMS distance [m] between a reconstructed path and the true dense path."""
    d1 = np.linalg.norm(path[:, None] - dense[None], axis=2).min(axis=1)
    d2 = np.linalg.norm(dense[:, None] - path[None], axis=2).min(axis=1)
    return float(np.sqrt(np.mean(np.concatenate([d1, d2]) ** 2)))


def test_closest_points_on_mesh(mesh):
    rng = np.random.default_rng(0)
    P = rng.uniform(mesh.vertices.min(0) - 0.02, mesh.vertices.max(0) + 0.02, (40, 3))
    Q, face = closest_points_on_mesh(mesh, P)
    for p, q in zip(P, Q, strict=True):
        assert np.linalg.norm(p - q) == pytest.approx(
            point_mesh_distance(p, mesh.vertices, mesh.faces), abs=1e-9
        )
        assert point_mesh_distance(q, mesh.vertices, mesh.faces) < 1e-9
    assert face.shape == (40,)
    q1, _ = closest_points_on_mesh(mesh, P[0])
    assert q1.shape == (3,)
    with pytest.raises(InputError):
        closest_points_on_mesh(mesh, np.zeros((4, 2)))


def test_stroke_reconstruction_rms(mesh):
    rng = np.random.default_rng(1)
    rms, raw = [], []
    for label in ["Z", "O", "S", "L", "M", "right", "3", "W"] * 3:
        t, pts, force, dense, _ = synth_stroke(mesh, rng, label)
        st = Stroke.from_samples(LINK, t, pts, force, mesh=mesh)
        rms.append(path_rms(st.path, dense))
        raw.append(path_rms(pts, dense))
        assert st.duration == pytest.approx(t[-1] - t[0])
    assert max(rms) <= 0.01
    assert np.median(rms) < 0.5 * np.median(raw)


def test_robust_smoothing_ignores_a_burst_of_wrong_points(mesh):
    """60 ms of points 5 cm off (a tracker on a wrong fit) bend the plain smoother's path; the
    bisquare passes drop them."""
    rng = np.random.default_rng(8)
    rms = {0: [], 2: []}
    for label in ["right", "L", "Z", "3"]:
        t, pts, force, dense, nrm = synth_stroke(mesh, rng, label, outliers=0.0)
        pts = pts.copy()
        k = len(t) // 3
        burst = slice(k, k + int(0.06 * RATE))
        side = np.cross(nrm, [0.0, 0.0, 1.0])
        pts[burst] += 0.04 * side / np.linalg.norm(side)  # along the surface
        for it in rms:
            st = Stroke.from_samples(LINK, t, pts, force, mesh=mesh, robust_iterations=it)
            rms[it].append(path_rms(st.path, dense))
    assert max(rms[2]) < 0.004, rms
    assert np.mean(rms[2]) < 0.5 * np.mean(rms[0]), rms


def test_classifier_cuts_hooks_at_the_stroke_ends():
    """A hook at each end (12 % of the length, off at an angle): matched by its body."""
    rng = np.random.default_rng(12)
    plain = StrokeClassifier(max_trim=0.0)
    trimmed = StrokeClassifier()
    hits = {"plain": 0, "trimmed": 0}
    dist: dict[str, list[float]] = {"plain": [], "trimmed": []}
    for label, poly in BUILTIN_TEMPLATES.items():
        P = _polyline_dense(np.asarray(poly), 200)
        L = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
        hooks = []
        for end, sign in ((P[0], -1), (P[-1], 1)):
            a = rng.uniform(0, 2 * np.pi)
            d = np.array([np.cos(a), np.sin(a)])
            hooks.append(end + sign * np.linspace(0, 0.12 * L, 25)[:, None] * d * sign)
        S = np.vstack([hooks[0][::-1], P, hooks[1]])
        mp, m = plain.classify(S), trimmed.classify(S)
        hits["plain"] += mp.label == label
        hits["trimmed"] += m.label == label
        dist["plain"].append(mp.distance)
        dist["trimmed"].append(m.distance)
        clean = trimmed.classify(P)
        assert clean.label == label and clean.distance < 0.05, (label, clean)
    assert hits["trimmed"] >= 13, hits
    assert np.mean(dist["trimmed"]) < 0.6 * np.mean(dist["plain"]), dist
    for bad in ({"max_trim": 0.5}, {"max_trim": 0.1, "trim_step": 0.2}, {"trim_penalty": -1}):
        with pytest.raises(InputError):
            StrokeClassifier(**bad)


def test_recorder_segments_strokes(mesh):
    rng = np.random.default_rng(2)
    rec = StrokeRecorder(on_force=2.0, meshes={LINK: mesh})
    samples, truths = [], []
    t0 = 0.0
    for label in ["V", "N", "up"]:
        t, pts, force, dense, _ = synth_stroke(mesh, rng, label)
        t = t - t[0] + t0 + 0.3
        # idle before: no contact; ramp in at the start and out at the end of the stroke
        for ti in np.arange(t0 + 0.005, t[0] - 0.001, 0.005):
            samples.append((ti, None, None, 0.0, False))
        ramp = np.minimum(1.0, np.minimum(t - t[0], t[-1] - t) / 0.05 + 0.2)
        f = force * ramp
        for i in range(len(t)):
            # a drop-out of the contact flag for two samples in the middle
            flag = not (len(t) // 2 <= i < len(t) // 2 + 2)
            samples.append((t[i], LINK, pts[i], f[i], flag))
        truths.append(dense)
        t0 = t[-1]
    # a short tap (0.04 s) and a touch under on_force: no strokes
    for k in range(8):
        samples.append((t0 + 0.3 + 0.005 * k, LINK, pts[0], 6.0, True))
    for k in range(100):
        samples.append((t0 + 0.5 + 0.005 * k, LINK, pts[0], 1.5, True))
    strokes = rec.feed(samples)
    assert len(strokes) == 3
    for st, dense in zip(strokes, truths, strict=True):
        assert st.link == LINK
        assert path_rms(st.path, dense) < 0.01
    assert not rec.recording


def test_recorder_link_switch_ends_stroke():
    rec = StrokeRecorder(on_force=2.0, release_time=0.02, min_duration=0.05)
    out = []
    for k in range(60):
        t = 0.01 * k
        link = "a" if k < 30 else "b"
        out.append(rec.update(t, link, [0.001 * k, 0.0, 0.0], 5.0))
    done = [s for s in out if s is not None]
    assert len(done) == 1 and done[0].link == "a"
    last = rec.finish()
    assert last is not None and last.link == "b"


def test_recognition_accuracy(mesh):
    rng = np.random.default_rng(3)
    clf = StrokeClassifier()
    labels = list(BUILTIN_TEMPLATES)
    n, correct, hinted = 112, 0, 0
    for i in range(n):
        label = labels[i % len(labels)]
        t, pts, force, _, _ = synth_stroke(mesh, rng, label)
        st = Stroke.from_samples(LINK, t, pts, force, mesh=mesh)  # outward from the mesh
        correct += clf.classify(st.planar()).label == label
        bare = Stroke.from_samples(LINK, t, pts, force)  # no mesh: an explicit hint instead
        hinted += clf.classify(bare.planar(outward=outward_normal(mesh, bare.path))).label == label
    assert correct / n >= 0.9
    assert hinted / n >= 0.9


def test_planar_orientation_and_roundtrip(mesh):
    rng = np.random.default_rng(4)
    t, pts, force, _, nrm = synth_stroke(mesh, rng, "right", noise=0.0, outliers=0.0)
    st = Stroke.from_samples(LINK, t, pts, force, smoothing_time=0.0, median_window=1)
    plane = st.planar(outward=nrm)
    assert plane.axes[2] @ nrm > 0.9
    du = plane.uv[-1] - plane.uv[0]
    assert du[0] > 0.02 and abs(du[1]) < 0.3 * du[0]
    assert np.allclose(plane.to_link(), st.path, atol=0.003)


def test_unrolled_cylinder():
    # a letter "L" drawn on a cylinder of radius 5 cm about z: exact unrolling
    R = 0.05
    uv = _polyline_dense(np.array(BUILTIN_TEMPLATES["L"]) * 0.04, 200)
    th = uv[:, 0] / R + 0.7
    P = np.stack([R * np.cos(th), R * np.sin(th), uv[:, 1] - 0.1], axis=1)
    t = np.arange(len(P)) * 0.005
    st = Stroke.from_samples(LINK, t, P, smoothing_time=0.0, median_window=1)
    cyl = st.unrolled()
    assert cyl.kind == "cylinder" and cyl.radius == pytest.approx(R, rel=1e-4)
    rel = cyl.uv - cyl.uv[0]
    want = uv - uv[0]
    want_resampled = np.stack(
        [np.interp(np.linspace(0, 1, len(rel)), np.linspace(0, 1, len(want)), want[:, k])
         for k in range(2)], axis=1)  # fmt: skip
    assert np.allclose(rel, want_resampled, atol=1e-3)
    assert np.allclose(cyl.to_link(), st.path, atol=1e-5)
    assert StrokeClassifier().classify(cyl).label == "L"


def test_classifier_rejects_and_user_templates():
    clf = StrokeClassifier({"right": BUILTIN_TEMPLATES["right"], "up": BUILTIN_TEMPLATES["up"]})
    circle = np.array(BUILTIN_TEMPLATES["O"])
    m = clf.classify(circle)
    assert m.label is None and m.best in ("right", "up")
    clf.add_template("O", circle)
    assert clf.classify(circle * 0.03 + 0.1).label == "O"
    assert clf.labels == ("right", "up", "O")
    rot = StrokeClassifier(rotation_invariant=True)
    a = np.radians(30)
    Rm = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    assert rot.classify(np.array(BUILTIN_TEMPLATES["Z"]) @ Rm.T).label == "Z"
    with pytest.raises(InputError):
        clf.classify(np.zeros((5, 2)))
    with pytest.raises(ShapeError):
        clf.classify(np.zeros((5, 3, 1)))
    with pytest.raises(InputError):
        clf.add_template("", circle)
    with pytest.raises(InputError):
        StrokeClassifier({}).classify(circle)
    with pytest.raises(InputError):
        StrokeClassifier(n_points=3)


def _press_timeline(rng, panel, button, *, force=8.0, hold=0.3, loc_noise=0.004):
    """Samples of one press on ``button`` (ramp in, hold, ramp out), then 0.2 s idle."""
    t0 = panel._last_t or 0.0
    out = []
    n = int((hold + 0.2) * 500)
    for k in range(1, n + 1):
        t = t0 + k / 500.0
        tau = k / 500.0
        f = force * min(1.0, tau / 0.05, max(0.0, (hold - tau) / 0.05))
        f = max(0.0, f + rng.normal(0, 0.3))
        p = button.center_in_link + rng.normal(0, loc_noise, 3)
        if rng.random() < 0.02:  # localization outlier
            p = p + 0.03 * rng.normal(size=3)
        contact = f > 0.5
        out.append((t, LINK if contact else None, p if contact else None, f, contact))
    return out


def test_button_presses(mesh):
    rng = np.random.default_rng(5)
    centers = closest_points_on_mesh(mesh, [[0.0, 0.1, -0.12], [0.0, 0.1, -0.05],
                                            [0.05, 0.05, -0.2]])[0]  # fmt: skip
    buttons = [VirtualButton(f"b{i}", LINK, c, radius=0.012, min_force=4.0)
               for i, c in enumerate(centers)]  # fmt: skip
    panel = ButtonPanel(buttons)
    hits, n = 0, 100
    spurious = 0
    for _ in range(n):
        b = buttons[rng.integers(len(buttons))]
        events = []
        for s in _press_timeline(rng, panel, b):
            events += panel.update(*s)
        kinds = [(e.button, e.kind) for e in events]
        if kinds == [(b.name, "press"), (b.name, "release")]:
            hits += 1
        spurious += sum(e.button != b.name for e in events)
    assert hits / n >= 0.95
    assert spurious == 0
    # touches that stay under min_force never press, even right on the buttons
    events = []
    for _ in range(30):
        b = buttons[rng.integers(len(buttons))]
        for s in _press_timeline(rng, panel, b, force=2.5):
            events += panel.update(*s)
    assert events == []
    assert panel.pressed == ()


def test_button_debounce_and_release():
    b = VirtualButton("x", LINK, [0, 0, 0], radius=0.01, min_force=3.0, press_time=0.02)
    panel = ButtonPanel([b])
    ev = panel.update(0.0, LINK, [0, 0, 0], 5.0)
    ev += panel.update(0.01, LINK, [0, 0, 0], 5.0)
    ev += panel.update(0.015, LINK, [0, 0, 0], 0.0, False)  # too short: no press
    assert ev == []
    for k in range(5):
        ev += panel.update(0.02 + 0.01 * k, LINK, [0.005, 0, 0], 5.0)
    assert [e.kind for e in ev] == ["press"] and ev[0].onset == pytest.approx(0.02)
    assert panel.pressed == ("x",)
    # sliding to 1.3·radius keeps it pressed (hysteresis), leaving 2·radius releases it
    ev = [e for k in range(10) for e in panel.update(0.1 + 0.01 * k, LINK, [0.013, 0, 0], 5.0)]
    assert ev == []
    ev = [e for k in range(10) for e in panel.update(0.3 + 0.01 * k, LINK, [0.02, 0, 0], 5.0)]
    assert [e.kind for e in ev] == ["release"]


def test_validation():
    with pytest.raises(InputError):
        VirtualButton("x", LINK, [0, 0, 0], radius=-1.0)
    with pytest.raises(ShapeError):
        VirtualButton("x", LINK, [0, 0], radius=0.01)
    with pytest.raises(InputError):
        VirtualButton("x", LINK, [0, 0, 0], radius=0.01, min_force=2.0, release_force=3.0)
    b = VirtualButton("x", LINK, [0, 0, 0], radius=0.01)
    with pytest.raises(InputError):
        ButtonPanel([b, b])
    with pytest.raises(InputError):
        ButtonPanel([])
    panel = ButtonPanel([b])
    panel.update(1.0, LINK, [0, 0, 0], 1.0)
    with pytest.raises(InputError):
        panel.update(1.0, LINK, [0, 0, 0], 1.0)
    with pytest.raises(InputError):
        panel.update(2.0, LINK, [0, 0, 0], -1.0)
    assert panel.update(3.0, LINK, [np.nan, 0, 0], 10.0) == []  # NaN point: no contact
    with pytest.raises(NonFiniteError):
        Stroke.from_samples(LINK, [0, 1, 2], [[0, 0, 0], [np.nan, 0, 0], [1, 0, 0]])
    with pytest.raises(InputError):
        Stroke.from_samples(LINK, [0, 0, 2], np.zeros((3, 3)))
    with pytest.raises(ShapeError):
        Stroke.from_samples(LINK, [0, 1, 2], np.zeros((2, 3)))
    with pytest.raises(InputError):
        Stroke.from_samples(LINK, [0, 1, 2], np.zeros((3, 3)), median_window=4)
    with pytest.raises(InputError):
        StrokeRecorder(on_force=2.0, off_force=3.0)
    with pytest.raises(InputError):
        StrokeRecorder(smoothing_time=-1.0)
    st = Stroke.from_samples(LINK, [0, 1, 2], [[0, 0, 0.1], [0.01, 0, 0.1], [0.02, 0, 0.1]])
    with pytest.raises(InputError):
        st.planar(up=[0, 0, 0])
    with pytest.raises(InputError):
        st.unrolled(axis_direction=[0, 0, 0])


def test_sample_from_localization():
    from types import SimpleNamespace

    loc = SimpleNamespace(link=LINK, point_in_link=np.array([0.0, 0.1, -0.1]),
                          force_in_world=np.array([3.0, 4.0, 0.0]), valid=True, t=None)  # fmt: skip
    with pytest.raises(InputError):
        sample_from_localization(loc)
    t, link, p, f, contact = sample_from_localization(loc, 2.0)
    assert (t, link, f, contact) == (2.0, LINK, 5.0, True)
    assert np.array_equal(p, loc.point_in_link)
    b = VirtualButton("x", LINK, [0.0, 0.1, -0.1], radius=0.01, min_force=3.0, press_time=0.0)
    assert [e.kind for e in ButtonPanel([b]).update(*sample_from_localization(loc, 2.0))] == [
        "press"
    ]

"""Taxel arrays: geometry, force and centre of pressure against analytic truth, segmentation,
the wrench on the link, shear, curved patches, contact tracking and bad inputs."""

import numpy as np
import pytest
from scipy import ndimage

from benchutil import check_finite, run_quick
from forcesense.errors import GeometryError, InputError, NonFiniteError, ShapeError
from forcesense.recording import RecordingError
from forcesense.spatial import make_transform, rpy_to_rotation
from forcesense.tactile.array import (
    ArrayProcessor,
    TaxelArray,
    TaxelContactTracker,
    process_frame,
)

PITCH = 1e-3  # [m]


def hertz(array, centre, a, p0):
    """Hertzian pressure p0·sqrt(1 − r²/a²) [Pa] sampled at the taxel centres (array plane)."""
    d = array.positions - np.asarray(centre, float)
    r2 = np.sum(d**2, axis=1)
    return p0 * np.sqrt(np.clip(1.0 - r2 / a**2, 0.0, None))


def hertz_force(a, p0):
    return 2.0 / 3.0 * p0 * np.pi * a**2


@pytest.fixture
def grid32():
    return TaxelArray.grid(32, 32, PITCH)


# --- geometry -------------------------------------------------------------------------------


def test_grid_layout_and_index_order():
    arr = TaxelArray.grid(3, 4, 0.002)
    assert arr.n == 12 and arr.shape == (3, 4) and arr.pitch == 0.002
    r, c = 2, 1
    i = r * 4 + c
    np.testing.assert_allclose(arr.positions[i], [(c - 1.5) * 0.002, (r - 1.0) * 0.002, 0.0])
    np.testing.assert_allclose(arr.normals, np.tile([0, 0, 1.0], (12, 1)))
    np.testing.assert_allclose(arr.tangents, np.tile([1.0, 0, 0], (12, 1)))
    np.testing.assert_allclose(arr.bitangents, np.tile([0, 1.0, 0], (12, 1)))
    np.testing.assert_allclose(arr.areas, 0.002**2)
    np.testing.assert_allclose(arr.positions.mean(axis=0), 0.0, atol=1e-15)
    assert not arr.positions.flags.writeable


def test_grid_placed_by_transform():
    R = rpy_to_rotation(0.3, -0.4, 1.1)
    T = make_transform(R, [0.01, -0.02, 0.05])
    flat = TaxelArray.grid(4, 5, 0.003, taxel_area=5e-6)
    placed = TaxelArray.grid(4, 5, 0.003, taxel_area=5e-6, T_link_array=T, frame="finger")
    np.testing.assert_allclose(placed.positions, flat.positions @ R.T + T[:3, 3])
    np.testing.assert_allclose(placed.normals, np.tile(R[:, 2], (20, 1)))
    np.testing.assert_allclose(placed.tangents, np.tile(R[:, 0], (20, 1)))
    np.testing.assert_allclose(placed.areas, 5e-6)
    assert placed.frame == "finger"


# --- force and centre of pressure against analytic distributions ---------------------------


def test_uniform_patch(grid32):
    p = np.zeros((32, 32))
    p[10:14, 20:26] = 3e4  # 4 × 6 taxels
    res = ArrayProcessor(grid32, threshold=100.0).process(p)
    assert res.n_contacts == 1
    assert res.total_force == pytest.approx(3e4 * 24 * PITCH**2, rel=1e-12)
    assert res.contact_area == pytest.approx(24 * PITCH**2, rel=1e-12)
    # the patch centre: rows 11.5, cols 22.5
    np.testing.assert_allclose(res.cop_grid, [11.5, 22.5], atol=1e-12)
    np.testing.assert_allclose(
        res.cop, [(22.5 - 15.5) * PITCH, (11.5 - 15.5) * PITCH, 0], atol=1e-15
    )
    c = res.contacts[0]
    assert c.peak_pressure == 3e4 and len(c.taxels) == 24 and c.shear is None and c.id == -1
    np.testing.assert_array_equal(c.taxels, np.flatnonzero(p.ravel()))


@pytest.mark.parametrize("offset", [(0.5, 0.5), (0.0, 0.5), (0.5, 0.0)])
def test_hertz_symmetric_between_taxels(grid32, offset):
    """A distribution symmetric about a point between taxels puts the CoP on that point."""
    x0 = (20 - 15.5 + offset[1]) * PITCH  # column 20 (+ half a pitch)
    y0 = (12 - 15.5 + offset[0]) * PITCH
    a, p0 = 6.3 * PITCH, 8e4
    res = ArrayProcessor(grid32, threshold=0.0).process(hertz(grid32, [x0, y0, 0], a, p0))
    assert res.n_contacts == 1
    assert np.all(np.abs(res.cop - [x0, y0, 0.0]) < 1e-3 * PITCH)
    np.testing.assert_allclose(res.cop_grid, [12 + offset[0], 20 + offset[1]], atol=1e-3)
    assert res.total_force == pytest.approx(hertz_force(a, p0), rel=0.03)
    assert res.contacts[0].peak_pressure <= p0


def test_hertz_off_lattice_subtaxel(grid32):
    """An arbitrary centre: the CoP lands within a few hundredths of a pitch of it (the
    sampling bias towards taxel sites; exact only at the lattice's points of symmetry)."""
    rng = np.random.default_rng(3)
    a, p0 = 5.0 * PITCH, 5e4
    for _ in range(10):
        centre = np.append(rng.uniform(-6, 6, 2) * PITCH, 0.0)
        res = ArrayProcessor(grid32, threshold=0.0).process(hertz(grid32, centre, a, p0))
        assert np.max(np.abs(res.cop - centre)) < 0.05 * PITCH
        assert res.total_force == pytest.approx(hertz_force(a, p0), rel=0.03)


def test_centroid_grid_matches_center_of_mass(grid32):
    rng = np.random.default_rng(5)
    p = np.zeros(grid32.n)
    for _ in range(3):
        p += hertz(
            grid32, np.append(rng.uniform(-0.012, 0.012, 2), 0), 2.5e-3, rng.uniform(1e4, 1e5)
        )
    p += rng.normal(0, 30, grid32.n)
    res = ArrayProcessor(grid32, threshold=500.0).process(p)
    p2 = p.reshape(32, 32)
    labels, k = ndimage.label(p2 > 500.0, np.ones((3, 3)))
    assert res.n_contacts == k
    com = ndimage.center_of_mass(p2, labels, range(1, k + 1))
    for c, expected in zip(res.contacts, com, strict=True):
        np.testing.assert_allclose(c.centroid_grid, expected, atol=1e-12)


# --- segmentation -----------------------------------------------------------------------------


def test_two_separated_contacts(grid32):
    # taxels sit at (k − 15.5)·pitch: c1 halfway between two taxels, c2 at a cell's centre
    a1, p1, c1 = 3.2 * PITCH, 6e4, np.array([-7.5 * PITCH, -7.0 * PITCH, 0])
    a2, p2, c2 = 4.1 * PITCH, 3e4, np.array([7.0 * PITCH, 8.0 * PITCH, 0])
    p = hertz(grid32, c1, a1, p1) + hertz(grid32, c2, a2, p2)
    res = ArrayProcessor(grid32, threshold=0.0).process(p)
    assert res.n_contacts == 2
    first, second = res.contacts  # ordered by lowest taxel index: c1 has lower rows
    np.testing.assert_allclose(first.centroid, c1, atol=1e-3 * PITCH)
    np.testing.assert_allclose(second.centroid, c2, atol=1e-3 * PITCH)
    assert first.force == pytest.approx(hertz_force(a1, p1), rel=0.05)
    assert second.force == pytest.approx(hertz_force(a2, p2), rel=0.05)
    assert not set(first.taxels) & set(second.taxels)
    assert res.total_force == pytest.approx(first.force + second.force, rel=1e-12)
    expected_cop = (first.force * first.centroid + second.force * second.centroid) / (
        first.force + second.force
    )
    np.testing.assert_allclose(res.cop, expected_cop, atol=1e-15)
    np.testing.assert_allclose(
        res.wrench_in_link, first.wrench_in_link + second.wrench_in_link, atol=1e-15
    )
    assert res.contact_area == pytest.approx(first.area + second.area)


def test_connectivity_and_min_taxels():
    arr = TaxelArray.grid(6, 6, PITCH)
    p = np.zeros((6, 6))
    p[1, 1] = p[2, 2] = 1e4  # diagonal neighbours
    p[4, 4] = 2e4  # an isolated taxel
    assert ArrayProcessor(arr, threshold=10.0, connectivity=8).process(p).n_contacts == 2
    assert ArrayProcessor(arr, threshold=10.0, connectivity=4).process(p).n_contacts == 3
    res = ArrayProcessor(arr, threshold=10.0, min_taxels=2).process(p)
    assert res.n_contacts == 1
    assert res.total_force == pytest.approx(2e4 * PITCH**2)  # the lone taxel is dropped
    assert ArrayProcessor(arr, threshold=1.5e4).process(p).n_contacts == 1  # threshold
    assert ArrayProcessor(arr, min_taxels=3).process(p).n_contacts == 0


def test_empty_frame_and_saturation():
    arr = TaxelArray.grid(8, 8, PITCH)
    proc = ArrayProcessor(arr, threshold=500.0, saturation=2e5)
    res = proc.process(np.full(64, 100.0), t=0.5)
    assert res.n_contacts == 0 and res.total_force == 0.0 and res.contact_area == 0.0
    assert np.all(np.isnan(res.cop)) and np.all(np.isnan(res.cop_grid))
    np.testing.assert_array_equal(res.wrench_in_link, 0.0)
    assert res.t == 0.5 and not res.saturated.any()
    p = np.zeros((8, 8))
    p[3:5, 3:5] = [[1e5, 2e5], [3e5, 1e5]]
    res = proc.process(p)
    np.testing.assert_array_equal(np.flatnonzero(res.saturated), [3 * 8 + 4, 4 * 8 + 3])
    assert res.contacts[0].peak_pressure == 3e5  # saturated readings are used as they come


def test_results_read_only_and_inputs_copied(grid32):
    p = hertz(grid32, [0, 0, 0], 3e-3, 5e4)
    res = ArrayProcessor(grid32, threshold=0.0).process(p)
    force = res.total_force
    p[:] = 0.0
    assert res.pressure.max() > 0 and res.total_force == force
    for a in (res.cop, res.cop_grid, res.wrench_in_link, res.pressure, res.saturated,
              res.contacts[0].centroid, res.contacts[0].taxels):  # fmt: skip
        assert not a.flags.writeable


def test_process_frame_matches_processor(grid32):
    p = hertz(grid32, [1e-3, 2e-3, 0], 3e-3, 5e4)
    a = process_frame(grid32, p, threshold=50.0, t=1.0)
    b = ArrayProcessor(grid32, threshold=50.0).process(p, t=1.0)
    assert a.total_force == b.total_force and a.t == 1.0
    np.testing.assert_array_equal(a.cop, b.cop)


# --- the wrench on the link -----------------------------------------------------------------


def test_wrench_for_placed_grid_by_hand():
    R = rpy_to_rotation(0.7, 0.2, -0.9)
    T = make_transform(R, [0.03, 0.01, -0.02])
    arr = TaxelArray.grid(12, 10, 2e-3, taxel_area=3e-6, T_link_array=T)
    rng = np.random.default_rng(11)
    p = np.clip(rng.normal(2e3, 4e3, arr.n), 0, None)
    res = ArrayProcessor(arr, threshold=500.0).process(p)
    f_total, tau_total = np.zeros(3), np.zeros(3)
    for i in range(arr.n):  # by hand: f_i = −p·A·n, τ = Σ r × f over taxels in contact
        if p[i] > 500.0:
            f = -p[i] * 3e-6 * R[:, 2]
            f_total += f
            tau_total += np.cross(arr.positions[i], f)
    np.testing.assert_allclose(res.wrench_in_link[:3], f_total, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.wrench_in_link[3:], tau_total, rtol=1e-12, atol=1e-15)
    # the force pushes into the surface: against the outward normal
    assert res.wrench_in_link[:3] @ R[:, 2] == pytest.approx(-res.total_force)


def test_flat_sign_convention():
    arr = TaxelArray.grid(4, 4, PITCH)
    res = ArrayProcessor(arr, threshold=0.0).process(np.full(16, 1e4))
    np.testing.assert_allclose(
        res.wrench_in_link, [0, 0, -1e4 * 16 * PITCH**2, 0, 0, 0], atol=1e-15
    )


def test_shear_gives_tangential_force():
    R = rpy_to_rotation(0.0, 0.0, np.pi / 2)  # tangent (array x) along link +y
    arr = TaxelArray.grid(8, 8, PITCH, T_link_array=make_transform(R, [0, 0, 0.01]))
    p = np.zeros((8, 8))
    p[2:5, 2:5] = 2e4
    shear = np.zeros((8, 8, 2))
    shear[..., 0] = 3e3  # along the tangent, everywhere
    shear[..., 1] = -1e3  # along normal × tangent (link −x)
    res = ArrayProcessor(arr, threshold=100.0).process(p, shear=shear)
    A9 = 9 * PITCH**2
    expected_shear = A9 * (3e3 * R[:, 0] - 1e3 * R[:, 1])
    np.testing.assert_allclose(res.contacts[0].shear, expected_shear, atol=1e-15)
    np.testing.assert_allclose(
        res.wrench_in_link[:3], expected_shear - 2e4 * A9 * R[:, 2], atol=1e-14
    )
    taxels = res.contacts[0].taxels
    r = arr.positions[taxels]
    f = A9 / 9 * (3e3 * R[:, 0] - 1e3 * R[:, 1] - 2e4 * R[:, 2])
    np.testing.assert_allclose(res.wrench_in_link[3:], np.cross(r, f).sum(axis=0), atol=1e-15)
    assert res.contacts[0].force == pytest.approx(2e4 * A9)  # normal force only
    # (n, 2) layout gives the same; shear outside contacts does not count
    flat = ArrayProcessor(arr, threshold=100.0).process(p.ravel(), shear=shear.reshape(64, 2))
    np.testing.assert_allclose(flat.wrench_in_link, res.wrench_in_link)


# --- arbitrary layouts ----------------------------------------------------------------------


def cylinder_patch(radius=0.01, n_theta=21, n_x=15, spacing=1e-3):
    """Taxels on a cylinder about the link x axis, ``spacing`` apart along x and along the arc,
    outward radial normals (21 × 15 taxels: θ within ±1 rad, x within ±7 mm)."""
    theta = (np.arange(n_theta) - (n_theta - 1) / 2) * spacing / radius
    x = (np.arange(n_x) - (n_x - 1) / 2) * spacing
    X, TH = np.meshgrid(x, theta, indexing="ij")
    normals = np.column_stack([np.zeros(X.size), np.sin(TH.ravel()), np.cos(TH.ravel())])
    positions = np.column_stack([X.ravel(), np.zeros(X.size), np.zeros(X.size)]) + radius * normals
    area = spacing * radius * (theta[1] - theta[0])
    return positions, normals, area, X.ravel(), TH.ravel()


def test_from_points_cylinder():
    pos, nrm, area, x, th = cylinder_patch()
    arr = TaxelArray.from_points(pos, nrm * 2.0, area)  # normals normalised on the way in
    assert arr.shape is None and arr.pitch is None and arr.n == len(pos)
    np.testing.assert_allclose(np.linalg.norm(arr.normals, axis=1), 1.0)
    np.testing.assert_allclose(np.sum(arr.normals * arr.tangents, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(arr.tangents, np.tile([1.0, 0, 0], (arr.n, 1)), atol=1e-12)
    # two pads: one symmetric about θ = 0, x = 0; one far along +θ
    pad1 = (np.abs(x) <= 2.5e-3) & (np.abs(th) <= 0.3)
    pad2 = (th > 0.75) & (np.abs(x - 4e-3) <= 1.5e-3)
    p = np.where(pad1, 2e4, 0.0) + np.where(pad2, 1e4, 0.0)
    res = ArrayProcessor(arr, threshold=100.0).process(p)
    assert res.n_contacts == 2
    c1 = next(c for c in res.contacts if pad1[c.taxels].all())
    assert set(c1.taxels) == set(np.flatnonzero(pad1))
    f1 = -(2e4 * area) * nrm[pad1]
    np.testing.assert_allclose(c1.wrench_in_link[:3], f1.sum(axis=0), atol=1e-14)
    np.testing.assert_allclose(
        c1.wrench_in_link[3:], np.cross(pos[pad1], f1).sum(axis=0), atol=1e-15
    )
    assert c1.wrench_in_link[2] < 0 and abs(c1.wrench_in_link[1]) < 1e-12  # symmetric pad
    np.testing.assert_allclose(c1.wrench_in_link[3:], 0.0, atol=1e-15)  # normals meet the axis
    assert c1.force == pytest.approx(2e4 * area * pad1.sum())
    assert c1.centroid[0] == pytest.approx(0.0, abs=1e-15) and c1.centroid[1] == pytest.approx(
        0.0, abs=1e-15
    )
    assert c1.centroid_grid is None and res.cop_grid is None
    f_all = -(p * area)[:, None] * nrm
    np.testing.assert_allclose(res.wrench_in_link[:3], f_all.sum(axis=0), atol=1e-14)


def test_from_points_neighbour_distance_and_tangents():
    pos, nrm, area, x, _ = cylinder_patch(n_theta=9, n_x=5)
    p = np.where(np.abs(x) < 1e-9, 1e4, 0.0) + np.where(np.abs(x - 2e-3) < 1e-9, 1e4, 0.0)
    # columns x = 0 and x = 2 mm, 2 mm apart: separate with the default radius, one with 2.5 mm
    assert ArrayProcessor(TaxelArray.from_points(pos, nrm, area)).process(p).n_contacts == 2
    wide = TaxelArray.from_points(pos, nrm, area, neighbour_distance=2.5e-3)
    assert ArrayProcessor(wide).process(p).n_contacts == 1
    tangents = np.tile([1.0, 1.0, 0.0], (len(pos), 1))
    arr = TaxelArray.from_points(pos, nrm, np.full(len(pos), area), tangents=tangents)
    np.testing.assert_allclose(np.sum(arr.normals * arr.tangents, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(arr.tangents, axis=1), 1.0)


def test_point_components_match_csgraph():
    """The whole-array union-find behind arbitrary layouts partitions like scipy's csgraph."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import connected_components

    from forcesense.tactile.array.segmentation import component_roots

    rng = np.random.default_rng(8)
    for _ in range(100):
        n = int(rng.integers(1, 80))
        m = int(rng.integers(0, 2 * n))
        ea, eb = rng.integers(0, n, (2, m))
        roots = component_roots(n, ea, eb)
        graph = csr_matrix((np.ones(m), (ea, eb)), shape=(n, n))
        _, labels = connected_components(graph, directed=False)
        assert len(np.unique(roots)) == len(np.unique(labels))
        for comp in np.unique(labels):  # same partition, each component named by its minimum
            members = np.flatnonzero(labels == comp)
            assert np.all(roots[members] == members.min())


# --- tracking ---------------------------------------------------------------------------------


def test_tracker_moving_contact_keeps_id(grid32):
    tracker = TaxelContactTracker(ArrayProcessor(grid32, threshold=200.0))
    events_all = []
    for k in range(30):
        centre = [(-8 + 0.5 * k) * PITCH, (3 - 0.2 * k) * PITCH, 0.0]
        res, events = tracker.update(0.01 * k, hertz(grid32, centre, 3e-3, 4e4))
        events_all += events
        assert res.n_contacts == 1 and res.contacts[0].id == 0
        np.testing.assert_allclose(res.contacts[0].centroid, centre, atol=0.1 * PITCH)
    assert [(e.kind, e.id, e.t) for e in events_all] == [("onset", 0, 0.0)]
    res, events = tracker.update(0.30, np.zeros(grid32.n))
    assert res.n_contacts == 0
    assert [(e.kind, e.id) for e in events] == [("release", 0)]
    assert events[0].t == 0.30 and events[0].force > 0
    np.testing.assert_allclose(
        events[0].centroid[:2], [6.5 * PITCH, -2.8 * PITCH], atol=0.1 * PITCH
    )
    assert tracker.active_ids == ()


def test_tracker_two_contacts_onset_release_and_dropout(grid32):
    tracker = TaxelContactTracker(ArrayProcessor(grid32, threshold=200.0), release_frames=2)
    a = lambda k: hertz(grid32, [(-8 + 0.3 * k) * PITCH, -8 * PITCH, 0], 3e-3, 4e4)  # noqa: E731
    b = lambda k: hertz(grid32, [(8 - 0.3 * k) * PITCH, 8 * PITCH, 0], 3e-3, 4e4)  # noqa: E731
    log = []
    for k in range(12):
        p = a(k) + (b(k) if 3 <= k < 9 and k != 6 else 0.0)  # b drops out for one frame at k=6
        res, events = tracker.update(float(k), p)
        log += [(e.kind, e.id, e.t) for e in events]
        ids = {c.id: c for c in res.contacts}
        assert ids[0].centroid[1] < 0  # contact a keeps id 0
        if 1 in ids:
            assert ids[1].centroid[1] > 0
    # b: onset at 3, kept over the one-frame dropout, released 2 frames after it lifted (at 10)
    assert log == [("onset", 0, 0.0), ("onset", 1, 3.0), ("release", 1, 10.0)]
    res, events = tracker.update(12.0, b(3))  # a lifts, a new contact elsewhere: a new id
    assert [c.id for c in res.contacts] == [2] and [(e.kind, e.id) for e in events] == [
        ("onset", 2)
    ]


def test_tracker_time_order_and_state_unchanged(grid32):
    tracker = TaxelContactTracker(ArrayProcessor(grid32, threshold=200.0))
    p = hertz(grid32, [0, 0, 0], 3e-3, 4e4)
    tracker.update(1.0, p)
    for bad_t in (1.0, 0.5, float("nan")):
        with pytest.raises(RecordingError):
            tracker.update(bad_t, np.zeros(grid32.n))
    with pytest.raises(NonFiniteError):  # a bad frame also leaves the state alone
        tracker.update(1.5, np.full(grid32.n, np.nan))
    res, events = tracker.update(2.0, p)
    assert events == [] and res.contacts[0].id == 0 and tracker.active_ids == (0,)


def test_tracker_run_batch_matches_stream(grid32):
    t = np.arange(6) * 0.01
    frames = np.array([hertz(grid32, [(k - 3) * PITCH, 0, 0], 3e-3, 4e4) for k in range(6)])
    frames[4] = 0.0
    results, events = TaxelContactTracker(ArrayProcessor(grid32)).run(t, frames)
    stream = TaxelContactTracker(ArrayProcessor(grid32))
    stream_events = [e for k in range(6) for e in stream.update(t[k], frames[k])[1]]
    assert [(e.kind, e.id, e.t) for e in events] == [(e.kind, e.id, e.t) for e in stream_events]
    assert [(e.kind, e.id) for e in events] == [("onset", 0), ("release", 0), ("onset", 1)]
    assert len(results) == 6 and results[5].contacts[0].id == 1


# --- bad inputs -----------------------------------------------------------------------------


def test_bad_inputs(grid32):
    proc = ArrayProcessor(grid32)
    with pytest.raises(ShapeError):
        proc.process(np.zeros(grid32.n + 1))
    with pytest.raises(ShapeError):
        proc.process(np.zeros((32, 31)))
    with pytest.raises(ShapeError):
        proc.process(np.zeros(grid32.n), shear=np.zeros((grid32.n, 3)))
    with pytest.raises(ShapeError):
        proc.process("not numbers")
    p = np.zeros((32, 32))
    p[2, 5] = np.nan
    p[7, 1] = np.inf
    with pytest.raises(
        NonFiniteError, match=r"2 taxel\(s\): 69, 225 \(row, col: \(2, 5\), \(7, 1\)\)"
    ):
        proc.process(p)
    with pytest.raises(NonFiniteError, match="shear"):
        proc.process(np.zeros(grid32.n), shear=np.full((grid32.n, 2), np.nan))
    with pytest.raises(RecordingError):
        proc.process(np.zeros(grid32.n), t=float("inf"))


def test_bad_geometry_and_settings(grid32):
    with pytest.raises(GeometryError):
        TaxelArray.grid(4, 4, -1e-3)
    with pytest.raises(GeometryError):
        TaxelArray.grid(4, 4, 1e-3, taxel_area=0.0)
    with pytest.raises(InputError):
        TaxelArray.grid(0, 4, 1e-3)
    with pytest.raises(InputError):
        TaxelArray.grid(4, 4, 1e-3, T_link_array=np.ones((4, 4)))
    pos = np.zeros((2, 3))
    pos[1, 0] = 1e-3
    with pytest.raises(GeometryError):
        TaxelArray.from_points(pos, [[0, 0, 1.0], [0, 0, 0]], 1e-6)
    with pytest.raises(GeometryError):  # direct construction checks unit normals
        TaxelArray(pos, [[0, 0, 2.0], [0, 0, 1]], [[1.0, 0, 0]] * 2, [1e-6] * 2)
    with pytest.raises(ShapeError):
        TaxelArray(pos, [[0, 0, 1.0]] * 2, [[1.0, 0, 0]] * 2, [1e-6] * 2, shape=(3, 1))
    with pytest.raises(InputError):
        ArrayProcessor(grid32, connectivity=6)
    with pytest.raises(InputError):
        ArrayProcessor(grid32, min_taxels=0)
    with pytest.raises(GeometryError):
        ArrayProcessor(grid32, threshold=-1.0)
    with pytest.raises(InputError):
        TaxelContactTracker(ArrayProcessor(grid32), release_frames=0)
    with pytest.raises(GeometryError):
        TaxelContactTracker(ArrayProcessor(grid32), max_jump=-1.0)


def test_the_old_tracker_name_fails_naming_the_new_one():
    """``ContactTracker`` was renamed ``TaxelContactTracker`` in 0.2.0 (for one release)."""
    with pytest.raises(ImportError, match="renamed TaxelContactTracker"):
        from forcesense.tactile import ContactTracker
    with pytest.raises(ImportError, match="renamed TaxelContactTracker"):
        from forcesense.tactile.array import ContactTracker  # noqa: F401


# --- benchmark --------------------------------------------------------------------------------


def test_benchmark_quick():
    out = run_quick("bench_tactile_speed.py")
    check_finite(out)
    assert out["benchmark"] == "tactile_speed" and out["quick"] is True
    assert isinstance(out["pass"], bool)
    assert set(out["frames"]) == {"16x16", "32x32"}
    for f in out["frames"].values():
        assert 0 < f["median_us"] <= f["p99_us"]
        assert 0 < f["baseline_median_us"] <= f["baseline_p99_us"]
        assert f["target_us"] in (50.0, 200.0) and isinstance(f["pass"], bool)
        assert 1.0 <= f["mean_contacts"] <= 3.0
        assert f["agreement"]["cop_max_abs_m"] < 1e-9
        assert f["agreement"]["force_max_rel"] < 1e-9
        assert f["agreement"]["wrench_max_abs"] < 1e-9  # 1.8e-15 and 8.9e-16 today
        assert f["max_contacts"] == 3
        # timing, loose (shared 2-core machines): measured median 94-101 µs (16×16, target
        # 50 µs) and 107-114 µs (32×32, target 200 µs), 3.0-3.3× faster than the per-contact
        # scipy baseline in the same run
        assert f["median_us"] < 1000 and f["speedup"] > 1.5
    # the seeded frames hold 1-3 contacts, segmented into 2.06 (16×16) and 1.92 (32×32) per
    # frame on average today: a segmentation bug (merging or splitting blobs) moves these
    assert out["frames"]["16x16"]["mean_contacts"] == pytest.approx(2.0625, abs=0.1)
    assert out["frames"]["32x32"]["mean_contacts"] == pytest.approx(1.921875, abs=0.1)

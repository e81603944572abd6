import numpy as np
import pytest

from forcesense.errors import GeometryError, InputError, NonFiniteError, ShapeError
from forcesense.spatial import make_transform, rpy_to_rotation
from forcesense.tactile.explore import (
    ContactCloud,
    detect_contact_onset,
    estimate_stiffness,
)
from forcesense.tactile.primitives import (
    CylinderFit,
    PlaneFit,
    SphereFit,
    fit_best,
    fit_cylinder,
    fit_plane,
    fit_ransac,
    fit_sphere,
)
from forcesense.tactile.primitives.fits import _cylinder_chart, _sphere_rj

NOISE = 2e-4  # [m], 0.2 mm per axis


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def frame(n):
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = unit(np.cross(n, helper))
    return u, np.cross(n, u)


def sphere_cap(rng, centre, radius, pole, half_angle, n, noise=NOISE):
    """Points on the cap of half angle `half_angle` around `pole`, as a fingertip touches it."""
    pole = unit(pole)
    u, v = frame(pole)
    ct = rng.uniform(np.cos(half_angle), 1.0, n)  # uniform in area
    st = np.sqrt(1.0 - ct**2)
    ph = rng.uniform(0.0, 2.0 * np.pi, n)
    d = ct[:, None] * pole + st[:, None] * (np.cos(ph)[:, None] * u + np.sin(ph)[:, None] * v)
    return centre + radius * d + noise * rng.normal(size=(n, 3))


def cylinder_patch(rng, point, axis, radius, arc, length, n, noise=NOISE):
    axis = unit(axis)
    u, v = frame(axis)
    th = rng.uniform(-arc / 2, arc / 2, n)
    s = rng.uniform(-length / 2, length / 2, n)
    radial = np.cos(th)[:, None] * u + np.sin(th)[:, None] * v
    pts = point + s[:, None] * axis + radius * radial + noise * rng.normal(size=(n, 3))
    return pts, radial


def plane_patch(rng, normal, offset, size, n, noise=NOISE):
    normal = unit(normal)
    u, v = frame(normal)
    a, b = rng.uniform(-size / 2, size / 2, (2, n))
    return offset * normal + a[:, None] * u + b[:, None] * v + noise * rng.normal(size=(n, 3))


def with_outliers(rng, x, fraction):
    """Move `fraction` of the points 2–10 mm in random directions: mislocalised contacts."""
    x = x.copy()
    k = round(fraction * len(x))
    idx = rng.choice(len(x), size=k, replace=False)
    step = rng.normal(size=(k, 3))
    step *= rng.uniform(2e-3, 1e-2, (k, 1)) / np.linalg.norm(step, axis=1, keepdims=True)
    x[idx] += step
    is_outlier = np.zeros(len(x), dtype=bool)
    is_outlier[idx] = True
    return x, is_outlier


def angle(a, b):
    return float(np.arccos(np.clip(abs(unit(a) @ unit(b)), -1.0, 1.0)))


SPHERE_C = np.array([0.45, -0.05, 0.12])
SPHERE_R = 0.02
SPHERE_POLE = unit([0.2, -0.1, 1.0])
CYL_P = np.array([0.3, -0.1, 0.05])
CYL_A = unit([1.0, 0.3, 0.1])
CYL_R = 0.015
PLANE_N = unit([0.1, 0.2, 1.0])
PLANE_D = 0.3


def off_axis(p, point, axis):
    d = p - point
    return np.linalg.norm(d - (d @ axis) * axis)


# ------------------------------------------------------------------------ contact cloud


def test_cloud_transforms_points_normals_and_forces_by_hand():
    # Link 90° about z, at (1, 2, 3): x_link -> y_world, y_link -> -x_world.
    T = make_transform(rpy_to_rotation(0.0, 0.0, np.pi / 2), [1.0, 2.0, 3.0])
    cloud = ContactCloud()
    assert cloud.add([0.1, 0.0, 0.0], T, force=[0.0, 0.0, -2.0], normal_in_link=[2, 0, 0]) == 1
    assert cloud.add([[0.0, 0.2, 0.0], [0.0, 0.0, 0.3]], T, force=[1.5, 0.5]) == 2
    np.testing.assert_allclose(
        cloud.points, [[1.0, 2.1, 3.0], [0.8, 2.0, 3.0], [1.0, 2.0, 3.3]], atol=1e-15
    )
    np.testing.assert_allclose(cloud.forces, [2.0, 1.5, 0.5])
    assert cloud.normals is None  # the batch came without normals
    assert len(cloud) == 3
    assert not cloud.points.flags.writeable


def test_cloud_per_point_poses_normals_and_force_threshold():
    rng = np.random.default_rng(3)
    poses = np.stack(
        [make_transform(rpy_to_rotation(*rng.normal(size=3)), rng.normal(size=3)) for _ in range(5)]
    )
    p_link = rng.normal(size=(5, 3))
    n_link = rng.normal(size=(5, 3))
    cloud = ContactCloud(min_force=0.1)
    kept = cloud.add(p_link, poses, force=[1.0, 0.05, 0.2, 0.0, 3.0], normal_in_link=n_link)
    assert kept == 3 and cloud.n_rejected == 2
    keep = [0, 2, 4]
    want = np.einsum("nij,nj->ni", poses[keep, :3, :3], p_link[keep]) + poses[keep, :3, 3]
    np.testing.assert_allclose(cloud.points, want, atol=1e-14)
    want_n = np.einsum("nij,nj->ni", poses[keep, :3, :3], n_link[keep])
    want_n /= np.linalg.norm(want_n, axis=1, keepdims=True)
    np.testing.assert_allclose(cloud.normals, want_n, atol=1e-14)
    cloud.clear()
    assert len(cloud) == 0 and cloud.points.shape == (0, 3)


def test_cloud_of_sphere_touches_fits_a_sphere():
    rng = np.random.default_rng(4)
    cloud = ContactCloud(min_force=0.05)
    for x in sphere_cap(rng, SPHERE_C, SPHERE_R, SPHERE_POLE, np.radians(30), 300):
        # Contact seen 5 mm along the link's z axis of a randomly turned link.
        R = rpy_to_rotation(*rng.uniform(-np.pi, np.pi, 3))
        p_link = np.array([0.0, 0.0, 0.005])
        T = make_transform(R, x - R @ p_link)
        cloud.add(p_link, T, force=rng.uniform(0.5, 2.0))
    sel = cloud.fit()
    assert isinstance(sel.best, SphereFit)
    assert abs(sel.best.radius - SPHERE_R) < 5e-4
    assert isinstance(cloud.fit("sphere", weighted=False), SphereFit)


@pytest.mark.parametrize(
    ("pose", "exc"),
    [
        (np.diag([1.0, 1.0, 1.1, 1.0]), InputError),  # not orthonormal
        (np.diag([1.0, 1.0, -1.0, 1.0]), InputError),  # reflection
        (np.vstack([np.eye(4)[:3], [0.0, 0.0, 1.0, 1.0]]), InputError),  # bad last row
        (np.eye(3), ShapeError),
        (np.full((4, 4), np.nan), NonFiniteError),
    ],
)
def test_cloud_refuses_bad_poses(pose, exc):
    with pytest.raises(exc):
        ContactCloud().add([0.0, 0.0, 0.0], pose, force=1.0)


def test_cloud_refuses_bad_points_and_forces():
    cloud = ContactCloud()
    with pytest.raises(NonFiniteError):
        cloud.add([np.nan, 0.0, 0.0], np.eye(4), force=1.0)
    with pytest.raises(ShapeError):
        cloud.add([[0.0, 0.0]], np.eye(4), force=1.0)
    with pytest.raises(InputError):
        cloud.add([0.0, 0.0, 0.0], np.eye(4), force=-1.0)
    with pytest.raises(ShapeError):
        cloud.add([[0.0, 0.0, 0.0]] * 2, np.eye(4), force=[1.0, 1.0, 1.0])
    with pytest.raises(InputError):
        cloud.add([0.0, 0.0, 0.0], np.eye(4), force=1.0, normal_in_link=[0.0, 0.0, 0.0])
    with pytest.raises(InputError):
        ContactCloud(min_force=-1.0)
    assert len(cloud) == 0


# ------------------------------------------------------------------------ primitive fits


def test_jacobians_match_finite_differences():
    rng = np.random.default_rng(5)
    x, _ = cylinder_patch(rng, CYL_P, CYL_A, CYL_R, np.radians(90), 0.04, 30)
    fun = _cylinder_chart(x, unit(CYL_A + np.array([0.01, -0.02, 0.0])), CYL_P + 1e-3)
    th = np.array([0.02, -0.01, 1e-3, -2e-3, 0.014])
    for f in (fun, lambda t: _sphere_rj(x, t)):
        t0 = th if f is fun else np.r_[SPHERE_C, SPHERE_R]
        J = f(t0)[1]
        h = 1e-7
        num = np.column_stack(
            [(f(t0 + h * e)[0] - f(t0 - h * e)[0]) / (2 * h) for e in np.eye(len(t0))]
        )
        np.testing.assert_allclose(J, num, atol=1e-6)


def test_fits_recover_known_primitives_from_partial_patches():
    rng = np.random.default_rng(6)
    plane = fit_plane(plane_patch(rng, PLANE_N, PLANE_D, 0.03, 200))
    assert isinstance(plane, PlaneFit)
    assert angle(plane.normal, PLANE_N) < np.radians(0.5)
    assert abs(plane.offset - PLANE_D) < 1e-4 and plane.normal @ PLANE_N > 0
    assert plane.rms == pytest.approx(NOISE, rel=0.2)

    # A 60° cap (half angle 30°) of a 20 mm sphere.
    sphere = fit_sphere(sphere_cap(rng, SPHERE_C, SPHERE_R, SPHERE_POLE, np.radians(30), 400))
    assert abs(sphere.radius - SPHERE_R) < 5e-4
    assert np.linalg.norm(sphere.centre - SPHERE_C) < 5e-4
    assert sphere.rms == pytest.approx(NOISE, rel=0.2)

    # A 90° arc, 40 mm long, of a 15 mm cylinder, with and without measured normals.
    x, radial = cylinder_patch(rng, CYL_P, CYL_A, CYL_R, np.radians(90), 0.04, 300)
    for normals in (None, radial):
        cyl = fit_cylinder(x, normals=normals)
        assert isinstance(cyl, CylinderFit)
        assert angle(cyl.axis, CYL_A) < np.radians(1.0)
        assert abs(cyl.radius - CYL_R) < 5e-4
        assert off_axis(cyl.axis_point, CYL_P, CYL_A) < 5e-4
        assert cyl.rms == pytest.approx(NOISE, rel=0.2)
        np.testing.assert_allclose(np.abs(cyl.distance(x)), np.abs(cyl.residuals))


def test_reported_std_matches_monte_carlo_error():
    rng = np.random.default_rng(7)
    err = {k: [] for k in ("n", "d", "c", "r", "a", "p", "rc")}
    std = {k: [] for k in err}
    for _ in range(30):
        f = fit_plane(plane_patch(rng, PLANE_N, PLANE_D, 0.03, 150))
        err["n"].append(angle(f.normal, PLANE_N))
        std["n"].append(f.normal_std)
        err["d"].append(f.offset - PLANE_D)
        std["d"].append(f.offset_std)
        s = fit_sphere(sphere_cap(rng, SPHERE_C, SPHERE_R, SPHERE_POLE, np.radians(30), 150))
        err["c"].append(np.linalg.norm(s.centre - SPHERE_C))
        std["c"].append(np.linalg.norm(s.centre_std))
        err["r"].append(s.radius - SPHERE_R)
        std["r"].append(s.radius_std)
        c = fit_cylinder(cylinder_patch(rng, CYL_P, CYL_A, CYL_R, np.radians(90), 0.04, 150)[0])
        err["a"].append(angle(c.axis, CYL_A))
        std["a"].append(c.axis_std)
        err["p"].append(off_axis(c.axis_point, CYL_P, CYL_A))
        std["p"].append(c.axis_point_std)
        err["rc"].append(c.radius - CYL_R)
        std["rc"].append(c.radius_std)
    for k in err:
        # RMS of the actual error against the RMS of the reported std.
        ratio = np.sqrt(np.mean(np.square(err[k])) / np.mean(np.square(std[k])))
        assert 0.5 < ratio < 2.0, (k, ratio)


def test_fit_best_picks_the_right_primitive():
    rng = np.random.default_rng(8)
    clouds = {
        "plane": plane_patch(rng, PLANE_N, PLANE_D, 0.03, 200),
        "sphere": sphere_cap(rng, SPHERE_C, SPHERE_R, SPHERE_POLE, np.radians(30), 200),
        "cylinder": cylinder_patch(rng, CYL_P, CYL_A, CYL_R, np.radians(90), 0.04, 200)[0],
    }
    for kind, x in clouds.items():
        sel = fit_best(x)
        assert sel.best.kind == kind, (kind, sel.bic)
        assert set(sel.fits) == {"plane", "sphere", "cylinder"}
    # Exactly flat points: only the plane can be fitted, and the others say why.
    flat = plane_patch(rng, [0, 0, 1], 0.1, 0.03, 50, noise=0.0)
    sel = fit_best(flat)
    assert sel.best.kind == "plane" and set(sel.failed) == {"sphere", "cylinder"}
    assert "coplanar" in sel.failed["sphere"]


@pytest.mark.parametrize("kind", ["plane", "sphere", "cylinder"])
def test_ransac_survives_20_percent_outliers(kind):
    rng = np.random.default_rng(9)
    if kind == "plane":
        x = plane_patch(rng, PLANE_N, PLANE_D, 0.03, 300)
    elif kind == "sphere":
        x = sphere_cap(rng, SPHERE_C, SPHERE_R, SPHERE_POLE, np.radians(30), 300)
    else:
        x = cylinder_patch(rng, CYL_P, CYL_A, CYL_R, np.radians(90), 0.04, 300)[0]
    x, is_out = with_outliers(rng, x, 0.2)
    fit = fit_ransac(x, kind, threshold=1e-3, rng=np.random.default_rng(10))
    assert fit.inliers[~is_out].mean() > 0.97
    # Moved mostly along the surface, some outliers stay within 0.6 mm of it: no test can tell.
    assert fit.inliers[is_out].mean() < 0.25
    assert fit.residuals.shape == (len(x),)
    if isinstance(fit, PlaneFit):
        assert angle(fit.normal, PLANE_N) < np.radians(1.0)
        assert abs(fit.offset - PLANE_D) < 3e-4
    elif isinstance(fit, SphereFit):
        # A 60° cap conditions the radius poorly (std ≈ 0.2 mm); outliers near the surface
        # just outside the cap add bias; plain least squares is off by several mm.
        assert abs(fit.radius - SPHERE_R) < 1e-3
    else:
        assert angle(fit.axis, CYL_A) < np.radians(1.0)
        assert abs(fit.radius - CYL_R) < 5e-4
    # The plain least-squares fit is visibly pulled by the same outliers.
    plain = {"plane": fit_plane, "sphere": fit_sphere, "cylinder": fit_cylinder}[kind](x)
    assert plain.rms > 5 * fit.rms


def test_robust_loss_resists_outliers():
    rng = np.random.default_rng(11)
    x = sphere_cap(rng, SPHERE_C, SPHERE_R, SPHERE_POLE, np.radians(30), 300)
    x, is_out = with_outliers(rng, x, 0.2)
    fit = fit_sphere(x, loss="soft_l1", f_scale=NOISE)
    assert abs(fit.radius - SPHERE_R) < 1.5e-3  # radius std of a 60° cap ≈ 0.3 mm here
    assert fit.inliers[~is_out].mean() > 0.95
    assert abs(fit_sphere(x).radius - SPHERE_R) > abs(fit.radius - SPHERE_R)
    plane = fit_plane(
        with_outliers(rng, plane_patch(rng, PLANE_N, PLANE_D, 0.03, 200), 0.2)[0], loss="huber"
    )
    assert angle(plane.normal, PLANE_N) < np.radians(1.0)


def test_fits_refuse_degenerate_and_bad_input():
    rng = np.random.default_rng(12)
    line = np.outer(np.linspace(0, 1, 10), [1.0, 2.0, 3.0])
    with pytest.raises(GeometryError, match="collinear"):
        fit_plane(line)
    flat = plane_patch(rng, [0, 0, 1], 0.1, 0.03, 20, noise=0.0)
    with pytest.raises(GeometryError, match="coplanar"):
        fit_sphere(flat)
    with pytest.raises(GeometryError, match="coplanar"):
        fit_cylinder(flat)
    with pytest.raises(InputError, match="at least 4"):
        fit_sphere(flat[:3])
    with pytest.raises(InputError, match="at least 3"):
        fit_plane(flat[:2])
    with pytest.raises(InputError, match="at least 5"):
        fit_cylinder(flat[:4])
    bad = flat.copy()
    bad[3, 1] = np.nan
    with pytest.raises(NonFiniteError):
        fit_plane(bad)
    with pytest.raises(ShapeError):
        fit_plane(flat[:, :2])
    with pytest.raises(InputError):
        fit_plane(flat, weights=-np.ones(len(flat)))
    with pytest.raises(InputError, match="loss"):
        fit_plane(flat, loss="l2")
    with pytest.raises(InputError, match="primitive"):
        fit_ransac(flat, "cone", threshold=1e-3)
    with pytest.raises(GeometryError):
        fit_ransac(flat, "plane", threshold=-1.0)


# ------------------------------------------------------------------------ stiffness


def press_and_release(n=200):
    """Indenter from −1 mm to 3 mm and back [m]; the contact starts at 0.4 mm."""
    return np.r_[np.linspace(-1e-3, 3e-3, n), np.linspace(3e-3, -1e-3, n)], 0.4e-3


def test_linear_stiffness_with_unknown_onset_spikes_and_unloading():
    rng = np.random.default_rng(13)
    d, d0 = press_and_release()
    k = 2000.0  # [N/m]
    f = k * np.maximum(d - d0, 0.0) + 0.01 * rng.normal(size=d.size)
    f[::37] += 0.5  # spikes, one of them before the contact
    fit = estimate_stiffness(d, f)
    assert fit.unit == "N/m"
    assert fit.value == pytest.approx(k, rel=0.01)
    assert abs(fit.onset - d0) < 2e-5
    assert fit.rms == pytest.approx(0.01, rel=0.3)
    assert d[fit.contact_index] > d0  # the spike at sample 0 is not the contact
    np.testing.assert_allclose(fit.predict([0.0, fit.onset + 1e-3]), [0.0, fit.value * 1e-3])
    loading = estimate_stiffness(d, f, branch="loading")
    assert loading.value == pytest.approx(k, rel=0.02)
    assert loading.used[d.size // 2 + 10 :].sum() == 0


def test_hertz_modulus_and_std_consistency():
    rng = np.random.default_rng(14)
    d, d0 = press_and_release()
    R, E = 5e-3, 2e5  # silicone under a 5 mm sphere
    values, stds = [], []
    for _ in range(30):
        f = 4 / 3 * E * np.sqrt(R) * np.maximum(d - d0, 0.0) ** 1.5
        f = f + 0.005 * rng.normal(size=d.size)
        fit = estimate_stiffness(d, f, "hertz", indenter_radius=R)
        values.append(fit.value)
        stds.append(fit.std)
    assert abs(np.mean(values) / E - 1) < 0.01
    assert abs(fit.onset - d0) < 2e-5 and fit.unit == "Pa"
    ratio = np.sqrt(np.mean((np.array(values) - E) ** 2) / np.mean(np.square(stds)))
    assert 0.5 < ratio < 2.0
    assert fit.youngs_modulus(0.5) == pytest.approx(0.75 * fit.value)
    known = estimate_stiffness(d - d0, f, "hertz", indenter_radius=R, onset="known")
    assert known.value == pytest.approx(E, rel=0.02) and known.onset == 0.0


def test_stiffness_refuses_bad_input():
    d, d0 = press_and_release(20)
    f = 1000.0 * np.maximum(d - d0, 0.0)
    with pytest.raises(GeometryError):
        estimate_stiffness(d, f, "hertz")
    with pytest.raises(InputError, match="model"):
        estimate_stiffness(d, f, "maxwell")
    with pytest.raises(InputError, match="positive"):
        estimate_stiffness(d, -f)
    with pytest.raises(ShapeError):
        estimate_stiffness(d, f[:-1])
    bad = f.copy()
    bad[2] = np.nan
    with pytest.raises(NonFiniteError):
        estimate_stiffness(d, bad)
    with pytest.raises(InputError, match="threshold"):
        detect_contact_onset(f, 10.0)
    assert detect_contact_onset([0, 1, 0, 1, 1, 1], 0.5, n_consecutive=3) == 3

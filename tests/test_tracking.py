"""Contact tracking (particle filter) against truth in pure kinematics: τ = J_pᵀ·f + noise."""

import time

import numpy as np
import pytest

from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.robot import load_robot
from forcesense.sensorless.contact.localization import SurfaceSampling
from forcesense.sensorless.contact.tracking import ContactTracker, TrackState
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate

LINKS = ["panda_link5", "panda_link6", "panda_link7"]
SIGMA = 0.02  # torque noise [N·m]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


@pytest.fixture(scope="module")
def sampling(panda):
    return SurfaceSampling.from_robot(panda, LINKS, spacing=0.01)


def closest_on_mesh(mesh, p):
    """Exact closest point of a mesh to p and that triangle's normal (brute force, written anew)."""
    V, F = mesh.vertices, mesh.faces
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    best, point, normal = np.inf, None, None
    for k in range(len(F)):
        n = mesh.normals[k]
        x = p - (p - a[k]) @ n * n
        M = np.c_[b[k] - a[k], c[k] - a[k]]
        v, w = np.linalg.lstsq(M, x - a[k], rcond=None)[0]
        cands = [x] if v >= 0 and w >= 0 and v + w <= 1 else []
        for s0, s1 in ((a[k], b[k]), (b[k], c[k]), (c[k], a[k])):
            e = s1 - s0
            cands.append(s0 + np.clip((p - s0) @ e / (e @ e), 0, 1) * e)
        for y in cands:
            d = np.linalg.norm(p - y)
            if d < best:
                best, point, normal = d, y, n
    return point, normal


def surface_path(robot, sampling, link, q_of, rng, n, step=0.001):
    """A path of n points on the link's mesh, ``step`` [m] apart, touchable along q_of(k)."""
    s, mesh = sampling[link], robot.link_meshes[link]
    for _ in range(50):
        i = int(rng.integers(len(s)))
        p, nrm = s.points[i].copy(), s.normals[i]
        d = rng.normal(size=3)
        d -= d @ nrm * nrm
        d /= np.linalg.norm(d)
        pts, normals = [], []
        for _ in range(n):
            pts.append(p)
            normals.append(nrm)
            p2, nrm2 = closest_on_mesh(mesh, p + step * d)
            d = p2 - p
            d -= d @ nrm2 * nrm2
            if np.linalg.norm(d) < 1e-9:
                break
            d /= np.linalg.norm(d)
            p, nrm = p2, nrm2
        if len(pts) == n and all(
            robot.touchable(q_of(k), link, pts[k][None], 3e-3)[0] for k in range(0, n, 10)
        ):
            return np.array(pts), np.array(normals)
    raise RuntimeError("no touchable path found")  # pragma: no cover


def torques(robot, q, link, p_link, n_link, rng, magnitude=10.0):
    """τ = J_pᵀ·f + noise for a force pushing into the surface (some friction), and p_world."""
    T = robot.frame_pose(q, link)
    n = T[:3, :3] @ n_link
    t = np.cross(n, [0.3, 0.5, 0.8])
    f = magnitude * (-n + 0.2 * t / np.linalg.norm(t))
    tau = robot.point_jacobian(q, link, p_link)[:3].T @ f + rng.normal(0.0, SIGMA, robot.nv)
    return tau, T[:3, :3] @ p_link + T[:3, 3], f


# link 5 is seen by five joints only: five equations for five contact parameters, the point
# is weakly determined (a wider posterior, ``spread`` ~1 cm), hence its looser median
CASES = [("panda_link5", 1, 0.015, 3.0), ("panda_link6", 2, 0.006, 1.5),
         ("panda_link7", 3, 0.006, 1.5)]  # fmt: skip


@pytest.mark.parametrize(("link", "seed", "median", "force"), CASES)
def test_follows_a_sliding_contact_with_onset_and_release(
    panda, sampling, link, seed, median, force
):
    rng = np.random.default_rng(seed)
    q0, dq = panda.random_configuration(rng), rng.normal(0.0, 0.002, panda.nv)

    def q_of(k):
        return q0 + k * dq

    n_touch, before = 120, 10
    pts, normals = surface_path(panda, sampling, link, lambda j: q_of(j + before), rng, n_touch)
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, n_particles=100, seed=seed)
    errors, forces, events = [], [], {}
    for k in range(before + n_touch + 10):
        q = q_of(k)
        j = k - before
        if 0 <= j < n_touch:
            tau, p_world, f = torques(panda, q, link, pts[j], normals[j], rng)
        else:
            tau = rng.normal(0.0, SIGMA, panda.nv)
        state = tracker.update(q, tau)
        assert isinstance(state, TrackState)
        if state.event:
            events.setdefault(state.event, k)
        if 0 <= j < n_touch:
            assert state.contact, k
            assert state.link == link, (k, state.link)
            errors.append(np.linalg.norm(state.point_in_world - p_world))
            forces.append(np.linalg.norm(state.force_in_world - f))
            assert np.all(np.isfinite([state.chi2, state.n_eff, state.spread]))
        else:
            assert not state.contact, k
            assert state.link is None and state.point_in_world is None
    rms = float(np.sqrt(np.mean(np.square(errors))))
    assert rms < 0.02, rms  # the issue: follows the sliding point (~2 cm RMS)
    assert np.median(errors) < median, np.median(errors)
    assert np.median(forces) < force, np.median(forces)  # of 10 N
    print(
        f"{link}: RMS {1e3 * rms:.1f} mm, median {1e3 * np.median(errors):.1f} mm, "
        f"force error median {np.median(forces):.2f} N"
    )
    assert events == {"onset": before, "release": before + n_touch}, events


def test_a_switch_of_link_is_followed_within_a_few_updates(panda, sampling):
    rng = np.random.default_rng(7)
    q0, dq = panda.random_configuration(rng), rng.normal(0.0, 0.002, panda.nv)
    n7, n5 = 40, 40
    p7, n7s = surface_path(panda, sampling, "panda_link7", lambda k: q0 + k * dq, rng, n7)
    p5, n5s = surface_path(panda, sampling, "panda_link5", lambda k: q0 + (k + n7) * dq, rng, n5)
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, seed=7)
    links, errors = [], []
    for k in range(n7 + n5):
        q = q0 + k * dq
        link, p, n = ("panda_link7", p7[k], n7s[k]) if k < n7 else (
            "panda_link5", p5[k - n7], n5s[k - n7])  # fmt: skip
        tau, p_world, _ = torques(panda, q, link, p, n, rng)
        state = tracker.update(q, tau)
        assert state.contact
        links.append(state.link)
        if k >= n7 + 3:
            errors.append(np.linalg.norm(state.point_in_world - p_world))
    assert links[5:n7] == ["panda_link7"] * (n7 - 5)
    assert links[n7 + 3 :] == ["panda_link5"] * (n5 - 3), links[n7:]
    assert float(np.sqrt(np.mean(np.square(errors)))) < 0.02


def test_noise_alone_is_no_contact_and_the_seed_makes_it_repeatable(panda, sampling):
    rng = np.random.default_rng(11)
    q = panda.random_configuration(rng)
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, seed=0)
    for _ in range(200):
        state = tracker.update(q, rng.normal(0.0, SIGMA, panda.nv))
        assert not state.contact and state.event is None and state.n_eff == 0.0
    s = sampling["panda_link6"]
    runs = []
    for _ in range(2):
        tr = ContactTracker(panda, sampling, torque_noise=SIGMA, seed=np.random.default_rng(5))
        noise = np.random.default_rng(9)
        out = []
        for k in range(15):
            tau, _, _ = torques(panda, q, "panda_link6", s.points[50 + k], s.normals[50 + k], noise)
            out.append(tr.update(q, tau).point_in_world)
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_update_time(panda, sampling):
    rng = np.random.default_rng(4)
    q0, dq = panda.random_configuration(rng), rng.normal(0.0, 0.002, panda.nv)
    pts, normals = surface_path(panda, sampling, "panda_link6", lambda k: q0 + k * dq, rng, 60)
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, n_particles=100, seed=4)
    inputs = [(q0 + k * dq, torques(panda, q0 + k * dq, "panda_link6", pts[k], normals[k], rng)[0])
              for k in range(60)]  # fmt: skip
    times = []
    for q, tau in inputs * 5:
        t0 = time.perf_counter()
        state = tracker.update(q, tau)
        dt = time.perf_counter() - t0
        if not state.relocalized:
            times.append(dt)
    median = float(np.median(times))
    print(
        f"ContactTracker.update median {1e3 * median:.3f} ms ({1 / median:.0f} Hz), 100 particles"
    )
    assert median < 5e-3  # loose for CI; ~0.4 ms on one core (the target: 0.5 ms)


def test_estimate_input_and_reset(panda, sampling):
    q = np.zeros(panda.nv)
    s = sampling["panda_link7"]
    rng = np.random.default_rng(2)
    tau, _, _ = torques(panda, q, "panda_link7", s.points[10], s.normals[10], rng)
    tracker = ContactTracker(panda, sampling, torque_noise=np.full(panda.nv, SIGMA), seed=1)
    state = tracker.update(q, ExternalTorqueEstimate(1.5, tau))
    assert state.contact and state.t == 1.5 and state.event == "onset" and state.relocalized
    assert tracker.in_contact
    tracker.reset()
    assert not tracker.in_contact
    assert tracker.update(q, tau).event == "onset"
    cov = ContactTracker(panda, sampling, torque_noise=np.eye(panda.nv) * SIGMA**2, seed=1)
    assert cov.update(q, tau).contact


def test_bad_inputs_raise_clear_errors(panda, sampling):
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA)
    q, tau = np.zeros(panda.nv), np.zeros(panda.nv)
    with pytest.raises(ShapeError):
        tracker.update(np.zeros(3), tau)
    with pytest.raises(ShapeError):
        tracker.update(q, np.zeros(panda.nv + 1))
    with pytest.raises(NonFiniteError):
        tracker.update(q, np.full(panda.nv, np.nan))
    with pytest.raises(NonFiniteError):
        tracker.update(np.full(panda.nv, np.inf), tau)
    bad = [
        {"n_particles": 5}, {"n_particles": 100.0}, {"n_particles": True}, {"diffusion": 0.0},
        {"diffusion": np.nan}, {"friction": -1.0}, {"reseed_fraction": 0.9},
        {"onset_chi2": -1.0}, {"release_chi2": 1e9}, {"refit_chi2": 0.0}, {"seed": "x"},
        {"links": []}, {"links": ["panda_link5", "panda_link5"]}, {"links": ["panda_link2"]},
        {"torque_noise": -0.1}, {"localizer": object()}, {"window": 1}, {"window": True},
        {"window": 32.0}, {"window_margin": -1.0}, {"jump_probability": 0.0},
        {"jump_probability": 2.0},
    ]  # fmt: skip
    for kwargs in bad:
        args = {"torque_noise": SIGMA, **kwargs}
        with pytest.raises(InputError):
            ContactTracker(panda, sampling, **args)
    with pytest.raises(ShapeError):
        ContactTracker(panda, sampling, torque_noise=np.ones(3))
    with pytest.raises(InputError):
        ContactTracker(panda, sampling, torque_noise=-np.eye(panda.nv))
    with pytest.raises(InputError):
        ContactTracker(panda, object(), torque_noise=SIGMA)  # type: ignore[arg-type]
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, links="panda_link6")
    assert tracker.links == ("panda_link6",)


def test_settle_factor_relocalizes_once_when_the_force_has_grown(panda):
    """With settle_factor, one more cold start once |L·τ|² has grown that much since onset."""
    from forcesense.sensorless.contact.localization import SurfaceSampling
    from forcesense.sensorless.contact.tracking import ContactTracker
    from forcesense.sim.scenarios import home, into_surface, surface_point

    rng = np.random.default_rng(3)
    q = home(panda)
    link = "panda_link7"
    p, _, n = surface_point(panda, link, q, rng)
    f = into_surface(n, 1.0, rng)
    J = panda.point_jacobian(q, link, p)[:3]
    sampling = SurfaceSampling.from_robot(panda, ["panda_link6", link])
    tracker = ContactTracker(panda, sampling, torque_noise=0.02, settle_factor=4.0, window=None,
                             seed=0)  # fmt: skip
    relocalized = []
    for k in range(40):  # the force ramps from 1 N to 10 N
        scale = min(1.0 + k * 0.5, 10.0)
        st = tracker.update(q, J.T @ (scale * f) + rng.normal(0, 0.02, panda.nv))
        relocalized.append(st.relocalized)
    assert relocalized[0] and sum(relocalized) == 2  # the onset, then once when settled


def _press(panda, link, q, p, n, rng, *, hold=250, ramp=50):
    """τ per update of a press at a fixed point: a ramp to 10 N, a hold, then no contact."""
    T = panda.frame_pose(q, link)
    f = 10.0 * (T[:3, :3] @ -n)
    J = panda.point_jacobian(q, link, p)[:3].T
    scale = np.concatenate([np.linspace(0.1, 1.0, ramp), np.ones(hold)])
    return [J @ (s * f) + rng.normal(0.0, SIGMA, panda.nv) for s in scale]


def _press_error(panda, sampling, q, taus, p_world, window):
    """Median distance [m] of the tracked point from the press over its last 100 updates."""
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, diffusion=0.001,
                             window=window, seed=1)  # fmt: skip
    e = []
    for k, tau in enumerate(taus):
        st = tracker.update(q, tau)
        if k >= len(taus) - 100:
            e.append(np.linalg.norm(st.point_in_world - p_world) if st.contact else 1.0)
    return float(np.median(e))


def test_window_relocalization_pins_a_static_press(panda, sampling):
    """Presses held still near the top of link 5 that the particles alone leave centimetres
    off (or on another link): the mean τ of a window has 1/√32 of the noise, and
    relocalizing from it pins a third of them or more and loses none (bench_touch.py:
    presses 78 → 93 %)."""
    from forcesense.sensorless.touch import closest_points_on_mesh

    rng = np.random.default_rng(21)
    mesh = panda.link_meshes["panda_link5"]
    with_w, without, tries = [], [], 0
    while len(with_w) < 6 and tries < 120:
        tries += 1
        p, face = closest_points_on_mesh(
            mesh, np.array([0.0, 0.12, -0.03]) + rng.normal(0, 0.003, 3)
        )
        n = mesh.normals[int(np.ravel(face)[0])]
        q = panda.random_configuration(rng)
        if not panda.touchable(q, "panda_link5", p[None], 3e-3)[0]:
            continue
        T = panda.frame_pose(q, "panda_link5")
        p_world = T[:3, :3] @ p + T[:3, 3]
        taus = _press(panda, "panda_link5", q, p, n, rng)
        e0 = _press_error(panda, sampling, q, taus, p_world, None)
        if e0 < 0.03:
            continue  # the particles alone find it: no case for the window
        without.append(e0)
        with_w.append(_press_error(panda, sampling, q, taus, p_world, 32))
    assert len(with_w) == 6, tries
    # some stay on a second fit as good as the true one even for the mean τ (ambiguous)
    assert sum(e < 0.02 for e in with_w) >= 2, (with_w, without)
    assert all(a <= b + 0.005 for a, b in zip(with_w, without, strict=True)), (with_w, without)


def test_redrawn_particles_need_a_much_better_fit_to_take_over(panda, sampling):
    """jump_probability: a redrawn particle's weight carries jump/reseed_fraction."""
    rng = np.random.default_rng(4)
    q = panda.random_configuration(rng)
    s = sampling["panda_link6"]
    tau, _, _ = torques(panda, q, "panda_link6", s.points[40], s.normals[40], rng)
    tracker = ContactTracker(panda, sampling, torque_noise=SIGMA, reseed_fraction=0.1,
                             jump_probability=1e-3, seed=0)  # fmt: skip
    tracker.update(q, tau)
    before = tracker._logw.copy()
    tracker._move()
    changed = tracker._logw != before
    assert changed.sum() == 10
    assert np.allclose(tracker._logw[changed], np.max(before) + np.log(1e-3 / 0.1))

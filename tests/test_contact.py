import numpy as np
import pinocchio as pin
import pytest

from forcesense.errors import (
    GeometryError,
    InputError,
    NonFiniteError,
    ObservabilityError,
    ShapeError,
)
from forcesense.robot import load_robot
from forcesense.robot.meshes import point_mesh_distance
from forcesense.sensorless.contact.end_effector import end_effector_wrench
from forcesense.sensorless.contact.observability import describe_direction
from forcesense.sensorless.contact.solve import DEFAULT_DAMPING, damping_value
from forcesense.sensorless.contact.wrench import (
    ContactWrenchEstimator,
    build_contact_problem,
    check_contact_point,
    contact_jacobian,
    contact_mask,
    estimate_contact_wrench,
    solve_contact_problem,
)
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate
from forcesense.sim import JointReference, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home
from forcesense.spatial import invert_transform

SIGMA = 0.05  # torque noise [N·m]


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda")


def op_frame_jacobian(robot, q, link, p):
    """Pinocchio's own Jacobian of an OP_FRAME placed at the point (on a copy of the model)."""
    m = robot.model.copy()
    lid = m.getFrameId(link)
    fr = m.frames[lid]
    placement = fr.placement * pin.SE3(np.eye(3), np.asarray(p, dtype=float))
    fid = m.addFrame(pin.Frame("c", fr.parentJoint, lid, placement, pin.FrameType.OP_FRAME))
    return pin.computeFrameJacobian(m, m.createData(), q, fid, pin.LOCAL_WORLD_ALIGNED)


def shoulder(robot, q):
    """World position of the joint-2 origin, where the axes of joints 1-3 meet."""
    pin.forwardKinematics(robot.model, robot.data, q)
    return np.array(robot.data.oMi[robot.model.getJointId("panda_joint2")].translation)


def to_world(robot, q, link, p):
    T = robot.frame_pose(q, link)
    return T[:3, :3] @ p + T[:3, 3]


# ------------------------------------------------------------------------------ Jacobian


@pytest.mark.parametrize("link", ["panda_link2", "panda_link5", "panda_link7", "panda_hand_tcp"])
def test_contact_jacobian_matches_pinocchio_frame_and_finite_differences(panda, link):
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(3):
        q = panda.random_configuration(rng)
        p = rng.normal(scale=0.1, size=3)
        J = contact_jacobian(panda, q, link, p)
        assert J.shape == (6, panda.nv)
        np.testing.assert_allclose(J, op_frame_jacobian(panda, q, link, p), atol=1e-12)
        np.testing.assert_allclose(J, panda.point_jacobian(q, link, p), atol=1e-12)
        for j in range(panda.nv):
            dq = np.zeros(panda.nv)
            dq[j] = h
            Tp, Tm = panda.frame_pose(q + dq, link), panda.frame_pose(q - dq, link)
            v = (Tp[:3, :3] @ p + Tp[:3, 3] - Tm[:3, :3] @ p - Tm[:3, 3]) / (2 * h)
            w = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)
            np.testing.assert_allclose(J[:3, j], v, atol=1e-7)
            np.testing.assert_allclose(J[3:, j], w, atol=1e-7)


def test_estimator_uses_the_same_jacobian_and_follows_a_moved_point(panda):
    rng = np.random.default_rng(2)
    q = panda.random_configuration(rng)
    est = ContactWrenchEstimator(panda, "panda_link6", [0.01, 0.02, 0.03], model="wrench")
    J = est.update(q, np.zeros(7)).jacobian
    np.testing.assert_allclose(J, contact_jacobian(panda, q, "panda_link6", [0.01, 0.02, 0.03]))
    est.set_point([0.05, -0.02, 0.0])
    J = est.update(q, np.zeros(7)).jacobian
    np.testing.assert_allclose(J, contact_jacobian(panda, q, "panda_link6", [0.05, -0.02, 0.0]))


# ------------------------------------------------------------------------------ surfaces


def test_point_mesh_distance_on_one_triangle():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    f = np.array([[0, 1, 2]])
    cases = {
        (0.2, 0.2, 0.5): 0.5,  # above the face
        (0.2, 0.2, -0.3): 0.3,  # below it
        (2.0, 0.0, 0.0): 1.0,  # beyond a vertex
        (0.5, -1.0, 0.0): 1.0,  # beside an edge
        (1.0, 1.0, 0.0): np.sqrt(0.5),  # beside the hypotenuse
    }
    rng = np.random.default_rng(0)
    uv = rng.random((200000, 2))
    uv = uv[uv.sum(axis=1) <= 1]
    dense = uv[:, :1] * v[1] + uv[:, 1:] * v[2]
    for p, d in cases.items():
        got = point_mesh_distance(np.array(p), v, f)
        assert got == pytest.approx(d, abs=1e-12)
        assert np.min(np.linalg.norm(dense - p, axis=1)) == pytest.approx(d, abs=5e-3)


def test_contact_point_must_lie_on_the_link(panda):
    mesh = panda.link_meshes["panda_link6"]
    pts, normals = mesh.sample_surface(5, np.random.default_rng(0))
    for p in pts:
        assert check_contact_point(panda, "panda_link6", p) < 1e-9
    off = pts[0] + 0.05 * normals[0]
    d = point_mesh_distance(off, mesh.vertices, mesh.faces)
    msg = rf"contact point not on link panda_link6 \(distance {d * 1e3:.1f} mm"
    with pytest.raises(GeometryError, match=msg):
        check_contact_point(panda, "panda_link6", off)
    q = home(panda)
    with pytest.raises(GeometryError, match="not on link panda_link6"):
        estimate_contact_wrench(panda, q, "panda_link6", off, np.zeros(7), check_surface=True)
    with pytest.raises(GeometryError, match="not on link panda_link6"):
        ContactWrenchEstimator(panda, "panda_link6", off, check_surface=True)
    est = estimate_contact_wrench(panda, q, "panda_link6", pts[1], np.zeros(7), check_surface=True)
    assert est.link == "panda_link6"
    with pytest.raises(InputError, match="no collision mesh"):
        check_contact_point(panda, "panda_hand_tcp", [0.0, 0.0, 0.0])


# ------------------------------------------------------------------------------ the twin


@pytest.fixture(scope="module")
def pushes(panda):
    """15 N pushes into the surface of links 5, 6 and 7, one after another, on the twin."""
    q0 = home(panda)
    rng = np.random.default_rng(3)
    sources = []
    for i, link in enumerate(["panda_link5", "panda_link6", "panda_link7"]):
        p, n = panda.link_meshes[link].sample_surface(1, rng)
        f = -15.0 * panda.frame_pose(q0, link)[:3, :3] @ n[0]
        sources.append(ScriptedForce(link, p[0], f, Push(0.1 + 0.4 * i, 0.3, 0.05)))
    rec = simulate(panda, duration=1.3, reference=JointReference.hold(q0),
                   sensors=SensorSuite(torque_noise=SIGMA), contacts=sources)  # fmt: skip
    out = {}
    for c in rec.contacts:
        k = int(np.flatnonzero(c.active)[150])  # mid-push, full force
        out[c.link] = (rec.q[k], rec.tau_ext[k], c.point_in_link[k], c.force_in_world[k])
    return out


@pytest.mark.parametrize("link", ["panda_link5", "panda_link6", "panda_link7"])
def test_force_at_the_true_point_matches_within_the_reported_uncertainty(panda, pushes, link):
    q, tau, point, force = pushes[link]
    assert np.linalg.norm(force) == pytest.approx(15.0)
    exact = estimate_contact_wrench(panda, q, link, point, tau, check_surface=True)
    np.testing.assert_allclose(exact.force, force, atol=2e-3)  # damping bias only
    assert exact.residual_norm < 1e-3
    est = ContactWrenchEstimator(panda, link, point, torque_noise=SIGMA)
    rng = np.random.default_rng(10)
    forces = []
    for noise in rng.normal(0.0, SIGMA, (400, panda.nv)):
        e = est.update(q, tau + noise)
        assert np.all(np.abs(e.force - force) < 4 * e.std[:3])
        forces.append(e.force)
    std = e.std[:3]
    assert np.all(std > 0.01) and np.all(std < 2.0)
    np.testing.assert_allclose(np.std(forces, axis=0), std, rtol=0.3)
    np.testing.assert_allclose(np.mean(forces, axis=0), force, atol=4 * std.max() / 20 + 2e-3)
    assert e.is_observable and e.report.rank == 3
    w = e.wrench
    assert (w.frame, w.point) == ("world", f"{link} contact")
    np.testing.assert_array_equal(e.torque, 0.0)  # a point contact: no moment about it


def test_full_wrench_versus_force_only(panda, pushes):
    q, tau, point, force = pushes["panda_link7"]
    force_only = estimate_contact_wrench(panda, q, "panda_link7", point, tau, torque_noise=SIGMA)
    full = estimate_contact_wrench(
        panda, q, "panda_link7", point, tau, model="wrench", torque_noise=SIGMA
    )
    assert full.is_observable and full.report.rank == 6
    truth = np.concatenate([force, np.zeros(3)])
    assert np.all(np.abs(full.vector - truth) < 4 * full.std + 1e-3)
    # six unknowns from seven torques: the force is less certain than with three
    assert np.all(full.std[:3] > force_only.std[:3])
    # link 5 moves with five joints only: a full wrench there has one blind direction
    q5, tau5, p5, _ = pushes["panda_link5"]
    w5 = estimate_contact_wrench(panda, q5, "panda_link5", p5, tau5, model="wrench")
    assert w5.report.rank == 5 and not w5.is_observable
    assert np.isnan(w5.vector).any() and not np.isnan(w5.min_norm_vector).any()
    np.testing.assert_array_equal(np.isnan(w5.vector), ~w5.observable)
    with pytest.raises(ObservabilityError) as err:
        _ = w5.wrench
    assert err.value.unobservable == w5.report.descriptions


@pytest.mark.parametrize("link", ["panda_link2", "panda_link3"])
def test_a_force_through_the_shoulder_is_flagged_unobservable(panda, link):
    q0 = home(panda)
    p = panda.link_meshes[link].sample_surface(1, np.random.default_rng(4))[0][0]
    pw = to_world(panda, q0, link, p)
    d = (shoulder(panda, q0) - pw) / np.linalg.norm(shoulder(panda, q0) - pw)
    src = ScriptedForce(link, p, 15.0 * d, Push(0.05, 0.3, 0.05))
    rec = simulate(panda, duration=0.3, reference=JointReference.hold(q0), contacts=[src])
    k = 200
    assert rec.contacts[0].active[k]
    np.testing.assert_allclose(rec.tau_ext[k], 0.0, atol=1e-9)  # the joints feel nothing
    rng = np.random.default_rng(5)
    tau = rec.tau_ext[k] + rng.normal(0.0, SIGMA, 7)
    est = ContactWrenchEstimator(panda, link, p, torque_noise=SIGMA).update(rec.q[k], tau)
    report = est.report
    assert not report.is_observable and report.rank < 3
    blind = report.unobservable_directions[:, :3]
    # the line to the shoulder lies in the blind subspace
    assert np.linalg.norm(blind.T @ (blind @ d)) == pytest.approx(1.0, abs=1e-9)
    assert any(desc.startswith("force along [") for desc in report.descriptions)
    assert "cannot see force along" in report.summary()
    assert np.isnan(est.force[np.abs(d) > 1e-3]).all()  # never a silent number
    assert np.isnan(est.std[~est.observable]).all()
    with pytest.raises(ObservabilityError, match="not fully observable"):
        _ = est.wrench
    if link == "panda_link3":  # the line itself, as text
        assert describe_direction(np.r_[d, 0, 0, 0]) in report.descriptions


def test_singular_configuration_is_flagged_not_silently_wrong(panda):
    q = np.zeros(7)  # straight up: joints 1, 3, 5 (and 7) aligned
    W = np.array([4.0, -3.0, 8.0, 0.2, -0.1, 0.3])
    tau = contact_jacobian(panda, q, "panda_hand_tcp", np.zeros(3)).T @ W
    ee = end_effector_wrench(panda, q, tau, torque_noise=SIGMA)
    rep = ee.estimate.report
    assert rep.rank == 5 and rep.condition_number > 1e12
    assert rep.singular_values[-1] < 1e-12 * rep.singular_values[0]
    assert rep.descriptions == ("moment about [1.00, 0.00, 0.00] (world)",)
    assert rep.reasons[-1] == "rank" and "rank 5/6" in rep.summary()
    nan = np.isnan(ee.vector_in_base)
    np.testing.assert_array_equal(nan, [False, False, False, True, False, False])
    np.testing.assert_allclose(ee.vector_in_base[~nan], W[~nan], atol=3e-3)  # damping bias
    with pytest.raises(ObservabilityError) as err:
        _ = ee.wrench_in_base
    assert err.value.unobservable == rep.descriptions
    with pytest.raises(ObservabilityError):
        rep.raise_if_unobservable()
    # the streaming path agrees; a point force at the same place stays observable
    streamed = ContactWrenchEstimator(panda, "panda_hand_tcp", np.zeros(3), "wrench").update(q, tau)
    np.testing.assert_array_equal(np.isnan(streamed.vector), nan)
    force = estimate_contact_wrench(panda, q, "panda_hand_tcp", np.zeros(3), tau, model="force")
    assert force.is_observable


# ------------------------------------------------------------------------------ end effector


def test_end_effector_wrench_in_base_and_tool_frames(panda):
    q0 = home(panda)
    f, m = np.array([4.0, -6.0, 9.0]), np.array([0.3, -0.2, 0.1])
    src = ScriptedForce("panda_hand_tcp", np.zeros(3), f, Push(0.05, 0.3, 0.05), torque_in_world=m)
    rec = simulate(panda, duration=0.3, reference=JointReference.hold(q0), contacts=[src])
    k = 200
    q, tau = rec.q[k], rec.tau_ext[k]
    ee = end_effector_wrench(panda, q, tau, torque_noise=SIGMA)
    assert ee.frame == panda.end_effector and ee.base == "panda_link0"
    wb = ee.wrench_in_base
    assert (wb.frame, wb.point) == ("panda_link0", "panda_hand_tcp")
    np.testing.assert_allclose(wb.force, f, atol=5e-3)  # the same sign as what was applied
    np.testing.assert_allclose(wb.torque, m, atol=5e-3)
    T = ee.T_base_tool
    np.testing.assert_allclose(T, panda.frame_pose(q, "panda_hand_tcp"), atol=1e-12)
    wt = ee.wrench_in_tool
    assert (wt.frame, wt.point) == ("panda_hand_tcp", "panda_hand_tcp")
    np.testing.assert_allclose(wt.force, T[:3, :3].T @ f, atol=5e-3)
    # tool = transform of base by the EE pose (moment first referred to the base origin)
    at_base = wb.shifted(-T[:3, 3], "panda_link0")
    moved = at_base.in_frame(invert_transform(T), "panda_hand_tcp")
    np.testing.assert_allclose(moved.vector, wt.vector, atol=1e-12)
    assert np.all(np.isfinite(ee.covariance_in_tool)) and np.all(np.diag(ee.covariance_in_base) > 0)


# ------------------------------------------------------------------------------ solver details


def test_problem_is_inspectable_and_solving_it_matches_the_estimator(panda):
    rng = np.random.default_rng(6)
    q = panda.random_configuration(rng)
    tau = rng.normal(size=7)
    prob = build_contact_problem(panda, q, "panda_link7", [0.0, 0.03, 0.08], tau, model="wrench")
    assert prob.contact_jacobian.shape == (6, 7) and prob.jacobian.shape == (6, 7)
    np.testing.assert_allclose(prob.normal_matrix, prob.jacobian @ prob.jacobian.T)
    np.testing.assert_allclose(prob.rhs, prob.jacobian @ tau)
    np.testing.assert_allclose(
        prob.point_in_world, to_world(panda, q, "panda_link7", [0, 0.03, 0.08])
    )
    with pytest.raises(ValueError):
        prob.tau_ext[0] = 1.0  # read-only
    est = solve_contact_problem(prob)
    lam = DEFAULT_DAMPING
    want = np.linalg.solve(prob.normal_matrix + lam * np.eye(6), prob.rhs)
    np.testing.assert_allclose(est.vector, want, rtol=1e-9)
    streamed = ContactWrenchEstimator(panda, "panda_link7", [0.0, 0.03, 0.08], "wrench")
    np.testing.assert_allclose(streamed.update(q, tau).vector, want, rtol=1e-9)
    # the SVD path ("adaptive" far from a singularity = the default λ) gives the same numbers
    svd = solve_contact_problem(prob, damping="adaptive")
    assert svd.damping == lam and svd.precomputed_report is not None
    np.testing.assert_allclose(svd.vector, want, rtol=1e-8)
    # a mask: fx, fy and mz only (non-contiguous rows)
    masked = ContactWrenchEstimator(panda, "panda_link7", [0, 0.03, 0.08], ("fx", "fy", "mz"))
    batch = estimate_contact_wrench(panda, q, "panda_link7", [0, 0.03, 0.08], tau,
                                    model=[1, 1, 0, 0, 0, 1])  # fmt: skip
    np.testing.assert_allclose(masked.update(q, tau).vector, batch.vector, rtol=1e-9)
    assert batch.vector[2] == 0.0 and batch.vector[3] == 0.0


def test_covariance_is_the_propagated_torque_noise(panda):
    rng = np.random.default_rng(7)
    q = panda.random_configuration(rng)
    point = [0.0, 0.03, 0.08]
    std = np.linspace(0.02, 0.08, 7)
    sample = ExternalTorqueEstimate(1.5, rng.normal(size=7), std, valid=False)
    est = ContactWrenchEstimator(panda, "panda_link7", point, torque_noise=1.0).update(q, sample)
    assert est.t == 1.5 and est.valid is False
    J = contact_jacobian(panda, q, "panda_link7", point)[:3]
    A = np.linalg.solve(J @ J.T + DEFAULT_DAMPING * np.eye(3), J)
    np.testing.assert_allclose(est.covariance[:3, :3], A @ np.diag(std**2) @ A.T, rtol=1e-9)
    np.testing.assert_array_equal(est.covariance[3:], 0.0)
    np.testing.assert_allclose(est.residual, sample.tau_ext - J.T @ est.force, atol=1e-12)
    # a full (correlated) covariance is propagated the same way
    L = rng.normal(scale=0.03, size=(7, 7))
    full = estimate_contact_wrench(panda, q, "panda_link7", point, sample.tau_ext,
                                   torque_noise=L @ L.T)  # fmt: skip
    np.testing.assert_allclose(full.covariance[:3, :3], A @ L @ L.T @ A.T, rtol=1e-9)


def test_noise_criterion_and_adaptive_damping(panda):
    q = home(panda)
    point = [0.0, 0.03, 0.08]
    tau = np.random.default_rng(8).normal(size=7)
    tight = estimate_contact_wrench(panda, q, "panda_link7", point, tau, model="wrench",
                                    torque_noise=SIGMA, max_std=0.3)  # fmt: skip
    rep = tight.report
    assert "noise" in rep.reasons and not rep.is_observable
    assert np.all(rep.std_along[rep.unobservable] > 0.3)
    assert np.all(rep.std_along[~rep.unobservable] <= 0.3)
    assert np.isnan(tight.vector).any()
    loose = ContactWrenchEstimator(panda, "panda_link7", point, "wrench", torque_noise=SIGMA,
                                   max_std=50.0).update(q, tau)  # fmt: skip
    assert loose.is_observable and loose.precomputed_report is None  # the fast path
    s = np.array([1.0, 0.5, 0.2])
    assert damping_value("adaptive", s) == DEFAULT_DAMPING
    s = np.array([1.0, 0.5, 0.02])
    assert damping_value("adaptive", s) == pytest.approx(DEFAULT_DAMPING + 0.1**2 - 0.02**2)
    assert damping_value(0.0, s) == 0.0
    for bad in ("big", -1.0, np.nan):
        with pytest.raises(InputError):
            damping_value(bad, s)


def test_masks_and_direction_text():
    np.testing.assert_array_equal(contact_mask("force"), [1, 1, 1, 0, 0, 0])
    np.testing.assert_array_equal(contact_mask("wrench"), [1] * 6)
    np.testing.assert_array_equal(contact_mask(("fz", "mx")), [0, 0, 1, 1, 0, 0])
    np.testing.assert_array_equal(contact_mask([True, False] * 3), [1, 0, 1, 0, 1, 0])
    for bad in ("torque", [0] * 6, [1, 1, 1], ["fx", "tx"], [0.5] * 6):
        with pytest.raises(InputError):
            contact_mask(bad)
    assert describe_direction([0, 0, -1, 0, 0, 0]) == "force along [0.00, 0.00, 1.00] (world)"
    assert describe_direction([0, 0, 0, 0, 2, 0]) == "moment about [0.00, 1.00, 0.00] (world)"
    assert describe_direction([0.6, 0, 0, 0, 0.8, 0]).startswith("force [0.60, 0.00, 0.00] with")


def test_bad_inputs_raise(panda):
    q, tau, p = home(panda), np.zeros(7), [0.0, 0.0, 0.05]
    with pytest.raises(ShapeError, match="q"):
        contact_jacobian(panda, q[:6], "panda_link7", p)
    with pytest.raises(ShapeError, match="point_in_link"):
        contact_jacobian(panda, q, "panda_link7", [0.0, 0.0])
    with pytest.raises(InputError, match="links"):
        contact_jacobian(panda, q, "panda_link99", p)
    with pytest.raises(NonFiniteError, match="tau_ext"):
        estimate_contact_wrench(panda, q, "panda_link7", p, np.r_[np.nan, tau[1:]])
    with pytest.raises(ShapeError, match="tau_ext"):
        estimate_contact_wrench(panda, q, "panda_link7", p, tau[:5])
    with pytest.raises(ShapeError, match="torque_noise"):
        estimate_contact_wrench(panda, q, "panda_link7", p, tau, torque_noise=[0.1, 0.2])
    with pytest.raises(ShapeError, match="symmetric"):
        estimate_contact_wrench(
            panda, q, "panda_link7", p, tau, torque_noise=np.triu(np.ones((7, 7)))
        )
    with pytest.raises(InputError, match="damping"):
        estimate_contact_wrench(panda, q, "panda_link7", p, tau, damping=-1.0)
    with pytest.raises(InputError, match="rtol"):
        ContactWrenchEstimator(panda, "panda_link7", p, rtol=2.0)
    with pytest.raises(InputError, match="max_std"):
        ContactWrenchEstimator(panda, "panda_link7", p, max_std=0.0)
    est = ContactWrenchEstimator(panda, "panda_link7", p)
    with pytest.raises(ShapeError, match="q"):
        est.update(q[:6], tau)
    with pytest.raises(ShapeError, match="tau_ext"):
        est.update(q, np.zeros((7, 1)))
    with pytest.raises(NonFiniteError, match="q"):
        est.update(np.r_[np.inf, q[1:]], tau)
    with pytest.raises(NonFiniteError, match="tau_ext"):
        est.update(q, np.r_[tau[:6], np.nan])
    with pytest.raises(InputError, match="end_effector"):
        end_effector_wrench(_no_ee(panda), q, tau)


def _no_ee(robot):
    """A shallow copy of the robot without an end effector."""
    clone = object.__new__(type(robot))
    clone.__dict__.update(robot.__dict__, end_effector=None)
    return clone


def test_names_moved_out_of_observability_fail_naming_their_new_module():
    for name, new in (("ContactWrenchEstimate", "contact.solve"), ("solver_setup", "contact.solve"),
                      ("damping_value", "contact.solve"), ("noise_cov", "contact.noise"),
                      ("point_mesh_distance", "robot.meshes")):  # fmt: skip
        with pytest.raises(ImportError, match=new.replace(".", r"\.")):
            exec(f"from forcesense.sensorless.contact.observability import {name}")

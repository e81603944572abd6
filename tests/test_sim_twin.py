"""The MuJoCo twin: exact dynamics against Pinocchio, mismatch, F/T sign, runner, sensors."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

import mujoco

from forcesense.errors import GeometryError, InputError, NonFiniteError, ShapeError
from forcesense.ftsensor.calibration.insitu import gravity_wrench_in_sensor
from forcesense.recording import Recording
from forcesense.robot import ROBOTS, RobotModel, load_robot
from forcesense.sim import (
    ContactSample,
    ContactSource,
    JointController,
    JointFriction,
    JointReference,
    ModelMismatch,
    MotorDrive,
    SensorSuite,
    SimulationError,
    TwinBuilder,
    TwinError,
    simulate,
)

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def panda():
    return load_robot("panda", load_meshes=False)


def _max_id_error(robot, twin, n=40, seed=0):
    rng = np.random.default_rng(seed)
    err = 0.0
    for _ in range(n):
        q = robot.random_configuration(rng)
        v, a = 2.0 * rng.normal(size=robot.nv), 5.0 * rng.normal(size=robot.nv)
        err = max(
            err, np.abs(twin.inverse_dynamics(q, v, a) - robot.inverse_dynamics(q, v, a)).max()
        )
    return err


# ----------------------------------------------------------------------------- exact dynamics
@pytest.mark.parametrize("name", list(ROBOTS))
def test_mj_inverse_equals_rnea(name):
    robot = load_robot(name, load_meshes=False)
    twin = TwinBuilder(robot, contacts=False).build()
    assert twin.joint_names == robot.joint_names
    assert _max_id_error(robot, twin) < 1e-9


@pytest.mark.parametrize(
    "mismatch",
    [
        ModelMismatch(mass_scale=1.1),
        ModelMismatch(com_shift={"panda_link4": [0.02, 0.0, 0.0]}),
        ModelMismatch(payload_mass=0.5, payload_com=[0.0, 0.0, 0.05]),
    ],
)
def test_mismatch_breaks_the_agreement(panda, mismatch):
    builder = TwinBuilder(panda, contacts=False)
    mismatch.apply(builder)
    assert _max_id_error(panda, builder.build(), n=10) > 1e-3


def test_mismatch_random_and_bad_links(panda):
    mm = ModelMismatch.random(panda, seed=3)
    builder = TwinBuilder(panda, contacts=False)
    mm.apply(builder)
    assert _max_id_error(panda, builder.build(), n=5) > 1e-3
    json.dumps(mm.to_dict())
    with pytest.raises(TwinError, match="links:"):
        ModelMismatch(mass_scale={"nope": 1.2}).apply(TwinBuilder(panda))
    with pytest.raises(GeometryError):
        ModelMismatch(mass_scale=-1.0)


def test_link_poses_and_fused_links_match_pinocchio(panda):
    twin = TwinBuilder(panda).build()
    names = [twin.model.body(i).name for i in range(twin.model.nbody)]
    assert "panda_hand" not in names  # fused into panda_link7
    assert twin.body_id("panda_hand") == twin.body_id("panda_link7")
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = panda.random_configuration(rng)
        twin.set_state(q)
        for link in panda.link_names:
            assert np.allclose(twin.link_pose(link), panda.frame_pose(q, link), atol=1e-10)
        p = np.array([0.01, -0.02, 0.03])
        pw = twin.point_in_world("panda_hand_tcp", p)
        assert np.allclose(twin.point_in_link("panda_hand_tcp", pw), p, atol=1e-12)


def test_scripted_force_gives_exactly_JT_F(panda):
    twin = TwinBuilder(panda).build()
    rng = np.random.default_rng(2)
    for link in ("panda_link3", "panda_link7", "panda_hand", "panda_hand_tcp"):
        q = panda.random_configuration(rng)
        twin.set_state(q)
        p, f, tq = rng.normal(size=3) * 0.05, rng.normal(size=3) * 20, rng.normal(size=3)
        J = panda.point_jacobian(q, link, p)
        assert np.abs(twin.generalized_force(link, p, f) - J.T @ np.r_[f, 0, 0, 0]).max() < 1e-9
        assert np.abs(twin.generalized_force(link, p, f, tq) - J.T @ np.r_[f, tq]).max() < 1e-9


def test_robot_does_not_collide_with_itself(panda):
    twin = TwinBuilder(load_robot("panda")).build()
    rng = np.random.default_rng(4)
    for _ in range(10):
        twin.set_state(panda.random_configuration(rng, margin=0.0))
        assert twin.data.ncon == 0


def test_object_touches_robot():
    robot = load_robot("panda")
    builder = TwinBuilder(robot)
    builder.add_object("box", "box", [0.05, 0.05, 0.05], pos=[0.0, 0.0, 0.3])
    twin = builder.build()
    twin.set_state(np.zeros(robot.nv))
    assert twin.data.ncon > 0


# ----------------------------------------------------------------------------- F/T sensor sign
def _hold_static(twin, q):
    a = np.zeros(twin.nv)
    tau = twin.inverse_dynamics(q, a, a)
    twin.data.ctrl[twin.actuator_index] = tau
    twin.data.qvel[:] = 0.0
    mujoco.mj_forward(twin.model, twin.data)
    assert np.abs(twin.data.qacc).max() < 1e-8


def test_ft_sensor_reads_a_hanging_weight_with_our_sign(panda):
    builder = TwinBuilder(panda, contacts=False)
    com = np.array([0.1, -0.05, 0.08])
    ModelMismatch(payload_mass=2.0, payload_com=com, payload_frame="panda_hand_tcp").apply(builder)
    builder.add_ft_sensor("panda_hand_tcp")  # the massless tcp link: the payload is all below
    twin = builder.build()
    q = np.array([0.3, -0.5, 0.2, -2.0, 0.4, 1.5, 0.7])
    _hold_static(twin, q)
    R = panda.frame_pose(q, "panda_hand_tcp")[:3, :3]
    want = gravity_wrench_in_sensor(2.0, com, R, np.asarray(panda.model.gravity.linear))
    assert np.abs(twin.read_ft() - want).max() < 1e-9
    # sensor z up: the weight pulls down (Fz < 0)
    q_up = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, np.pi / 2 + 0.0, 0.0])
    _hold_static(twin, q_up)
    R_up = panda.frame_pose(q_up, "panda_hand_tcp")[:3, :3]
    expect = gravity_wrench_in_sensor(2.0, com, R_up, np.asarray(panda.model.gravity.linear))
    assert np.allclose(twin.read_ft(), expect, atol=1e-9)


def test_ft_sensor_reads_a_push_on_the_tool(panda):
    builder = TwinBuilder(panda, contacts=False, gravity=False)
    builder.add_ft_sensor("panda_link8")
    twin = builder.build()
    q = np.array([0.1, -0.3, 0.2, -1.8, 0.1, 1.6, 0.5])
    twin.set_state(q)
    p, f = np.array([0.0, 0.0, 0.1]), np.array([5.0, -3.0, 2.0])  # on the tcp, world axes
    twin.apply_wrench("panda_hand_tcp", p, f)  # into xfrc_applied: the F/T sensor sees it
    twin.data.ctrl[twin.actuator_index] = -twin.generalized_force("panda_hand_tcp", p, f)
    mujoco.mj_forward(twin.model, twin.data)
    assert np.abs(twin.data.qacc).max() < 1e-8
    T = panda.frame_pose(q, "panda_link8")
    r = twin.point_in_world("panda_hand_tcp", p) - T[:3, 3]
    want = np.r_[T[:3, :3].T @ f, T[:3, :3].T @ np.cross(r, f)]
    assert np.abs(twin.read_ft() - want).max() < 1e-9


def test_ft_frame_errors(panda):
    builder = TwinBuilder(panda)
    with pytest.raises(TwinError, match="valid frames"):
        builder.add_ft_sensor("flange_of_nothing")
    builder.add_ft_sensor("panda_joint8")  # a fixed-joint frame: the site goes on panda_link8
    with pytest.raises(TwinError, match="already"):
        builder.add_ft_sensor("panda_link8")
    with pytest.raises(TwinError, match="no F/T"):
        TwinBuilder(panda).build().read_ft()


# ----------------------------------------------------------------------------- runner
class PushLink:
    """A constant force at a link point during [t0, t1) (a scripted contact source)."""

    def __init__(self, link, point, force, t0, t1):
        self.link, self.point, self.force, self.t0, self.t1 = link, point, force, t0, t1

    def setup(self, builder):
        pass

    def on(self, t):
        return self.t0 <= t < self.t1

    def apply(self, twin, t):
        if self.on(t):
            twin.apply_wrench(self.link, self.point, self.force)

    def truth(self, twin, t):
        if not self.on(t):
            return []
        return [ContactSample(self.link, self.point, self.force, np.zeros(3))]


def _rnea(robot, rec):
    return np.array([robot.inverse_dynamics(*x) for x in zip(rec.q, rec.dq, rec.ddq, strict=True)])


def test_simulation_is_exact_with_a_scripted_push_and_friction(panda):
    push = PushLink("panda_link5", np.array([0.0, 0.05, -0.1]), np.array([10.0, -5.0, 8.0]),
                    0.1, 0.2)  # fmt: skip
    assert isinstance(push, ContactSource)
    sensors = SensorSuite(friction=JointFriction.typical(panda), drive=MotorDrive.typical(panda))
    ref = JointReference.random_smooth(panda, seed=5)
    rec = simulate(panda, duration=0.3, reference=ref, sensors=sensors, contacts=[push], seed=1)
    assert len(rec) == 300 and rec.rate == pytest.approx(1000.0)
    (c,) = rec.contacts
    assert c.link == "panda_link5" and c.kind == "scripted"
    assert c.active.sum() == 100 and np.isnan(c.point_in_link[~c.active]).all()
    on = c.active
    J = [panda.point_jacobian(q, push.link, push.point) for q in rec.q[on]]
    want = np.array([j.T @ np.r_[push.force, 0, 0, 0] for j in J])
    assert np.abs(rec.tau_ext[on] - want).max() < 1e-9
    assert not rec.tau_ext[~on].any()
    # the recording satisfies the nominal dynamics exactly: RNEA(q, dq, ddq) = tau_J + tau_ext
    assert np.abs(_rnea(panda, rec) - rec.tau - rec.tau_ext).max() < 1e-8
    # friction opposes motion; the current is tau_motor / (k_t gear eta)
    fric = rec.tau_cmd - rec.tau
    assert np.mean(fric * rec.dq > -1e-3) > 0.99
    amps = MotorDrive.typical(panda).amps_per_newton_metre(panda.nv)
    assert np.allclose(rec.current, rec.tau_cmd * amps)
    assert rec.metadata["friction"]["coulomb"] == pytest.approx(0.01 * panda.torque_limit)
    assert np.abs(rec.q - ref.sample(rec.t)[0]).max() < 0.05


def test_mismatch_shows_in_the_recording(panda):
    mm = ModelMismatch(payload_mass=1.0, payload_com=[0.0, 0.0, 0.05])
    rec = simulate(panda, duration=0.1, mismatch=mm, seed=0)
    assert np.abs(_rnea(panda, rec) - rec.tau).max() > 1.0
    assert rec.metadata["mismatch"]["payload_mass"] == 1.0


def test_sensor_noise_offsets_quantization(panda, tmp_path):
    kw = {"duration": 0.5, "reference": JointReference.random_smooth(panda, seed=2), "seed": 7}
    ideal = simulate(panda, sensors=SensorSuite(ft_frame="panda_link8"), **kw)
    off = np.linspace(-0.3, 0.3, panda.nv)
    noisy = SensorSuite(torque_noise=0.05, torque_offset=off, current_noise=0.01, ft_noise=0.1,
                        ft_bias=[1, 2, 3, 0.1, 0.2, 0.3], ft_frame="panda_link8")  # fmt: skip
    rec = simulate(panda, sensors=noisy, **kw)
    assert np.array_equal(rec.q, ideal.q)  # same trajectory: the controller sees the same q, dq
    e = rec.tau - ideal.tau
    assert np.allclose(e.mean(0), off, atol=0.01) and np.allclose(e.std(0), 0.05, rtol=0.15)
    assert np.allclose((rec.current - ideal.current).std(0), 0.01, rtol=0.15)
    assert np.allclose((rec.wrench - ideal.wrench).mean(0), [1, 2, 3, 0.1, 0.2, 0.3], atol=0.02)
    again = simulate(panda, sensors=noisy, **kw)
    assert np.array_equal(again.tau, rec.tau) and np.array_equal(again.wrench, rec.wrench)
    # encoders and differenced velocity
    enc = SensorSuite(encoder_counts=4096, velocity_source="difference")
    rq = simulate(panda, sensors=enc, **kw)
    steps = rq.q / (2 * np.pi / 4096)
    assert np.allclose(steps, np.round(steps), atol=1e-6)
    assert np.allclose(rq.dq[1:], np.diff(rq.q, axis=0) / 1e-3)
    path = rec.save(tmp_path / "rec.npz")
    assert Recording.load(path).metadata["sensors"]["ft_frame"] == "panda_link8"


def test_torque_limits_clip_the_motor(panda):
    ref = JointReference.sinusoid(np.array([0, 0, 0, -1.5, 0, 1.5, 0.0]), 0.3, 2.0)
    ctrl = JointController(panda, kp=2000.0, kd=20.0)
    rec = simulate(panda, duration=0.2, reference=ref, controller=ctrl,
                   twin_options={"torque_limits": True})  # fmt: skip
    lim = panda.torque_limit
    assert np.any(np.abs(rec.tau_cmd) > lim)
    assert np.all(np.abs(rec.current) <= lim + 1e-9)  # unit drive: current = clipped torque
    assert np.allclose(rec.tau, np.clip(rec.tau_cmd, -lim, lim))


def test_references_stay_within_limits(panda):
    ref = JointReference.random_smooth(panda, seed=11, margin=0.1, velocity_fraction=0.5)
    q, dq, _ = ref.sample(np.linspace(0.0, 60.0, 20001))
    span = panda.q_upper - panda.q_lower
    assert np.all(q >= panda.q_lower + 0.1 * span - 1e-12)
    assert np.all(q <= panda.q_upper - 0.1 * span + 1e-12)
    assert np.all(np.abs(dq) <= 0.5 * panda.velocity_limit + 1e-12)
    h = 1e-6
    qp, dqp, _ = ref.sample([1.0 + h])
    qm, dqm, _ = ref.sample([1.0 - h])
    _, dq1, ddq1 = ref.sample([1.0])
    assert np.allclose((qp - qm) / (2 * h), dq1, atol=1e-6)
    assert np.allclose((dqp - dqm) / (2 * h), ddq1, atol=1e-5)
    hold = JointReference.hold(np.ones(7))
    assert np.array_equal(hold.sample([0.0, 3.0])[0], np.ones((2, 7)))
    sine = JointReference.sinusoid(np.zeros(7), 0.1, 0.5)
    assert sine.sample([0.5])[0] == pytest.approx(np.full((1, 7), 0.1))


def test_friction_slope_is_its_derivative():
    f = JointFriction(coulomb=[0.8, 1.0], viscous=0.3, static=[1.2, 1.0], stribeck_velocity=0.2,
                      smooth_velocity=0.05).resolved(2)  # fmt: skip
    v = np.array([0.03, -0.4])
    h = 1e-7
    num = (f.torque(v + h) - f.torque(v - h)) / (2 * h)
    tau, slope = f.torque_and_slope(v)
    assert np.allclose(np.maximum(num, 0.0), slope, rtol=1e-6)
    assert np.all(tau * v > 0)


@pytest.mark.parametrize(
    "kwargs, error",
    [
        ({"duration": 0.0}, GeometryError),
        ({"duration": 0.1, "dt": float("nan")}, GeometryError),
        ({"duration": 0.001}, InputError),
        ({"duration": 0.1, "contacts": [object()]}, InputError),
    ],
)
def test_bad_run_arguments(panda, kwargs, error):
    with pytest.raises(error):
        simulate(panda, **kwargs)


def test_bad_controller_and_sensor_arguments(panda, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warnings to ./MUJOCO_LOG.TXT
    with pytest.raises(NonFiniteError):
        JointController(panda, kp=[np.nan] * 7)
    with pytest.raises(ShapeError):
        JointController(panda, kd=[1.0, 2.0])
    with pytest.raises(InputError, match="mode"):
        JointController(panda, mode="magic")
    with pytest.raises(InputError, match="velocity_source"):
        SensorSuite(velocity_source="guess")
    with pytest.raises(ShapeError):
        simulate(panda, duration=0.01, sensors=SensorSuite(torque_offset=[1.0, 2.0]))
    with pytest.raises(TwinError, match="integrator"):
        TwinBuilder(panda, integrator="leapfrog")
    blast = PushLink("panda_link7", np.zeros(3), np.array([1e300, 0.0, 0.0]), 0.0, 1.0)
    with pytest.raises(SimulationError, match="diverged"):
        simulate(panda, duration=0.05, contacts=[blast])


def test_missing_locked_joint_is_reported(panda):
    fake = RobotModel(panda.model, None, panda.urdf, ("panda_finger_joint9",), name="panda")
    with pytest.raises(TwinError, match="panda_finger_joint9"):
        TwinBuilder(fake)


def test_kinova_dae_meshes_are_converted():
    twin = TwinBuilder(load_robot("kinova", load_meshes=False)).build()
    assert twin.model.nmesh > 0 and twin.model.ngeom > 0


# ----------------------------------------------------------------------------- benchmark
def test_benchmark_quick_runs():
    proc = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", str(BENCH / "bench_sim_speed.py"),
         "--quick", "--json"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    nums = [v for v in out.values() if isinstance(v, float)]
    assert nums and all(math.isfinite(v) and v > 0 for v in nums)
    assert out["real_time_factor"] > 1.0
    assert out["steps"] == 1000 and out["simulated_s"] == 1.0
    # the PD + gravity controller tracks the reference (seed 0): measured 0.067 rad at most; a
    # sign bug in gravity or the controller, or a wrong time step, is far off
    assert 0.03 < out["max_tracking_error_rad"] < 0.12
    # timing, loose (shared 2-core machines): measured real-time factor 22-24 (target 20),
    # 9.5-10× the wall time of a bare mj_step loop on the same twin in the same run
    assert out["real_time_factor"] > 5.0
    assert out["overhead_ratio"] < 40.0

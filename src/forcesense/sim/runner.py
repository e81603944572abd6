"""The 1 kHz simulation loop: a robot, a controller, sensors, contacts → a :class:`Recording`.

Each step k (t_k = k·dt): read the true state (q_k, q̇_k); form the measured q (encoders) and q̇
(drive or differences); compute the controller torque τ_cmd, clip it to the motor limits (τ_motor);
apply the joint friction; update the kinematics (``mj_kinematics``, ``mj_comPos``: only with
contact sources) and let each source add its forces; ``mj_step``; read the F/T sensor and each
source's truth. Sample k of the recording describes time t_k.

Friction is integrated implicitly: its slope D = max(∂τ_f/∂q̇, 0) goes into MuJoCo's joint damping
(``implicitfast`` treats damping implicitly) and ``qfrc_applied`` gets D·q̇_k − τ_f(q̇_k), so the
step solves ``M·q̈ = τ_motor − τ_f(q̇_k) − D·(q̇_{k+1} − q̇_k) + τ_ext − C·q̇ − g``. The friction that
acted is thus τ_f,eff = τ_f(q̇_k) + D·(q̇_{k+1} − q̇_k), and with ``ddq`` = (q̇_{k+1} − q̇_k)/dt the
recording satisfies ``RNEA(q, q̇, q̈) = τ_J + τ_ext`` exactly (true model, no noise), τ_J =
τ_motor − τ_f,eff being the joint torque sensor's true value. With the ``rk4`` integrator the
friction is explicit (D = 0; a stiff smooth sign then needs a wider ``smooth_velocity``) and the
identity holds to O(dt) only.

``tau_ext`` is the true external joint torque Σ_c J_c(q_k)ᵀ·[f_c; τ_c], from each contact's truth
(point and wrench) and Pinocchio's ``point_jacobian`` at the TRUE configuration q_k (the same
numbers as MuJoCo's ``mj_applyFT``, checked to 1e-9 in the tests).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from forcesense._validate import FloatArray, positive
from forcesense.errors import InputError
from forcesense.recording import ContactTruth, Recording
from forcesense.robot.model import RobotModel
from forcesense.sim.controller import JointController, JointReference, joint_range
from forcesense.sim.hooks import ContactSample, ContactSource
from forcesense.sim.sensors import ModelMismatch, SensorSuite, per_joint
from forcesense.sim.twin import Twin, TwinBuilder

__all__ = ["SimulationError", "build_twin", "simulate"]


class SimulationError(InputError):
    """The simulation diverged or a component returned something unusable."""


def build_twin(
    robot: RobotModel,
    *,
    dt: float = 1e-3,
    sensors: SensorSuite | None = None,
    mismatch: ModelMismatch | None = None,
    contacts: Sequence[ContactSource] = (),
    twin_options: Mapping[str, Any] | None = None,
) -> Twin:
    """Build the TRUE twin a simulation runs on (mismatch, F/T sensor, contact set-ups)."""
    options = dict(twin_options or {})
    if "timestep" in options:
        raise InputError("give the time step as dt, not twin_options['timestep']", field="dt")
    builder = TwinBuilder(robot, timestep=dt, **options)
    if mismatch is not None:
        mismatch.apply(builder)
    if sensors is not None and sensors.ft_frame is not None:
        builder.add_ft_sensor(sensors.ft_frame)
    for c in contacts:
        c.setup(builder)
    return builder.build()


def _check(robot: RobotModel, duration: float, dt: float, contacts: Sequence[Any]) -> int:
    positive(dt, "dt", unit="s")
    positive(duration, "duration", unit="s")
    n = round(duration / dt)
    if n < 2:
        raise InputError(f"duration {duration} s gives {n} step(s) of dt = {dt} s; need ≥ 2",
                         field="duration")  # fmt: skip
    for c in contacts:
        if not isinstance(c, ContactSource):
            raise InputError(f"contact {c!r} lacks setup/apply/truth (see ContactSource)",
                             field="contacts")  # fmt: skip
    return n


def simulate(
    robot: RobotModel,
    *,
    duration: float,
    controller: JointController | None = None,
    reference: JointReference | None = None,
    sensors: SensorSuite | None = None,
    mismatch: ModelMismatch | None = None,
    contacts: Sequence[ContactSource] = (),
    seed: int = 0,
    dt: float = 1e-3,
    twin_options: Mapping[str, Any] | None = None,
) -> Recording:
    """Simulate ``robot`` on its MuJoCo twin and return the recording (module docstring).

    Args:
        robot: the NOMINAL model (the controller's); the twin adds ``mismatch`` to it.
        duration: simulated time [s]; the recording has round(duration/dt) samples.
        controller: default ``JointController(robot)`` (PD + gravity, 5 Hz).
        reference: default hold still in the middle of the joint ranges.
        sensors: default ideal sensors, no friction, no F/T sensor.
        mismatch: differences of the true robot from ``robot`` (default none).
        contacts: sources of external forces (:class:`~forcesense.sim.hooks.ContactSource`).
        seed: seeds every noise stream of the sensors.
        dt: time step and sample period [s].
        twin_options: more :class:`~forcesense.sim.twin.TwinBuilder` keywords.

    Returns:
        q, dq as measured; ddq true (q̇_{k+1} − q̇_k)/dt; tau (joint torque sensors), tau_cmd,
        current, wrench (if ``sensors.ft_frame``), tau_ext (true), contacts (truth), metadata
        (seed, noise levels, friction and drive truth, mismatch, controller, reference).

    Raises:
        InputError: bad duration or dt, a contact source without the hook methods.
        SimulationError: the simulation diverged.
    """
    n = _check(robot, duration, dt, contacts)
    sensors = sensors or SensorSuite()
    controller = controller or JointController(robot)
    lo, hi = joint_range(robot)
    reference = reference or JointReference.hold(0.5 * (lo + hi))
    if reference.nv != robot.nv:
        raise InputError(
            f"reference has {reference.nv} joints, robot {robot.nv}", field="reference"
        )
    twin = build_twin(robot, dt=dt, sensors=sensors, mismatch=mismatch, contacts=contacts,
                      twin_options=twin_options)  # fmt: skip
    nv = robot.nv
    t: FloatArray = np.arange(n, dtype=float) * dt
    q_ref, dq_ref, ddq_ref = reference.sample(t)
    streams = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(4)]
    vel_std = per_joint(np.asarray(sensors.velocity_noise), nv, "velocity_noise")
    vel_noise = streams[0].normal(size=(n, nv)) * vel_std if np.any(vel_std) else None
    out = _run(twin, sensors, controller, contacts, t, q_ref, dq_ref, ddq_ref, vel_noise)
    return _recording(robot, twin, sensors, controller, reference, mismatch, contacts, out,
                      streams, seed, t)  # fmt: skip


def _run(
    twin: Twin, sensors: SensorSuite, controller: JointController,
    contacts: Sequence[ContactSource], t: FloatArray, q_ref: FloatArray, dq_ref: FloatArray,
    ddq_ref: FloatArray, vel_noise: FloatArray | None,
) -> dict[str, Any]:  # fmt: skip
    """The stepping loop; returns the raw arrays (true state, measured state, torques)."""
    m, d = twin.model, twin.data
    n, nv, dt = len(t), twin.nv, float(m.opt.timestep)
    qa, da, aa = twin.qpos_index, twin.dof_index, twin.actuator_index
    twin.set_state(q_ref[0], dq_ref[0])
    Q, V, QM, VM, TC, TM = (np.zeros((n, nv)) for _ in range(6))
    F0, S = np.zeros((n, nv)), np.zeros((n, nv))
    FT = np.zeros((n, 6)) if len(twin.ft_adr) else None
    lim = twin.torque_limit
    clip = bool(np.isfinite(lim).any())
    fric = sensors.friction.resolved(nv)
    has_fric, friction = not fric.is_zero, fric.kernel()
    if twin.options["integrator"] != "implicitfast":  # explicit friction (no implicit damping)
        kernel, no_slope = friction, np.zeros(nv)

        def friction(v: FloatArray) -> tuple[FloatArray, FloatArray]:
            return kernel(v)[0], no_slope

    res = sensors.resolution(nv)
    inv_res = None if res is None else 1.0 / res
    diff = sensors.velocity_source == "difference"
    q_prev = q_ref[0] - dq_ref[0] * dt
    if res is not None:
        q_prev = np.rint(q_prev * inv_res) * res
    truth: dict[tuple[int, str, str], list[tuple[int, ContactSample]]] = {}
    torque, step = controller.torque, mujoco.mj_step
    mj_kinematics, mj_com_pos = mujoco.mj_kinematics, mujoco.mj_comPos
    for k in range(n):
        q, v = d.qpos[qa], d.qvel[da]
        Q[k], V[k] = q, v
        qm = q if res is None else np.rint(q * inv_res) * res
        if diff:
            vm = (qm - q_prev) / dt
            q_prev = qm
        else:
            vm = v if vel_noise is None else v + vel_noise[k]
        QM[k], VM[k] = qm, vm
        tau = torque(qm, vm, q_ref[k], dq_ref[k], ddq_ref[k])
        TC[k] = tau
        if clip:
            tau = np.minimum(np.maximum(tau, -lim), lim)
        TM[k] = tau
        d.ctrl[aa] = tau
        if contacts:  # the hooks see the kinematics of t_k and add to cleared force arrays
            mj_kinematics(m, d)
            mj_com_pos(m, d)
            d.xfrc_applied[:] = 0.0
            d.qfrc_applied[:] = 0.0
        if has_fric:
            f, s = friction(v)
            F0[k], S[k] = f, s
            m.dof_damping[da] = s
            d.qfrc_applied[da] = s * v - f
        for c in contacts:
            c.apply(twin, float(t[k]))
        step(m, d)
        if FT is not None:
            FT[k] = d.sensordata[twin.ft_adr]
        for i, c in enumerate(contacts):
            for sample in c.truth(twin, float(t[k])):
                truth.setdefault((i, sample.contact_id, sample.link), []).append((k, sample))
    bad = d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
    v_end = d.qvel[da]
    if bad or not (np.all(np.isfinite(v_end)) and np.all(np.isfinite(V))):
        raise SimulationError(
            f"the simulation diverged (MuJoCo reported {bad} bad accelerations); lower the "
            "controller gains or dt, or check the contact forces",
            field="controller",
        )
    V_next = np.vstack([V[1:], v_end])
    dV = V_next - V
    tau_joint = TM - (F0 + S * dV)
    return {"Q": Q, "V": V, "QM": QM, "VM": VM, "TC": TC, "TM": TM, "tau_joint": tau_joint,
            "ddq": dV / dt, "FT": FT, "truth": truth}  # fmt: skip


def _contacts(
    robot: RobotModel, truth: dict[tuple[int, str, str], list[tuple[int, ContactSample]]],
    Q: FloatArray,
) -> tuple[list[ContactTruth], FloatArray]:  # fmt: skip
    n = len(Q)
    tau_ext = np.zeros((n, robot.nv))
    out = []
    for (_, _cid, link), samples in truth.items():
        point = np.full((n, 3), np.nan)
        force, torque = np.zeros((n, 3)), np.zeros((n, 3))
        active = np.zeros(n, dtype=bool)
        for k, s in samples:
            if active[k]:  # the same contact twice in one step: sum at the first point
                force[k] += s.force_in_world
                torque[k] += s.torque_in_world + np.cross(
                    robot.frame_pose(Q[k], link)[:3, :3] @ (s.point_in_link - point[k]),
                    s.force_in_world)  # fmt: skip
            else:
                point[k], force[k], torque[k] = s.point_in_link, s.force_in_world, s.torque_in_world
            active[k] = True
            J = robot.point_jacobian(Q[k], link, s.point_in_link)
            tau_ext[k] += J.T @ s.wrench_in_world
        out.append(ContactTruth(link, point, force, torque, active, samples[0][1].kind))
    return out, tau_ext


def _recording(
    robot: RobotModel, twin: Twin, sensors: SensorSuite, controller: Any, reference: Any,
    mismatch: ModelMismatch | None, contacts: Sequence[Any], out: dict[str, Any],
    streams: list[np.random.Generator], seed: int, t: FloatArray,
) -> Recording:  # fmt: skip
    n, nv = len(t), robot.nv
    contact_truth, tau_ext = _contacts(robot, out["truth"], out["Q"])

    def noise(rng: np.random.Generator, std: Any, cols: int) -> FloatArray:
        s = np.broadcast_to(np.asarray(std, dtype=float), (cols,))
        return rng.normal(size=(n, cols)) * s if np.any(s) else np.zeros((n, cols))

    offset = per_joint(np.asarray(sensors.torque_offset), nv, "torque_offset")
    tau = out["tau_joint"] + offset + noise(streams[1], sensors.torque_noise, nv)
    amps = sensors.drive.amps_per_newton_metre(nv)
    current = out["TM"] * amps + noise(streams[2], sensors.current_noise, nv)
    wrench = None
    if out["FT"] is not None:
        bias = np.broadcast_to(np.asarray(sensors.ft_bias, dtype=float), (6,))
        wrench = -out["FT"] + bias + noise(streams[3], sensors.ft_noise, 6)
    meta: dict[str, Any] = {
        "source": "forcesense.sim", "simulator": f"mujoco {mujoco.__version__}", "seed": seed,
        "dt": float(twin.model.opt.timestep), "twin": dict(twin.options),
        "sensors": sensors.to_dict(),
        "friction": sensors.friction.resolved(nv).to_dict(),
        "drive": {"amps_per_newton_metre": amps.tolist(), **sensors.drive.to_dict()},
        "mismatch": None if mismatch is None else mismatch.to_dict(),
        "controller": controller.to_dict() if hasattr(controller, "to_dict") else repr(controller),
        "reference": reference.to_dict() if hasattr(reference, "to_dict") else repr(reference),
        "contact_sources": [type(c).__name__ for c in contacts],
        "tau": "link-side joint torque tau_motor - friction, + offset + noise",
        "tau_ext": "sum over contacts of point_jacobian(q_true)^T [f; tau] (world axes)",
        "wrench": "wrench the tool side applies to the F/T sensor, sensor frame, about its origin",
    }  # fmt: skip
    return Recording(
        t=t, joint_names=robot.joint_names, q=out["QM"], dq=out["VM"], ddq=out["ddq"], tau=tau,
        tau_cmd=out["TC"], current=current, wrench=wrench, ft_frame=twin.ft_frame,
        tau_ext=tau_ext, contacts=tuple(contact_truth), robot=robot.name, metadata=meta,
    )  # fmt: skip

"""A library of simulated scenarios with ground truth: pushes, taps, impacts, guidance, tools.

Each scenario is a short run of the twin with contacts placed on the robot's real collision
surfaces: points sampled on a link's mesh (:attr:`RobotModel.link_meshes`), forces pointing into
the surface (inside a friction cone), objects driven into links along their outward normal.
:func:`run_scenario` returns the :class:`~forcesense.recording.Recording`.

========== ==================================================================================
name       what happens (the robot holds a pose with PD + gravity compensation unless noted)
========== ==================================================================================
free       no contact; smooth random joint motion (for identification)
push       a static push of 5–20 N on a distal link, 0.2 s ramps
tap        three taps (30 ms half-sines) on a distal link
impact     one impact (5 ms, 100 N) on the last link
guidance   slow hand guidance: a 10 N force at the end effector turning in the horizontal
           plane, with a soft controller so the arm yields
tool       a 1 kg tool held at the flange (its weight, from t = 0)
multi      a push on a middle link and taps on the last link at the same time
box        a box driven into a middle link (physical contact, soft 3 kN/m)
arm        a capsule "human arm" driven into a distal link (physical contact)
========== ==================================================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import GeometryError, InputError
from forcesense.recording import Recording
from forcesense.robot.model import RobotModel
from forcesense.sim.contacts import (
    Impact,
    Push,
    PushingObstacle,
    ScriptedForce,
    Tap,
    tool_load,
)
from forcesense.sim.controller import JointController, JointReference
from forcesense.sim.hooks import ContactSource
from forcesense.sim.runner import simulate
from forcesense.sim.sensors import SensorSuite

__all__ = ["SCENARIOS", "Scenario", "build_scenario", "run_scenario"]


@dataclass(frozen=True)
class Scenario:
    """What to simulate: contacts, reference, controller and duration [s]."""

    name: str
    contacts: tuple[ContactSource, ...]
    reference: JointReference
    controller: JointController | None
    duration: float


def home(robot: RobotModel) -> FloatArray:
    """A bent, reachable pose in the middle of the joint ranges (elbow and wrist bent)."""
    lo, hi = robot.q_lower, robot.q_upper
    lo = np.where(np.isfinite(lo) & (lo > -10), lo, -np.pi)
    hi = np.where(np.isfinite(hi) & (hi < 10), hi, np.pi)
    q = 0.5 * (lo + hi)
    bend = np.array([0.0, -0.4, 0.0, -1.8, 0.0, 1.6, 0.6, 0.0])[: robot.nv]
    return np.clip(q + bend, lo + 0.1, hi - 0.1)


def moving_links(robot: RobotModel) -> list[str]:
    """The links with a collision mesh, from the base outwards (world and base skipped)."""
    meshes = robot.link_meshes
    return [name for name in robot.link_names[2:] if name in meshes]  # skip world and base


def ee_link(robot: RobotModel) -> str:
    """The link with a collision mesh that carries the end-effector frame."""
    import pinocchio as pin

    meshes = robot.link_meshes
    frame = robot.model.frames[robot.frame_id(robot.end_effector or robot.link_names[-1])]
    while not (frame.type == pin.FrameType.BODY and frame.name in meshes):
        if frame.parentFrame == 0:
            return moving_links(robot)[-1]
        frame = robot.model.frames[frame.parentFrame]
    return str(frame.name)


def surface_point(
    robot: RobotModel, link: str, q: FloatArray, rng: np.random.Generator, *,
    clearance: float | None = 3e-3,
) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
    """A random touchable point of ``link``: (point_in_link, point_in_world, normal_in_world).

    Uniform over the part of the surface a finger can reach at ``q``: points inside, or
    closer than ``clearance`` [m] to, another link's convex hull are drawn again
    (:meth:`RobotModel.touchable`; None: anywhere on the mesh).

    Raises:
        GeometryError: no touchable point found in 2048 draws.
    """
    mesh = robot.link_meshes[link]
    for _ in range(32):
        p, n = mesh.sample_surface(64, rng)
        ok = np.ones(len(p), dtype=bool) if clearance is None else robot.touchable(
            q, link, p, clearance)  # fmt: skip
        if ok.any():
            k = int(np.argmax(ok))
            T = robot.frame_pose(q, link)
            return p[k], T[:3, :3] @ p[k] + T[:3, 3], T[:3, :3] @ n[k]
    raise GeometryError(f"no touchable point on {link} at this configuration (clearance "
                        f"{clearance} m); pass clearance=None to draw anywhere",
                        field="link")  # fmt: skip


def into_surface(normal: FloatArray, magnitude: float, rng: np.random.Generator) -> FloatArray:
    """A force of ``magnitude`` [N] pushing into a surface, inside a 0.3 friction cone."""
    tangent = rng.normal(size=3)
    tangent -= tangent @ normal * normal
    tangent /= np.linalg.norm(tangent) + 1e-12
    return magnitude * (-normal + 0.3 * rng.uniform(0, 1) * tangent) / np.sqrt(1 + 0.09)


def _quat_x_to(n: FloatArray) -> list[float]:
    """Wxyz quaternion of a rotation taking the x axis to ``n``."""
    x = np.array([1.0, 0.0, 0.0])
    axis = np.cross(x, n)
    s, c = np.linalg.norm(axis), float(x @ n)
    if s < 1e-9:
        return [1.0, 0.0, 0.0, 0.0] if c > 0 else [0.0, 0.0, 0.0, 1.0]
    half = 0.5 * np.arctan2(s, c)
    return [float(np.cos(half)), *(np.sin(half) * axis / s)]


def _driven(name: str, kind: str, size: list[float], radius: float, p: FloatArray,
            n: FloatArray, force: float) -> PushingObstacle:  # fmt: skip
    """An obstacle 0.3 m out from ``p`` along ``n`` that approaches along −n and presses."""
    quat = _quat_x_to(n)
    if kind == "capsule":  # the capsule's axis is its z: along the normal, its end presses
        quat = _quat_z_to(n)
    start = p + n * (radius + 0.3)
    return PushingObstacle(name, kind, size, start, quat, direction=-n, target_force=force,
                           speed=0.5, t_start=0.1, t_release=1.2)  # fmt: skip


def _quat_z_to(a: FloatArray) -> list[float]:
    """Wxyz quaternion of a rotation taking the z axis to ``a``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, a)
    s, c = np.linalg.norm(axis), float(z @ a)
    if s < 1e-9:
        return [1.0, 0.0, 0.0, 0.0] if c > 0 else [0.0, 1.0, 0.0, 0.0]
    half = 0.5 * np.arctan2(s, c)
    return [float(np.cos(half)), *(np.sin(half) * axis / s)]


def build_scenario(
    name: str, robot: RobotModel, *, seed: int = 0, duration: float | None = None
) -> Scenario:
    """Build scenario ``name`` (see the module docstring) for ``robot``.

    Raises:
        InputError: unknown scenario (the message lists them).
    """
    if name not in SCENARIOS:
        raise InputError(f"unknown scenario {name!r}; use one of {', '.join(SCENARIOS)}",
                         field="scenario")  # fmt: skip
    rng = np.random.default_rng(seed)
    q0 = home(robot)
    hold = JointReference.hold(q0)
    links = moving_links(robot)
    last, middle = ee_link(robot), links[len(links) // 2]
    distal = links[-3:]
    contacts: list[ContactSource] = []
    ref, ctrl, dur = hold, None, 1.0
    if name == "free":
        ref, dur = JointReference.random_smooth(robot, seed=seed), 5.0
    elif name in ("push", "tap", "impact"):
        link = last if name == "impact" else str(rng.choice(distal))
        p_link, _, n = surface_point(robot, link, q0, rng)
        profile: Callable[[float], float]
        if name == "push":
            f, profile, dur = into_surface(n, rng.uniform(5, 20), rng), Push(0.2, 0.6, 0.2), 1.0
        elif name == "tap":
            f, dur = into_surface(n, rng.uniform(10, 30), rng), 1.0
            for k, start in enumerate((0.2, 0.45, 0.7)):
                contacts.append(ScriptedForce(link, p_link, f, Tap(start), contact_id=f"tap{k}"))
        else:
            f, profile, dur = into_surface(n, 100.0, rng), Impact(0.3), 0.6
        if name != "tap":
            contacts.append(ScriptedForce(link, p_link, f, profile))
    elif name == "guidance":

        def turning(t: float) -> FloatArray:
            return 10.0 * np.array([np.cos(0.5 * np.pi * t), np.sin(0.5 * np.pi * t), 0.0])

        contacts.append(ScriptedForce(last, np.zeros(3), turning, Push(0.2, 3.6, 0.5)))
        ctrl, dur = JointController(robot, bandwidth=1.0), 4.0
    elif name == "tool":
        contacts.append(tool_load(last, 1.0, [0.0, 0.0, 0.08]))
    elif name == "multi":
        p1, _, n1 = surface_point(robot, middle, q0, rng)
        p2, _, n2 = surface_point(robot, last, q0, rng)
        contacts.append(ScriptedForce(middle, p1, into_surface(n1, 15.0, rng), Push(0.2, 0.6)))
        f2 = into_surface(n2, 20.0, rng)
        for k, start in enumerate((0.3, 0.5)):
            contacts.append(ScriptedForce(last, p2, f2, Tap(start), contact_id=f"tap{k}"))
    elif name in ("box", "arm"):
        # Approach the link's centre from a random side: the first touch is on its outer
        # surface (MuJoCo collides with the meshes' convex hulls), wherever that is.
        link = str(rng.choice(distal[-2:]))
        T = robot.frame_pose(q0, link)
        p_world = T[:3, :3] @ robot.link_meshes[link].vertices.mean(axis=0) + T[:3, 3]
        out = np.array([p_world[0], p_world[1], 0.0])  # from outside, away from the base axis
        out = out / (np.linalg.norm(out) + 1e-9)
        n = out + 0.5 * rng.normal(size=3) * [1.0, 1.0, 0.3]
        n /= np.linalg.norm(n)
        if name == "box":
            contacts.append(_driven("box", "box", [0.05, 0.08, 0.08], 0.05, p_world, n, 15.0))
        else:
            contacts.append(_driven("arm", "capsule", [0.04, 0.12], 0.04, p_world, n, 20.0))
        dur = 1.6
    return Scenario(name, tuple(contacts), ref, ctrl, float(duration or dur))


SCENARIOS: dict[str, str] = {
    "free": "no contact, smooth random motion",
    "push": "static push on a distal link",
    "tap": "three taps on a distal link",
    "impact": "one 5 ms impact on the last link",
    "guidance": "slow hand guidance at the end effector (soft controller)",
    "tool": "a 1 kg tool held at the flange",
    "multi": "a push and taps on two links at once",
    "box": "a box driven into a middle link (physical contact)",
    "arm": "a capsule 'human arm' driven into a distal link (physical contact)",
}


def run_scenario(
    robot: RobotModel,
    name: str,
    *,
    seed: int = 0,
    duration: float | None = None,
    sensors: SensorSuite | None = None,
    progress: Callable[[float], None] | None = None,
) -> Recording:
    """Simulate scenario ``name`` and return the recording (realistic sensors by default)."""
    sc = build_scenario(name, robot, seed=seed, duration=duration)
    suite = sensors or SensorSuite.typical(robot, ft_frame=robot.end_effector, seed=seed)
    rec = simulate(robot, duration=sc.duration, controller=sc.controller, reference=sc.reference,
                   sensors=suite, contacts=sc.contacts, seed=seed)  # fmt: skip
    if progress is not None:
        progress(1.0)
    return rec

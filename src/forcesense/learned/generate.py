"""Training data from the MuJoCo twin: random smooth motion with random contacts.

:func:`generate` simulates ``n`` recordings of a robot (:func:`forcesense.sim.simulate`), each
with its own seed: a random smooth joint reference (sums of sines inside the joint and
velocity limits), random contacts (a link, a touchable point on its mesh, a force pushing into
the surface inside a 0.3 friction cone, a magnitude and a duration with smooth ramps), sensor
noise, unmodelled joint friction and a model mismatch (every link's mass scaled by up to
±``mass_mismatch``, centres of mass shifted by up to ``com_shift``: one robot for all
recordings, drawn from ``robot_seed``, or a new one per recording), and a flange F/T sensor
for the wrench target. Every recording carries the truth (``tau_ext``, ``contacts``) and its
generation settings in ``metadata``.

Parallel: ``workers`` local processes by default; with ``ray_address`` one Ray task per
recording on that cluster (``"local"`` starts a local Ray instance, ``"auto"`` joins a running
one), the same code and the same recordings (each depends only on its seed). Units: SI.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from forcesense._parallel import map_jobs
from forcesense.errors import InputError
from forcesense.recording import Recording

__all__ = ["GenerationConfig", "generate", "generate_one"]


@dataclass(frozen=True)
class GenerationConfig:
    """How the twin's training recordings are made (see the module docstring).

    Attributes:
        robot: robot name for :func:`forcesense.robot.load_robot`.
        duration: simulated time per recording [s].
        dt: sample period [s].
        contact_rate: contacts per second of recording (Poisson) [1/s].
        links: links that may be touched (default: the last four moving links).
        force_range: (min, max) contact force magnitude [N].
        contact_duration: (min, max) duration of a contact [s] (ramps of 0.1 s included).
        velocity_fraction: peak joint speed as a fraction of the URDF limit [-].
        joint1_range: (min, max) of the reference's centre for joint 1 [rad] (a half of the
            workspace, for out-of-distribution tests), or None: random.
        max_amplitude: cap on each joint's motion amplitude about the centre [rad].
        mass_mismatch: the twin's link masses are scaled by U(1 − m, 1 + m) [-].
        com_shift: the twin's centres of mass move by U(−s, s) per axis [m].
        robot_seed: seed of that mismatch: one robot for every recording (the robot a model
            is trained for; the default), or None: a new robot per recording (domain
            randomization, a model for a family of robots).
        coulomb_friction: unmodelled Coulomb friction per joint [N·m].
        viscous_friction: unmodelled viscous friction per joint [N·m·s/rad].
        torque_noise: joint torque sensor noise std [N·m].
        current_noise: motor current noise std [A].
        ft_noise: flange F/T sensor noise std (force [N], torque [N·m]).
        encoder_counts: encoder counts per revolution.
    """

    robot: str = "panda"
    duration: float = 10.0
    dt: float = 1e-3
    contact_rate: float = 0.3
    links: tuple[str, ...] | None = None
    force_range: tuple[float, float] = (3.0, 30.0)
    contact_duration: tuple[float, float] = (0.5, 2.0)
    velocity_fraction: float = 0.3
    joint1_range: tuple[float, float] | None = None
    max_amplitude: float = 1.0
    mass_mismatch: float = 0.10
    com_shift: float = 0.005
    coulomb_friction: float = 0.5
    viscous_friction: float = 0.2
    torque_noise: float = 0.05
    current_noise: float = 0.01
    ft_noise: tuple[float, float] = (0.1, 0.005)
    encoder_counts: int = 2**18
    robot_seed: int | None = 0

    def __post_init__(self) -> None:
        for key in ("duration", "dt", "velocity_fraction", "max_amplitude"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise InputError(f"{key} must be a number > 0, got {v!r}", field=key)
        if self.duration < 1.0 or self.dt > 0.01:
            raise InputError("duration must be ≥ 1 s and dt ≤ 0.01 s", field="duration")
        for key in ("contact_rate", "mass_mismatch", "com_shift", "coulomb_friction",
                    "viscous_friction", "torque_noise", "current_noise"):  # fmt: skip
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise InputError(f"{key} must be a number ≥ 0, got {v!r}", field=key)
        if self.mass_mismatch >= 1.0:
            raise InputError("mass_mismatch must be < 1", field="mass_mismatch")
        for key in ("force_range", "contact_duration", "joint1_range"):
            v = getattr(self, key)
            if v is None and key == "joint1_range":
                continue
            pair = isinstance(v, Sequence) and len(v) == 2
            if not pair or not all(_finite(x) for x in v) or v[0] > v[1]:
                raise InputError(f"{key} must be (min, max) with min ≤ max, got {v!r}",
                                 field=key)  # fmt: skip
        rs = self.robot_seed
        if rs is not None and (isinstance(rs, bool) or not isinstance(rs, int) or rs < 0):
            raise InputError(f"robot_seed must be None or an integer ≥ 0, got {rs!r}",
                             field="robot_seed")  # fmt: skip
        if self.force_range[0] <= 0 or self.contact_duration[0] < 0.2:
            raise InputError("forces must be > 0 N and contacts last ≥ 0.2 s",
                             field="force_range")  # fmt: skip


def _finite(x: object) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def generate_one(config: GenerationConfig, seed: int) -> Recording:
    """One recording of the twin with seed ``seed`` (see the module docstring)."""
    from forcesense.robot import load_robot
    from forcesense.sim import (
        JointController,
        JointFriction,
        JointReference,
        ModelMismatch,
        SensorSuite,
        simulate,
    )
    from forcesense.sim.contacts import Push, ScriptedForce
    from forcesense.sim.scenarios import ee_link, into_surface, surface_point

    cfg = config
    robot = load_robot(cfg.robot)
    rng = np.random.default_rng(seed)
    links = robot.link_names
    mrng = rng if cfg.robot_seed is None else np.random.default_rng([cfg.robot_seed, 7919])
    mism = ModelMismatch(
        {k: float(s) for k, s in zip(links, mrng.uniform(1 - cfg.mass_mismatch,
                                                         1 + cfg.mass_mismatch, len(links)),
                                     strict=True)},
        {k: mrng.uniform(-cfg.com_shift, cfg.com_shift, 3) for k in links},
    )  # fmt: skip
    ee = ee_link(robot)
    sensors = SensorSuite(
        torque_noise=cfg.torque_noise, current_noise=cfg.current_noise,
        encoder_counts=cfg.encoder_counts, ft_frame=ee, ft_noise=np.repeat(cfg.ft_noise, 3),
        friction=JointFriction(coulomb=cfg.coulomb_friction, viscous=cfg.viscous_friction),
    )  # fmt: skip
    center = None
    if cfg.joint1_range is not None:
        from forcesense.sim.controller import joint_range

        lo, hi = joint_range(robot)
        center = 0.5 * (lo + hi) + rng.uniform(-0.25, 0.25, robot.nv) * (hi - lo)
        center[0] = rng.uniform(*cfg.joint1_range)
    ref = JointReference.random_smooth(robot, seed=int(rng.integers(2**31)),
                                       velocity_fraction=cfg.velocity_fraction,
                                       max_amplitude=cfg.max_amplitude, center=center)  # fmt: skip
    candidates = list(cfg.links) if cfg.links else _default_links(robot)
    contacts = []
    for i in range(int(rng.poisson(cfg.contact_rate * cfg.duration))):
        length = rng.uniform(*cfg.contact_duration)
        start = rng.uniform(0.5, max(cfg.duration - length - 0.2, 0.6))
        link = str(rng.choice(candidates))
        q0 = ref.sample(np.array([start + 0.5 * length]))[0][0]
        p, _, n = surface_point(robot, link, q0, rng)
        f = into_surface(n, rng.uniform(*cfg.force_range), rng)  # inside a 0.3 cone
        contacts.append(ScriptedForce(link, p, f, Push(start, length, 0.1), contact_id=f"c{i}"))
    rec = simulate(robot, duration=cfg.duration, dt=cfg.dt, reference=ref, sensors=sensors,
                   mismatch=mism, controller=JointController(robot, mode="inverse_dynamics"),
                   contacts=contacts, seed=seed)  # fmt: skip
    rec.metadata["generation"] = {**asdict(cfg), "seed": int(seed)}
    return rec


def _default_links(robot: object) -> list[str]:
    from forcesense.sim.scenarios import moving_links

    return moving_links(robot)[-4:]  # type: ignore[arg-type]


def _job(args: tuple[GenerationConfig, int]) -> Recording:
    return generate_one(*args)


def generate(
    config: GenerationConfig, n: int, *, seed: int = 0, workers: int = 1,
    ray_address: str | None = None, progress: Callable[[int, int], None] | None = None,
) -> list[Recording]:  # fmt: skip
    """Simulate ``n`` recordings with seeds seed, seed + 1, …, in order.

    Args:
        config: the settings.
        n: number of recordings, ≥ 1.
        seed: seed of the first recording.
        workers: local processes (1: in this process).
        ray_address: run one Ray task per recording on this cluster (``"local"``, ``"auto"``
            or an address such as ``"ray://head:10001"``) instead of local processes.
        progress: called with (done, n) after each recording (local runs).

    Raises:
        InputError: bad n or workers. MissingDependencyError: ``ray_address`` without Ray
            (the ``scale`` extra).
    """
    if not isinstance(config, GenerationConfig):
        raise InputError("config must be a GenerationConfig", field="config")
    for key, v in (("n", n), ("workers", workers), ("seed", seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < (0 if key == "seed" else 1):
            raise InputError(f"{key} must be an integer ≥ {0 if key == 'seed' else 1}, got "
                             f"{v!r}", field=key)  # fmt: skip
    jobs = [(config, seed + i) for i in range(n)]
    return map_jobs(_job, jobs, workers=workers, ray_address=ray_address, progress=progress)

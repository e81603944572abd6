"""What the speed benchmarks share: interleaved timing, the large robots, smooth synthetic motion.

Imported by ``bench_observer_speed.py`` and ``bench_estimator_speed.py`` (run as scripts, so
this folder is on ``sys.path``); not a benchmark itself.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from forcesense.robot import RobotModel

RATE = 1000.0  # [Hz]
ERD = Path(pin.__file__).resolve().parents[4] / "share" / "example-robot-data" / "robots"
BIG = {  # nv → (name, URDF under example-robot-data)
    19: ("baxter", "baxter_description/urdf/baxter.urdf"),
    44: ("talos", "talos_data/robots/talos_full_v2.urdf"),
}


def rounds_median(fns: dict[str, Callable[[], float]], rounds: int) -> dict[str, float]:
    """Median over ``rounds`` of the seconds each fn() reports; order rotated each round.

    Each fn does its own untimed setup and returns the seconds of its timed part.
    """
    names = list(fns)
    times: dict[str, list[float]] = {k: [] for k in names}
    for k in names:  # warm-up (caches, lazy imports), not counted
        fns[k]()
    for r in range(rounds):
        s = r % len(names)
        for k in names[s:] + names[:s]:
            times[k].append(fns[k]())
    return {k: statistics.median(v) for k, v in times.items()}


def timed(fn: Callable[[], Any]) -> float:
    """Seconds fn() takes."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def fmt(x: float | None, spec: str) -> str:
    """``x`` formatted, or n/a."""
    return "n/a" if x is None else format(x, spec)


def big_robot(nv: int) -> RobotModel:
    """The fixed-base robot of ``BIG`` with ``nv`` joints, without meshes."""
    name, rel = BIG[nv]
    return RobotModel.from_urdf(ERD / rel, [ERD], load_meshes=False, name=name)


def smooth_motion(
    robot: RobotModel, n: int, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.random.Generator]:
    """(t, q, q̇, q̈, phases, rng): three seeded sines per joint within the limits, at RATE.

    The generator comes back after the motion's draws, for the caller's torques and noise.
    """
    rng = np.random.default_rng(seed)
    nv = robot.nv
    lo, hi = robot.q_lower, robot.q_upper
    ok = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    mid = np.where(ok, 0.5 * (lo + hi), 0.0)
    amp = np.where(ok, np.minimum(0.4 * (hi - lo), 1.0), 1.0)
    t = np.arange(n) / RATE
    w = 2.0 * np.pi * rng.uniform(0.1, 0.5, (3, nv))
    ph = rng.uniform(0.0, 2.0 * np.pi, (3, nv))
    c = rng.uniform(0.2, 0.5, (3, nv)) * amp / 3.0
    arg = t[:, None, None] * w + ph  # (n, 3, nv)
    q = mid + np.sum(c * np.sin(arg), axis=1)
    dq = np.sum(c * w * np.cos(arg), axis=1)
    ddq = -np.sum(c * w * w * np.sin(arg), axis=1)
    return t, q, dq, ddq, ph, rng

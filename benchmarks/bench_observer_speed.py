"""Benchmark: speed of the momentum observer's compiled core, beside its floor and a peer.

Workload: the 7-joint Panda, a recording of the MuJoCo twin at 1 kHz (random smooth motion,
typical sensors without torque offsets), torques as the input (σ_τ = 0.05 N·m), K_O = 50 /s,
the same configuration in ``--quick`` (only shorter). Every table is timed in interleaved
rounds in one process (each round runs every contender once over all its samples, the order
rotated from round to round; the figure is the median over rounds), so a load spike on the
machine falls on all contenders alike.

Figures:

* **per sample** [µs] and the ratio to the Python floor: (a) the floor, the three Pinocchio calls of
  an exact observer written by hand (``computeCoriolisMatrix``, ``computeGeneralizedGravity``,
  ``rnea`` without gravity for M·v) from Python, the issue's floor. The compiled core no longer
  makes them: for robots of 1-DOF joints it gets M·v, Cᵀ·v and g in one O(n) sweep over the joints
  (``computeJointJacobians`` and two passes, ``_core/observer.hpp``), so its ratios fall below 1;
  (b) the same three calls from C++ in one Python call (the compiled core's ``floor``); (c) the
  peer, a clean hand-written exact observer over Pinocchio in plain Python/NumPy (same maths, fresh
  arrays, no checks; it must agree with forcesense to ≤ 1e-9 N·m); (d)
  ``MomentumObserver.update(sample)``, compiled core, a fresh observer per round (its first samples
  take the Python path); (e) ``step(t, q, dq, tau)``; (f) ``update`` with ``backend="numpy"``;
* **batch** [samples/s]: ``run(recording)`` on one core and on all cores of the process, with
  the NumPy core, and the batch floors (the Python and C++ floor loops over the recording);
  run's τ_ext must equal the update path's to ≤ 1e-12 N·m;
* **recording length**: ``run(threads=1)`` on 1, 2, 4, 8 × a base length, µs per sample
  (flat when the cost is linear) and the linearity figure max/min of those;
* **degrees of freedom**: UR5 (6), Panda (7), and from example-robot-data Baxter (19) and
  Talos full v2 (44) on random smooth synthetic signals (no simulator): Python floor, update,
  their ratio and run(threads=1).

Targets (issue 21, one core): ``update`` ≤ 1.2 × the Python floor of its Pinocchio calls;
``run`` ≥ 1,000,000 samples/s on all cores; cost linear in the recording length.

Reading the figures: on a shared or virtual machine absolute times drift by tens of percent
between runs; the ratios, taken in the same rounds, are what to compare.

Usage::

    python benchmarks/bench_observer_speed.py [--quick] [--seed N] [--json] [--rounds R]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core per process unless asked

import numpy as np
import pinocchio as pin

import forcesense._core as core
from forcesense.recording import Recording
from forcesense.robot import RobotModel, load_robot
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.estimation.samples import JointSample, samples_of
from forcesense.sim import JointReference, SensorSuite, simulate
from speedkit import BIG, RATE, big_robot, fmt, rounds_median, smooth_motion, timed

GAIN = 50.0

TORQUE_NOISE = 0.05
TARGET_UPDATE_RATIO = 1.2
TARGET_RUN = 1_000_000.0
COMPILED = core.BACKEND == "compiled"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="1 s recording, 3 rounds")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of the tables")
    p.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 9)")
    return p.parse_args(argv)


# ----------------------------------------------------------------------------- timing
# ----------------------------------------------------------------------------- contenders
class Dyn:
    """The observer's three Pinocchio calls on one model (the floor)."""

    def __init__(self, model: pin.Model) -> None:
        self.m, self.d, self.gd = model, model.createData(), model.createData()
        self.m0 = pin.Model(model)
        self.m0.gravity = pin.Motion.Zero()
        self.d0 = self.m0.createData()
        self.z = np.zeros(model.nv)

    def loop(self, rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]) -> None:
        """The three calls on every (t, q, v, tau) row."""
        m, d, gd, m0, d0, z = self.m, self.d, self.gd, self.m0, self.d0, self.z
        cor, grav, rnea = pin.computeCoriolisMatrix, pin.computeGeneralizedGravity, pin.rnea
        for _, q, v, _ in rows:
            cor(m, d, q, v)
            grav(m, gd, q)
            rnea(m0, d0, q, z, v)


class Peer:
    """A clean exact momentum observer over Pinocchio (module docstring of the observer)."""

    def __init__(self, model: pin.Model, gain: float) -> None:
        self.dyn, self.k = Dyn(model), gain
        self.reset()

    def reset(self) -> None:
        """Forget the state (r = 0)."""
        self.t = self.p = self.u = None
        self.r = np.zeros(self.dyn.z.shape)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """One sample → r_k [N·m] (u_k = τ + Cᵀ·v − g, p_k = M·v by RNEA without gravity)."""
        dn = self.dyn
        C = pin.computeCoriolisMatrix(dn.m, dn.d, q, v)
        g = pin.computeGeneralizedGravity(dn.m, dn.gd, q)
        p = pin.rnea(dn.m0, dn.d0, q, dn.z, v)  # M(q)·v
        u = tau + C.T @ v - g
        if self.t is not None:
            h = t - self.t
            a = math.exp(-self.k * h)
            self.r = a * self.r + (1.0 - a) * ((p - self.p) / h - self.u)
        self.t, self.p, self.u = t, p, u
        return self.r


def rows_of(rec: Recording) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    return list(zip(rec.t.tolist(), rec.q, rec.dq, rec.tau, strict=True))


def observer(robot: RobotModel, backend: str | None = None) -> MomentumObserver:
    inputs = JointTorqueInput(robot, torque_noise=TORQUE_NOISE)
    return MomentumObserver(robot, inputs, gain=GAIN, backend=backend)


def update_loop(robot: RobotModel, samples: list[JointSample], backend: str) -> float:
    obs = observer(robot, backend)  # fresh per round, not timed
    upd = obs.update
    t0 = time.perf_counter()
    for s in samples:
        upd(s)
    return time.perf_counter() - t0


def step_loop(robot: RobotModel, rows: list, backend: str) -> float:
    obs = observer(robot, backend)
    st = obs.step
    t0 = time.perf_counter()
    for t, q, v, tau in rows:
        st(t, q, v, tau)
    return time.perf_counter() - t0


def peer_loop(robot: RobotModel, rows: list) -> float:
    peer = Peer(robot.model, GAIN)
    st = peer.step
    t0 = time.perf_counter()
    for row in rows:
        st(*row)
    return time.perf_counter() - t0


def cfloor_loop(robot: RobotModel, rows: list) -> float:
    fl = observer(robot, "compiled")._core.floor
    t0 = time.perf_counter()
    for _, q, v, _ in rows:
        fl(q, v)
    return time.perf_counter() - t0


def run_time(robot: RobotModel, rec: Recording, threads: int | None, backend: str) -> float:
    obs = observer(robot, backend)
    return timed(lambda: obs.run(rec, threads=threads))


# ----------------------------------------------------------------------------- workloads
def panda_recording(robot: RobotModel, duration: float, seed: int) -> Recording:
    sensors = replace(SensorSuite.typical(robot, seed=seed), torque_offset=0.0)
    ref = JointReference.random_smooth(robot, seed=seed)
    return simulate(robot, duration=duration, sensors=sensors, seed=seed, reference=ref)


def synthetic_recording(robot: RobotModel, n: int, seed: int) -> Recording:
    """Random smooth q (within the limits), its exact dq, and torques well inside the limits."""
    t, q, dq, _, ph, rng = smooth_motion(robot, n, seed)
    nv = robot.nv
    lim = robot.torque_limit
    scale = np.where(np.isfinite(lim) & (lim > 0), np.minimum(0.1 * lim, 20.0), 1.0)
    tau = scale / math.sqrt(nv) * np.sin(t[:, None] * 2.0 * np.pi * 0.3 + ph[0])
    tau = tau + rng.normal(0.0, TORQUE_NOISE, tau.shape)
    return Recording(t=t, joint_names=robot.joint_names, q=q, dq=dq, tau=tau, robot=robot.name)


# ----------------------------------------------------------------------------- tables
def per_sample_table(robot: RobotModel, rec: Recording, rounds: int) -> dict[str, Any]:
    rows, samples = rows_of(rec), list(samples_of(rec))
    dyn = Dyn(robot.model)
    fns: dict[str, Callable[[], float]] = {"python_floor": lambda: timed(lambda: dyn.loop(rows))}
    if COMPILED:
        fns["cpp_floor"] = lambda: cfloor_loop(robot, rows)
    fns["peer"] = lambda: peer_loop(robot, rows)
    if COMPILED:
        fns["update"] = lambda: update_loop(robot, samples, "compiled")
        fns["step"] = lambda: step_loop(robot, rows, "compiled")
    fns["update_numpy"] = lambda: update_loop(robot, samples, "numpy")
    med = rounds_median(fns, rounds)
    n = len(rows)
    fl = med["python_floor"]
    out = {k: {"us": med[k] / n * 1e6, "x_floor": med[k] / fl} for k in med}
    for k in ("cpp_floor", "update", "step"):
        out.setdefault(k, None)
    return out


def agreement(robot: RobotModel, rec: Recording) -> dict[str, float]:
    rows, samples = rows_of(rec), list(samples_of(rec))
    backend = "compiled" if COMPILED else "numpy"
    obs = observer(robot, backend)
    upd = np.array([obs.update(s).tau_ext for s in samples])
    obs = observer(robot, backend)
    stp = np.array([obs.step(*row)[0] for row in rows])
    run = observer(robot, backend).run(rec, threads=None).tau_ext
    run1 = observer(robot, backend).run(rec, threads=1).tau_ext
    obs = observer(robot, "numpy")
    upd_np = np.array([obs.update(s).tau_ext for s in samples])
    run_np = observer(robot, "numpy").run(rec).tau_ext
    peer = Peer(robot.model, GAIN)
    ref = np.array([peer.step(*row).copy() for row in rows])
    return {
        "run_vs_update": float(max(np.abs(run - upd).max(), np.abs(run1 - upd).max())),
        "step_vs_update": float(np.abs(stp - upd).max()),
        "numpy_vs_compiled": float(max(np.abs(upd_np - upd).max(), np.abs(run_np - upd).max()))
        if COMPILED
        else None,
        "peer_vs_update": float(np.abs(ref - upd).max()),
    }


def batch_table(robot: RobotModel, rec: Recording, rounds: int) -> dict[str, Any]:
    rows = rows_of(rec)
    dyn = Dyn(robot.model)
    b = "compiled" if COMPILED else "numpy"
    fns: dict[str, Callable[[], float]] = {
        "python_floor": lambda: timed(lambda: dyn.loop(rows)),
        "run_1": lambda: run_time(robot, rec, 1, b),
        "run_all": lambda: run_time(robot, rec, None, b),
        "run_numpy": lambda: run_time(robot, rec, None, "numpy"),
    }
    if COMPILED:
        fns["cpp_floor"] = lambda: cfloor_loop(robot, rows)
    med = rounds_median(fns, rounds)
    n, fl = len(rec), med["python_floor"]
    out = {k: {"samples_per_s": n / med[k], "x_floor": med[k] / fl} for k in med}
    out.setdefault("cpp_floor", None)
    return out


def length_table(robot: RobotModel, rec: Recording, rounds: int) -> dict[str, Any]:
    base = len(rec) // 8
    recs = {m: rec.slice(0, m * base) for m in (1, 2, 4, 8)}
    b = "compiled" if COMPILED else "numpy"
    fns = {str(m): (lambda r=r: run_time(robot, r, 1, b)) for m, r in recs.items()}
    med = rounds_median(fns, rounds)
    rows = [{"samples": len(recs[m]), "us_per_sample": med[str(m)] / len(recs[m]) * 1e6}
            for m in recs]  # fmt: skip
    us = [r["us_per_sample"] for r in rows]
    return {"rows": rows, "linearity": max(us) / min(us)}


def dof_table(
    cases: list[tuple[RobotModel, Recording]], rounds: int, n_step: int
) -> list[dict[str, Any]]:
    out = []
    b = "compiled" if COMPILED else "numpy"
    for robot, rec in cases:
        short = rec.slice(0, min(n_step, len(rec)))
        rows, samples = rows_of(short), list(samples_of(short))
        dyn = Dyn(robot.model)
        fns: dict[str, Callable[[], float]] = {
            "floor": lambda dyn=dyn, rows=rows: timed(lambda: dyn.loop(rows)),
            "update": lambda robot=robot, samples=samples: update_loop(robot, samples, b),
            "run": lambda robot=robot, rec=rec: run_time(robot, rec, 1, b),
        }
        med = rounds_median(fns, rounds)
        fl, up = med["floor"] / len(rows) * 1e6, med["update"] / len(rows) * 1e6
        out.append({"robot": robot.name, "nv": robot.nv, "floor_us": fl, "update_us": up,
                    "ratio": up / fl, "run_samples_per_s": len(rec) / med["run"]})  # fmt: skip
    return out


# ----------------------------------------------------------------------------- output
def report(res: dict[str, Any]) -> None:
    print(f"momentum observer speed: Panda 7 DOF, {res['samples']} samples at 1 kHz, "
          f"K_O = {GAIN:g} /s, backend {res['backend']} ({core.BACKEND_REASON}), "
          f"{res['rounds']} interleaved rounds, seed {res['seed']}")  # fmt: skip
    labels = {
        "python_floor": "(a) floor: 3 Pinocchio calls from Python",
        "cpp_floor": "(b) floor: the same 3 calls from C++",
        "peer": "(c) peer: hand-written exact observer",
        "update": "(d) MomentumObserver.update, compiled",
        "step": "(e) MomentumObserver.step, compiled",
        "update_numpy": "(f) MomentumObserver.update, numpy",
    }
    print(f"\nper sample, one core{'':24}µs/sample  × Python floor")
    for k, lab in labels.items():
        row = res["per_sample"][k]
        us, x = (None, None) if row is None else (row["us"], row["x_floor"])
        print(f"  {lab:<44}{fmt(us, '9.2f'):>9}  {fmt(x, '10.2f'):>10}")
    t = res["update_target"]
    print(
        f"  {'PASS' if t['pass'] else 'MISS'}: update = {fmt(t['ratio'], '.2f')} × the "
        f"Python floor (target ≤ {TARGET_UPDATE_RATIO})"
    )
    a = res["agreement"]
    nc = fmt(a["numpy_vs_compiled"], ".1e")
    print(f"\nagreement [N·m]: run vs update {a['run_vs_update']:.1e} (≤ 1e-12), step vs update "
          f"{a['step_vs_update']:.1e}, numpy vs compiled {nc}, peer vs update "
          f"{a['peer_vs_update']:.1e} (≤ 1e-9)")  # fmt: skip
    blab = {
        "python_floor": "floor loop, Python (1 core)",
        "cpp_floor": "floor loop, C++ (1 core)",
        "run_1": "run(threads=1)",
        "run_all": f"run(threads=None): {res['threads']} cores",
        "run_numpy": "run, backend numpy",
    }
    print(f"\nbatch{'':36}samples/s   time × Python floor")
    for k, lab in blab.items():
        row = res["batch"][k]
        sps, x = (None, None) if row is None else (row["samples_per_s"], row["x_floor"])
        print(f"  {lab:<38}{fmt(sps, '12,.0f'):>12}  {fmt(x, '10.3f'):>10}")
    t = res["run_target"]
    print(
        f"  {'PASS' if t['pass'] else 'MISS'}: run on {res['threads']} cores = "
        f"{t['samples_per_s']:,.0f} samples/s (target ≥ {TARGET_RUN:,.0f})"
    )
    ls = res["length_scaling"]
    print("\nrecording length, run(threads=1)     samples   µs/sample")
    for r in ls["rows"]:
        print(f"  {'':34}{r['samples']:>8}  {r['us_per_sample']:10.3f}")
    print(f"  linearity (max/min µs/sample): {ls['linearity']:.2f} (1.00 = linear)")
    print("\ndegrees of freedom     nv   floor µs  update µs  × floor   run(1 core) samples/s")
    for r in res["dof_scaling"]:
        print(f"  {r['robot']:<18}{r['nv']:>5}  {r['floor_us']:9.2f}  {r['update_us']:9.2f}"
              f"  {r['ratio']:7.2f}   {r['run_samples_per_s']:>14,.0f}")  # fmt: skip


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    rounds = args.rounds or (3 if args.quick else 9)
    duration = 1.0 if args.quick else 10.0
    panda = load_robot("panda", load_meshes=False)
    rec = panda_recording(panda, duration, args.seed)
    res: dict[str, Any] = {"quick": args.quick, "seed": args.seed, "backend": core.BACKEND,
                           "threads": core.default_threads(), "rounds": rounds,
                           "samples": len(rec)}  # fmt: skip
    res["agreement"] = agreement(panda, rec)
    res["per_sample"] = per_sample_table(panda, rec, rounds)
    ratio = None if res["per_sample"]["update"] is None else res["per_sample"]["update"]["x_floor"]
    res["update_target"] = {"ratio": ratio, "target": TARGET_UPDATE_RATIO,
                            "pass": ratio is not None and ratio <= TARGET_UPDATE_RATIO}  # fmt: skip
    res["batch"] = batch_table(panda, rec, rounds)
    sps = res["batch"]["run_all"]["samples_per_s"]
    res["run_target"] = {"samples_per_s": sps, "target": TARGET_RUN, "pass": sps >= TARGET_RUN}
    res["length_scaling"] = length_table(panda, rec, rounds)
    n_dof = 500 if args.quick else 2000
    ur5 = load_robot("ur5", load_meshes=False)
    cases = [(ur5, panda_recording(ur5, n_dof / RATE, args.seed)),
             (panda, rec.slice(0, n_dof))]  # fmt: skip
    for i, nv in enumerate(BIG):
        robot = big_robot(nv)
        cases.append((robot, synthetic_recording(robot, n_dof, args.seed + i)))
    res["dof_scaling"] = dof_table(cases, rounds, n_dof)
    if args.json:
        print(json.dumps(res))
    else:
        report(res)
    return res


if __name__ == "__main__":
    main()

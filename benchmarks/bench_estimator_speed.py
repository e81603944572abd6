"""Benchmark: speed of the whole sensorless chain (ContactMonitor), beside its floor and a peer.

Workload: the 7-joint Panda, a recording of the MuJoCo twin at 1 kHz (random smooth motion,
typical sensors without torque offsets), torques as the input (σ_τ = 0.05 N·m), K_O = 50 /s,
a point force at ``panda_link8`` (λ = 1e-6) and collision detection with thresholds
calibrated (``calibrate_thresholds``) on the first half of the recording, **model terms on**
(``needs_model`` is asserted; should a seed's calibration drop them, mass = 0.05 and
com = 0.005 are set by hand and the output says so). The figures are taken on the second half.
``--quick`` runs the same configuration, shorter (4 s: 2000 timed samples, 3 rounds). Every
table is timed in interleaved rounds in one process (each round runs every contender once over
all its samples, the order rotated; the figure is the median over rounds).

Figures:

* **per sample** [µs] and × the floor: (a) the floor, the monitor's five Pinocchio calls from
  Python (``computeCoriolisMatrix``, ``computeGeneralizedGravity``, ``rnea`` on a gravity-free
  copy for M·v, ``computeFrameJacobian`` LOCAL_WORLD_ALIGNED, ``computeJointTorqueRegressor``);
  (b) ``ContactMonitor.update`` with the compiled backend (observer and detector), (c) with
  ``backend="numpy"``; (d) ``MomentumObserver.update`` alone; (e) the peer, the chain written
  plainly over Pinocchio: the exact observer of bench_observer_speed, the damped point force
  (J·Jᵀ + λI)·f = J·r by ``numpy.linalg.solve`` on J's linear rows, θ = c·φ on the same five
  features with their envelope, alarm |r| > θ, level max |r|/θ. Its simplifications: no input
  checks, no std, no validity gating, no standstill channel, no onset/debounce/events, no SVD
  fallback, fresh arrays per sample; (f) ``InverseDynamicsResidual.update``;
* **batch** [samples/s]: ``ContactMonitor.run(rec)`` compiled and numpy (the wrench's
  ``solve_many`` follows the process backend, ``forcesense._core.BACKEND``, in both),
  ``MomentumObserver.run``, and the floor loop; a fresh monitor per run (as the CLI's), and
  one that has run before (its lazily built point-force core exists). Agreement of run with
  the per-sample update loop (two torque bumps added, so that collisions are detected):
  detected flags identical, levels ≤ 1e-9 relative, wrench ≤ 1e-9 N;
* **recording length**: ``ContactMonitor.run`` (warm) on 1, 2, 4, 8 × a base length, µs/sample
  and max/min of those (1.00 = linear);
* **degrees of freedom**: UR5 (6), Panda (7) (bundled), Baxter (19), Talos full v2 (44) (from
  example-robot-data) on smooth synthetic motion, τ = RNEA + noise (no simulator), hand-built
  thresholds with model terms, the contact at the last link: floor, update, ratio, run.

Targets (issue 21): ``ContactMonitor.update`` ≤ 1.5 × the floor of its Pinocchio calls (one
core); ``ContactMonitor.run`` ≥ 300,000 samples/s on all cores of the process (printed; on
these few seconds of data the fixed cost of a run weighs in, see the length table;
``bench_estimate_hour.py`` gives the figure on an hour).

Absolute times drift by tens of percent between runs on a shared machine; the ratios, taken in
the same rounds, are what to compare.

Usage::

    python benchmarks/bench_estimator_speed.py [--quick] [--seed N] [--json] [--rounds R]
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
from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.estimation.residual import InverseDynamicsResidual
from forcesense.sensorless.estimation.samples import JointSample, samples_of
from forcesense.sensorless.events import CollisionDetector, calibrate_thresholds
from forcesense.sensorless.events.monitor import ContactMonitor
from forcesense.sensorless.events.thresholds import CollisionThresholds
from forcesense.sim import JointReference, SensorSuite, simulate
from speedkit import BIG, big_robot, fmt, rounds_median, smooth_motion, timed

GAIN = 50.0

TORQUE_NOISE = 0.05
LAM = 1e-6
TARGET_UPDATE_RATIO = 1.5
TARGET_RUN = 300_000.0
COMPILED = core.BACKEND == "compiled"
LWA = pin.LOCAL_WORLD_ALIGNED


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="4 s recording (2000 timed), 3 rounds")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of the tables")
    p.add_argument("--rounds", type=int, default=None, help="interleaved rounds (default 7)")
    return p.parse_args(argv)


# ----------------------------------------------------------------------------- timing
# ----------------------------------------------------------------------------- the chain
class Setup:
    """One robot's chain: its inputs, thresholds, contact frame; builds fresh monitors."""

    def __init__(self, robot: RobotModel, thresholds: CollisionThresholds, frame: str) -> None:
        if not thresholds.needs_model:  # the benchmark times the detector with its model terms
            raise SystemExit(f"{robot.name}: thresholds without model terms")
        self.robot, self.thresholds, self.frame = robot, thresholds, frame
        self.inputs = JointTorqueInput(robot, torque_noise=TORQUE_NOISE)

    def observer(self, backend: str | None = None) -> MomentumObserver:
        """A fresh observer."""
        return MomentumObserver(self.robot, self.inputs, gain=GAIN, backend=backend)

    def monitor(self, backend: str | None = None) -> ContactMonitor:
        """A fresh monitor: observer, point force at the frame, detector."""
        r, noise = self.robot, TORQUE_NOISE
        wrench = ContactWrenchEstimator(r, self.frame, np.zeros(3), "force", torque_noise=noise)
        det = CollisionDetector(r, self.thresholds, backend=backend)
        return ContactMonitor(self.observer(backend), contact=wrench, detector=det)


class Floor:
    """The monitor's five Pinocchio calls on one model (the floor)."""

    def __init__(self, st: Setup) -> None:
        m = st.robot.model
        self.m, self.d = m, m.createData()
        self.gm = st.inputs.gravity_model
        self.gd = self.gm.createData()
        self.m0 = pin.Model(m)
        self.m0.gravity = pin.Motion.Zero()
        self.d0 = self.m0.createData()
        self.z = np.zeros(m.nv)
        self.fid = st.robot.frame_id(st.frame)

    def loop(self, rows: list) -> None:
        """The five calls on every (t, q, v, tau, a) row."""
        m, d, gm, gd, m0, d0, z, fid = self.m, self.d, self.gm, self.gd, self.m0, self.d0, \
            self.z, self.fid  # fmt: skip
        cor, grav, rnea = pin.computeCoriolisMatrix, pin.computeGeneralizedGravity, pin.rnea
        jac, reg = pin.computeFrameJacobian, pin.computeJointTorqueRegressor
        for _, q, v, _, a in rows:
            cor(m, d, q, v)
            grav(gm, gd, q)
            rnea(m0, d0, q, z, v)
            jac(m, d, q, fid, LWA)
            reg(m, d, q, v, a)


class Peer:
    """The chain written plainly (module docstring, (e)): observer, point force, thresholds."""

    def __init__(self, st: Setup) -> None:
        self.f, self.k = Floor(st), GAIN
        m = st.robot.model
        pi = np.concatenate([m.inertias[i].toDynamicParameters() for i in range(1, m.njoints)])
        self.abs_pi, self.mass_on_com = np.abs(pi), np.zeros_like(pi)
        for b in range(m.njoints - 1):
            self.mass_on_com[10 * b + 1 : 10 * b + 4] = pi[10 * b]
        self.c = st.thresholds.matrix.T  # (5, nv)
        self.release = st.thresholds.release_time
        self.reset()

    def reset(self) -> None:
        """Forget the state."""
        self.t = self.p = self.u = self.env = None
        self.r = np.zeros(self.f.z.shape)

    def step(self, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
             a: np.ndarray) -> tuple[np.ndarray, np.ndarray, float, bool]:  # fmt: skip
        """One sample → (r [N·m], f [N], level, alarm)."""
        fl = self.f
        C = pin.computeCoriolisMatrix(fl.m, fl.d, q, v)
        g = pin.computeGeneralizedGravity(fl.gm, fl.gd, q)
        p = pin.rnea(fl.m0, fl.d0, q, fl.z, v)  # M(q)·v
        u = tau + C.T @ v - g
        if self.t is not None:
            h = t - self.t
            e = math.exp(-self.k * h)
            self.r = e * self.r + (1.0 - e) * ((p - self.p) / h - self.u)
            decay = math.exp(-h / self.release)
        r = self.r
        J = pin.computeFrameJacobian(fl.m, fl.d, q, fl.fid, LWA)[:3]
        f = np.linalg.solve(J @ J.T + LAM * np.eye(3), J @ r)
        y = np.abs(pin.computeJointTorqueRegressor(fl.m, fl.d, q, v, a))
        phi = np.stack([np.ones_like(v), np.abs(v), np.abs(a), y @ self.abs_pi,
                        y @ self.mass_on_com])  # fmt: skip
        self.env = phi if self.t is None else np.maximum(self.env * decay, phi)
        theta = np.sum(self.c * self.env, axis=0)
        ratio = np.abs(r) / theta
        self.t, self.p, self.u = t, p, u
        return r, f, float(ratio.max()), bool(np.any(ratio > 1.0))


def rows_of(rec: Recording) -> list:
    return list(zip(rec.t.tolist(), rec.q, rec.dq, rec.tau, rec.ddq, strict=True))


def update_loop(make: Callable[[], Any], samples: list[JointSample]) -> float:
    upd = make().update  # a fresh estimator per round, not timed
    t0 = time.perf_counter()
    for s in samples:
        upd(s)
    return time.perf_counter() - t0


def peer_loop(st: Setup, rows: list) -> float:
    step = Peer(st).step
    t0 = time.perf_counter()
    for row in rows:
        step(*row)
    return time.perf_counter() - t0


def run_time(make: Callable[[], Any], rec: Recording, warm: bool = False) -> float:
    """Seconds of est.run(rec) on a fresh estimator (warm: one that has run rec before)."""
    est = make()
    if warm:  # its lazily built parts (the point-force core) exist then
        est.run(rec)
    return timed(lambda: est.run(rec))


# ----------------------------------------------------------------------------- workloads
def panda_setup(duration: float, seed: int) -> tuple[Setup, Recording, Recording, str]:
    """The twin recording, thresholds calibrated on its first half; (setup, half, rest, how)."""
    robot = load_robot("panda", load_meshes=False)
    sensors = replace(SensorSuite.typical(robot, seed=seed), torque_offset=0.0)
    ref = JointReference.random_smooth(robot, seed=seed)
    rec = simulate(robot, duration=duration, sensors=sensors, seed=seed, reference=ref)
    half, rest = rec.slice(0, len(rec) // 2), rec.slice(len(rec) // 2)
    inputs = JointTorqueInput(robot, torque_noise=TORQUE_NOISE)
    cal = MomentumObserver(robot, inputs, gain=GAIN).run(half)
    th, how = calibrate_thresholds(cal, half, robot), "calibrated"
    if not th.needs_model:  # this seed's calibration dropped them: set them by hand
        th, how = replace(th, mass=np.full(robot.nv, 0.05), com=np.full(robot.nv, 0.005)), \
            "calibrated, model terms set by hand"  # fmt: skip
    return Setup(robot, th, "panda_link8"), half, rest, how


def synthetic_recording(robot: RobotModel, n: int, seed: int) -> Recording:
    """Random smooth q within the limits, exact q̇ and q̈, τ = RNEA(q, q̇, q̈) + noise."""
    t, q, dq, ddq, _, rng = smooth_motion(robot, n, seed)
    m, d = robot.model, robot.model.createData()
    tau = np.array([pin.rnea(m, d, q[k], dq[k], ddq[k]) for k in range(n)])
    tau += rng.normal(0.0, TORQUE_NOISE, tau.shape)
    return Recording(t=t, joint_names=robot.joint_names, q=q, dq=dq, ddq=ddq, tau=tau,
                     robot=robot.name)  # fmt: skip


def last_link(robot: RobotModel) -> str:
    """The end effector, else the last body frame of the last joint."""
    m = robot.model
    return robot.end_effector or [f.name for f in m.frames if f.type == pin.FrameType.BODY
                                  and f.parentJoint == m.njoints - 1][-1]  # fmt: skip


def hand_thresholds(robot: RobotModel) -> CollisionThresholds:
    nv, s = robot.nv, np.full(robot.nv, TORQUE_NOISE)
    return CollisionThresholds(robot.joint_names, base=np.full(nv, 3.0), velocity=0.5,
                               acceleration=0.05, mass=0.05, com=0.005, noise=s,
                               smooth_noise=s)  # fmt: skip


# ----------------------------------------------------------------------------- tables
def per_sample_table(st: Setup, rec: Recording, rounds: int) -> dict[str, Any]:
    rows, samples, fl = rows_of(rec), list(samples_of(rec)), Floor(st)
    fns: dict[str, Callable[[], float]] = {"floor": lambda: timed(lambda: fl.loop(rows))}
    if COMPILED:
        fns["monitor_update"] = lambda: update_loop(lambda: st.monitor("compiled"), samples)
    fns["monitor_update_numpy"] = lambda: update_loop(lambda: st.monitor("numpy"), samples)
    fns["observer_update"] = lambda: update_loop(st.observer, samples)
    fns["peer"] = lambda: peer_loop(st, rows)
    fns["residual_update"] = lambda: update_loop(
        lambda: InverseDynamicsResidual(st.robot, st.inputs), samples)  # fmt: skip
    med = rounds_median(fns, rounds)
    n, f0 = len(rows), med["floor"]
    out: dict[str, Any] = {k: {"us": med[k] / n * 1e6, "x_floor": med[k] / f0} for k in med}
    out.setdefault("monitor_update", None)
    return out


def monitor_arrays(log_or_states: Any) -> dict[str, np.ndarray]:
    if isinstance(log_or_states, list):
        s = log_or_states
        return {"detected": np.array([x.collision.detected for x in s]),
                "level": np.array([x.collision.level for x in s]),
                "wrench": np.array([x.wrench.vector for x in s]),
                "tau": np.array([x.estimate.tau_ext for x in s])}  # fmt: skip
    log = log_or_states
    return {"detected": np.asarray(log.detected), "level": np.asarray(log.level),
            "wrench": np.asarray(log.wrench), "tau": np.asarray(log.estimates.tau_ext)}  # fmt: skip


def nan_diff(a: np.ndarray, b: np.ndarray) -> float:
    """Max |a − b|: NaN in both counts 0, in one only ∞."""
    d = np.where(np.isnan(a) & np.isnan(b), 0.0, np.abs(a - b))
    return float(np.nan_to_num(d, nan=np.inf).max())


def compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, Any]:
    lev = np.abs(a["level"] - b["level"]) / np.maximum(np.abs(b["level"]), 1e-12)
    return {"detected_identical": bool(np.array_equal(a["detected"], b["detected"])),
            "level_rel": float(lev.max()), "wrench_N": nan_diff(a["wrench"], b["wrench"]),
            "tau_Nm": float(np.abs(a["tau"] - b["tau"]).max()),
            "detected_samples": int(np.sum(b["detected"]))}  # fmt: skip


def agreement(st: Setup, rec: Recording) -> dict[str, Any]:
    """Run vs update etc. on ``rec`` with two 150 ms torque bumps of 8 N·m (detections)."""
    tau, n, backend = rec.tau.copy(), len(rec), "compiled" if COMPILED else "numpy"
    for k in (n // 4, 5 * n // 8):
        tau[k : k + 150, -3:] += 8.0
    rec = replace(rec, tau=tau)
    mon = st.monitor(backend)
    upd = monitor_arrays([mon.update(s) for s in samples_of(rec)])
    run = monitor_arrays(st.monitor(backend).run(rec))
    run_np = monitor_arrays(st.monitor("numpy").run(rec))
    peer = Peer(st)
    out = [peer.step(*row) for row in rows_of(rec)]
    r, f = np.array([o[0] for o in out]), np.array([o[1] for o in out])
    valid = np.isfinite(upd["wrench"][:, 0])
    return {
        "run_vs_update": compare(run, upd),
        "numpy_run_vs_update": compare(run_np, upd) if COMPILED else None,
        "peer_vs_update": {"tau_Nm": float(np.abs(r - upd["tau"]).max()),
                           "force_N": float(np.abs(f[valid] - upd["wrench"][valid, :3]).max())},
    }  # fmt: skip


def batch_table(st: Setup, rec: Recording, rounds: int) -> dict[str, Any]:
    rows, fl = rows_of(rec), Floor(st)
    fns: dict[str, Callable[[], float]] = {"floor": lambda: timed(lambda: fl.loop(rows))}
    if COMPILED:
        fns["monitor_run"] = lambda: run_time(lambda: st.monitor("compiled"), rec)
        fns["monitor_run_warm"] = lambda: run_time(lambda: st.monitor("compiled"), rec, True)
    fns["monitor_run_numpy"] = lambda: run_time(lambda: st.monitor("numpy"), rec)
    fns["observer_run"] = lambda: run_time(st.observer, rec)
    med = rounds_median(fns, rounds)
    n, f0 = len(rec), med["floor"]
    out: dict[str, Any] = {k: {"samples_per_s": n / med[k], "x_floor": med[k] / f0} for k in med}
    for k in ("monitor_run", "monitor_run_warm"):
        out.setdefault(k, None)
    return out


def length_table(st: Setup, rec: Recording, rounds: int) -> dict[str, Any]:
    base = len(rec) // 8
    recs = {m: rec.slice(0, m * base) for m in (1, 2, 4, 8)}
    fns = {str(m): (lambda r=r: run_time(st.monitor, r, True)) for m, r in recs.items()}
    med = rounds_median(fns, rounds)
    rows = [{"samples": len(recs[m]), "us_per_sample": med[str(m)] / len(recs[m]) * 1e6}
            for m in recs]  # fmt: skip
    us = [r["us_per_sample"] for r in rows]
    return {"rows": rows, "linearity": max(us) / min(us)}


def dof_table(cases: list[tuple[Setup, Recording]], rounds: int) -> list[dict[str, Any]]:
    out = []
    for st, rec in cases:
        rows, samples, fl = rows_of(rec), list(samples_of(rec)), Floor(st)
        fns: dict[str, Callable[[], float]] = {
            "floor": lambda fl=fl, rows=rows: timed(lambda: fl.loop(rows)),
            "update": lambda st=st, s=samples: update_loop(st.monitor, s),
            "run": lambda st=st, rec=rec: run_time(st.monitor, rec),
        }
        med = rounds_median(fns, rounds)
        n = len(rows)
        f0, up = med["floor"] / n * 1e6, med["update"] / n * 1e6
        out.append({"robot": st.robot.name, "nv": st.robot.nv, "frame": st.frame,
                    "samples": n, "floor_us": f0, "update_us": up, "ratio": up / f0,
                    "run_samples_per_s": n / med["run"],
                    "run_x_floor": med["run"] / med["floor"]})  # fmt: skip
    return out


# ----------------------------------------------------------------------------- output
def report(res: dict[str, Any]) -> None:
    print(f"sensorless chain speed: Panda 7 DOF, {res['samples']} timed samples at 1 kHz "
          f"(thresholds {res['thresholds_source']} on {res['calibration_samples']}, model "
          f"terms {res['needs_model']}), K_O = {GAIN:g} /s, backend {res['backend']} "
          f"({res['backend_reason']}), {res['rounds']} interleaved rounds, seed "
          f"{res['seed']}")  # fmt: skip
    labels = {
        "floor": "(a) floor: 5 Pinocchio calls from Python",
        "monitor_update": "(b) ContactMonitor.update, compiled",
        "monitor_update_numpy": "(c) ContactMonitor.update, numpy",
        "observer_update": "(d) MomentumObserver.update (alone)",
        "peer": "(e) peer: the chain written plainly",
        "residual_update": "(f) InverseDynamicsResidual.update",
    }
    print(f"\nper sample, one core{'':26}µs/sample    × floor")
    for k, lab in labels.items():
        row = res["per_sample"][k] or {"us": None, "x_floor": None}
        print(f"  {lab:<44}{fmt(row['us'], '9.2f'):>9}  {fmt(row['x_floor'], '9.2f'):>9}")
    t = res["update_target"]
    print(f"  {'PASS' if t['pass'] else 'MISS'}: ContactMonitor.update = "
          f"{fmt(t['ratio'], '.2f')} × its floor (target ≤ {TARGET_UPDATE_RATIO})")  # fmt: skip
    a = res["agreement"]
    for key, lab in (("run_vs_update", "run vs update"),
                     ("numpy_run_vs_update", "numpy run vs update")):  # fmt: skip
        c = a[key]
        if c is not None:
            print(f"\nagreement, {lab}: detected identical {c['detected_identical']} "
                  f"({c['detected_samples']} detected), level {c['level_rel']:.1e} rel "
                  f"(≤ 1e-9), wrench {c['wrench_N']:.1e} N (≤ 1e-9), τ {c['tau_Nm']:.1e} N·m",
                  end="")  # fmt: skip
    p = a["peer_vs_update"]
    print(f"\nagreement, peer vs update: τ {p['tau_Nm']:.1e} N·m, force {p['force_N']:.1e} N")
    blab = {
        "floor": "floor loop (5 calls, Python, 1 core)",
        "monitor_run": f"ContactMonitor.run, compiled ({res['threads']} cores)",
        "monitor_run_warm": "  the same, a monitor that has run before",
        "monitor_run_numpy": "ContactMonitor.run, numpy",
        "observer_run": f"MomentumObserver.run ({res['threads']} cores)",
    }
    print(f"\nbatch{'':40}samples/s  time × floor")
    for k, lab in blab.items():
        row = res["batch"][k] or {"samples_per_s": None, "x_floor": None}
        print(f"  {lab:<42}{fmt(row['samples_per_s'], '12,.0f'):>12}  "
              f"{fmt(row['x_floor'], '10.3f'):>10}")  # fmt: skip
    t = res["run_target"]
    print(f"  {'PASS' if t['pass'] else 'MISS'}: ContactMonitor.run on {t['threads']} cores = "
          f"{fmt(t['samples_per_s'], ',.0f')} samples/s on {res['samples']:,} samples (target "
          f"≥ {TARGET_RUN:,.0f}; on an hour: bench_estimate_hour.py)")  # fmt: skip
    ls = res["length_scaling"]
    print("\nrecording length, ContactMonitor.run (warm) samples  µs/sample")
    for r in ls["rows"]:
        print(f"  {'':38}{r['samples']:>8}  {r['us_per_sample']:10.3f}")
    print(f"  linearity (max/min µs/sample): {ls['linearity']:.2f} (1.00 = linear)")
    print("\ndegrees of freedom (synthetic)  nv  samples  floor µs  update µs  × floor"
          "   run samples/s  run × floor")  # fmt: skip
    for r in res["dof_scaling"]:
        print(f"  {r['robot']:<28}{r['nv']:>4}{r['samples']:>9}  {r['floor_us']:8.2f}  "
              f"{r['update_us']:9.2f}  {r['ratio']:7.2f}  {r['run_samples_per_s']:>14,.0f}"
              f"  {r['run_x_floor']:11.3f}")  # fmt: skip


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    rounds = args.rounds or (3 if args.quick else 7)
    st, half, rec, how = panda_setup(4.0 if args.quick else 10.0, args.seed)
    res: dict[str, Any] = {"benchmark": "estimator_speed", "quick": args.quick,
                           "seed": args.seed, "backend": core.BACKEND,
                           "backend_reason": core.BACKEND_REASON,
                           "threads": core.default_threads(), "rounds": rounds,
                           "samples": len(rec), "calibration_samples": len(half),
                           "needs_model": st.thresholds.needs_model,
                           "thresholds_source": how}  # fmt: skip
    res["agreement"] = agreement(st, rec)
    res["per_sample"] = per_sample_table(st, rec, rounds)
    mu = res["per_sample"]["monitor_update"]
    ratio = None if mu is None else mu["x_floor"]
    res["update_target"] = {"ratio": ratio, "target": TARGET_UPDATE_RATIO,
                            "pass": ratio is not None and ratio <= TARGET_UPDATE_RATIO}  # fmt: skip
    res["batch"] = batch_table(st, rec, rounds)
    mr = res["batch"]["monitor_run"]
    sps = None if mr is None else mr["samples_per_s"]
    res["run_target"] = {"samples_per_s": sps, "target": TARGET_RUN, "threads": res["threads"],
                         "pass": sps is not None and sps >= TARGET_RUN}  # fmt: skip
    res["length_scaling"] = length_table(st, rec, rounds)
    n_dof = 500 if args.quick else 2000
    robots = [load_robot("ur5", load_meshes=False), st.robot] + [big_robot(nv) for nv in BIG]
    cases = [(Setup(r, hand_thresholds(r), last_link(r)), synthetic_recording(r, n_dof, i))
             for i, r in enumerate(robots, start=args.seed)]  # fmt: skip
    res["dof_scaling"] = dof_table(cases, rounds)
    if args.json:
        print(json.dumps(res))
    else:
        report(res)
    return res


if __name__ == "__main__":
    main()

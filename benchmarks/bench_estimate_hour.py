"""Benchmark: ``forcesense estimate`` on an hour of 1 kHz data, end to end.

Workload: a Panda recording (``robot="panda"``, its joint names, 1 kHz) of smooth synthetic
motion within the joint limits (three sines per joint), τ = RNEA(q, q̇, q̈) − τ_ext plus
seeded white noise σ = 0.05 N·m, τ_ext = Jᵀ·F of rectangular "contacts" (F = 25 N down at
``panda_link8`` for 200 ms, one every 5 min, at least three); q, q̇ and τ saved (no q̈, no
truth, as a robot's log), written with ``Recording.save``. A separate contact-free 10 s
recording (another seed) is the ``--calibrate`` file; its thresholds' ``needs_model`` is
reported (the CLI calibrates on it itself).

Figures:

* **CLI**: wall time of ``forcesense estimate HOUR.npz --calibrate FREE.npz -o OUT.npz --quiet
  --force`` in a subprocess (interpreter start, imports, loading, calibration, the monitor,
  the summary and writing), samples/s and the projected time for one hour (3.6 M samples);
* **in process**, the same steps timed one by one: load the recording, load the robot (with
  meshes, as the CLI does with ``--calibrate``: the detector localizes collisions), calibrate
  (load FREE + ``thresholds_from``), ``replay()`` (of which the monitor's run, as the summary
  reports it), and writing the .npz the CLI writes; then, on the first ``--parts`` samples, the
  monitor's parts: the observer's batch run, the wrench's ``solve_many`` (the CLI's contact
  model for 7 joints is ``auto`` → the six-component wrench, weighted; beside it a point
  force's) and the detector (run of observer + detector − observer's run, no localization).

Targets (issue 21): an hour of 1 kHz data end to end under 30 s (PASS/MISS on the projection);
``ContactMonitor.run`` ≥ 300,000 samples/s on the hour (its own time, as the summary reports
it, which includes localizing every detected event on the meshes).

Usage::

    python benchmarks/bench_estimate_hour.py [--quick] [--seconds S] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import pinocchio as pin

import forcesense._core as core
from forcesense.recording import Recording
from forcesense.robot import RobotModel, load_robot
from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.replay import ReplayOptions, replay, resolved_contact, thresholds_from

RATE = 1000.0
HOUR = 3_600_000
TARGET_S = 30.0
TARGET_MONITOR = 300_000  # ContactMonitor.run [samples/s]: an hour in 12 s (issue: < 15 s)
NOISE = 0.05
FRAME = "panda_link8"
FORCE = np.array([0.0, 0.0, -25.0])
BUMP_S = 0.2
CHUNK = 200_000


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="60 s of data instead of an hour")
    p.add_argument("--seconds", type=float, default=None, help="recorded time [s]")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of the text")
    p.add_argument("--parts", type=int, default=120_000, help="samples for the parts split")
    p.add_argument("--dir", type=Path, default=None, help="keep the files here (default: temp)")
    return p.parse_args(argv)


def rnea_many(model: pin.Model, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """RNEA over rows, in chunks by ``rneaInParallel`` (per sample where it is missing)."""
    n, nv = q.shape
    out = np.empty((n, nv))
    if not hasattr(pin, "rneaInParallel"):
        d = model.createData()
        for k in range(n):
            out[k] = pin.rnea(model, d, q[k], v[k], a[k])
        return out
    threads = core.default_threads()
    pool = pin.ModelPool(model, threads)
    for s in range(0, n, CHUNK):
        e = min(n, s + CHUNK)
        Q, V, A = (np.asfortranarray(x[s:e].T) for x in (q, v, a))
        tau = np.zeros((nv, e - s), order="F")
        pin.rneaInParallel(threads, pool, Q, V, A, tau)
        out[s:e] = tau.T
    return out


def motion(robot: RobotModel, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """t, q, q̇, q̈: three sines per joint, inside 80 % of the range around its middle."""
    rng = np.random.default_rng(seed)
    nv = robot.nv
    lo, hi = robot.q_lower, robot.q_upper
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    w = 2.0 * np.pi * rng.uniform(0.05, 0.3, (3, nv))
    ph = rng.uniform(0.0, 2.0 * np.pi, (3, nv))
    c = rng.uniform(0.5, 1.0, (3, nv))
    c *= 0.8 * np.minimum(half, 1.2) / c.sum(axis=0)  # Σ amplitudes ≤ 0.8 × half the range
    t = np.arange(n) / RATE
    q, dq, ddq = np.tile(mid, (n, 1)), np.zeros((n, nv)), np.zeros((n, nv))
    for i in range(3):  # one sine at a time: (n, nv) temporaries only
        arg = np.multiply.outer(t, w[i]) + ph[i]
        s, co = np.sin(arg), np.cos(arg)
        q += c[i] * s
        dq += c[i] * w[i] * co
        ddq -= c[i] * w[i] ** 2 * s
    return t, q, dq, ddq


def make_recording(robot: RobotModel, n: int, seed: int, bumps: int) -> tuple[Recording, list]:
    """The recording (module docstring) and its contacts' (start, stop) sample indices."""
    t, q, dq, ddq = motion(robot, n, seed)
    tau = rnea_many(robot.model, q, dq, ddq)
    tau += np.random.default_rng(seed + 1).normal(0.0, NOISE, tau.shape)
    spans = []
    if bumps:
        m, d, fid = robot.model, robot.model.createData(), robot.frame_id(FRAME)
        width = int(BUMP_S * RATE)
        for k0 in np.linspace(0, n, bumps + 2)[1:-1].astype(int).tolist():
            for k in range(k0, min(n, k0 + width)):
                J = pin.computeFrameJacobian(m, d, q[k], fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                tau[k] -= J.T @ FORCE  # M·q̈ + C·q̇ + g = τ + τ_ext
            spans.append((k0, min(n, k0 + width)))
    rec = Recording(t=t, joint_names=robot.joint_names, q=q, dq=dq, tau=tau, robot="panda",
                    metadata={"name": "hour", "contacts": spans})  # fmt: skip
    return rec, spans


def timed(fn: Any) -> tuple[float, Any]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def cli_time(hour: Path, free: Path, out: Path) -> float:
    exe = Path(sys.executable).parent / "forcesense"
    cmd = [str(exe), "estimate", str(hour), "--calibrate", str(free), "-o", str(out),
           "--quiet", "--force"]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise SystemExit(f"forcesense estimate failed ({proc.returncode}): {proc.stderr}")
    return wall


def in_process(hour: Path, free: Path, out: Path) -> dict[str, Any]:
    """The CLI's steps one by one (module docstring)."""
    from forcesense.cli.estimate import _write  # the writer the CLI uses for -o

    split: dict[str, float] = {}
    split["load_s"], rec = timed(lambda: Recording.load(hour))
    split["robot_s"], robot = timed(lambda: load_robot("panda", load_meshes=True))
    split["calibrate_s"], thr = timed(lambda: thresholds_from(Recording.load(free), robot))
    split["replay_s"], (log, summary) = timed(lambda: replay(rec, robot, thresholds=thr))
    split["monitor_run_s"] = summary.seconds
    split["write_s"], _ = timed(lambda: _write(out, rec, log))
    split["total_s"] = sum(split[k] for k in ("load_s", "robot_s", "calibrate_s", "replay_s",
                                              "write_s"))  # fmt: skip
    return {"split": split, "needs_model": thr.needs_model, "events": len(summary.events),
            "detected_samples": int(np.sum(log.detected)), "rec": rec, "robot": robot,
            "thresholds": thr}  # fmt: skip


def parts(rec: Recording, robot: RobotModel, thr: Any, n: int) -> dict[str, Any]:
    """The monitor's parts on the first n samples: observer batch, solve_many, the rest.

    The monitors here have no localizer; the detector's share is run(observer + detector)
    − the observer's run (a difference of two timings: it can come out slightly negative).
    """
    from forcesense.sensorless.events import CollisionDetector
    from forcesense.sensorless.events.monitor import ContactMonitor

    r = rec.slice(0, min(n, len(rec)))
    opts = ReplayOptions()
    inputs = JointTorqueInput(robot, torque_noise=opts.torque_noise)
    model = resolved_contact(opts.contact, robot.nv)
    obs = MomentumObserver(robot, inputs, gain=opts.gain)
    t_obs, series = timed(lambda: obs.run(r))
    wr = ContactWrenchEstimator(robot, robot.end_effector or FRAME, np.zeros(3), model,
                                torque_noise=opts.torque_noise, weighted=opts.weighted)  # fmt: skip
    t_wr, _ = timed(lambda: wr.solve_many(r.q, series.tau_ext, series.std, series.valid))
    force = ContactWrenchEstimator(robot, robot.end_effector or FRAME, np.zeros(3), "force",
                                   torque_noise=opts.torque_noise)  # fmt: skip
    t_force, _ = timed(lambda: force.solve_many(r.q, series.tau_ext, series.std, series.valid))
    det = ContactMonitor(MomentumObserver(robot, inputs, gain=opts.gain),
                         detector=CollisionDetector(robot, thr))  # fmt: skip
    t_det, _ = timed(lambda: det.run(r))  # observer + detector
    mon = ContactMonitor(MomentumObserver(robot, inputs, gain=opts.gain), contact=wr,
                         detector=CollisionDetector(robot, thr))  # fmt: skip
    t_mon, _ = timed(lambda: mon.run(r))
    us = 1e6 / len(r)
    return {"samples": len(r), "contact_model": model, "weighted": opts.weighted,
            "observer_run_us": t_obs * us, "solve_many_us": t_wr * us,
            "solve_many_point_force_us": t_force * us, "monitor_run_us": t_mon * us,
            "observer_detector_run_us": t_det * us,
            "detector_us": (t_det - t_obs) * us}  # fmt: skip


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    seconds = args.seconds if args.seconds is not None else (60.0 if args.quick else 3600.0)
    n = round(seconds * RATE)
    robot = load_robot("panda", load_meshes=False)
    tmp = None if args.dir is not None else tempfile.TemporaryDirectory(prefix="fs_hour_")
    where = args.dir if args.dir is not None else Path(tmp.name)  # type: ignore[union-attr]
    where.mkdir(parents=True, exist_ok=True)
    hour, free, out = where / "hour.npz", where / "free.npz", where / "out.npz"
    bumps = max(3, int(seconds // 300))
    t0 = time.perf_counter()
    rec, spans = make_recording(robot, n, args.seed, bumps)
    t1 = time.perf_counter()
    rec.save(hour)
    t_gen, t_save = t1 - t0, time.perf_counter() - t1
    del rec  # the CLI and the in-process replay load the file
    make_recording(robot, 10_000, args.seed + 100, 0)[0].save(free)
    res: dict[str, Any] = {"benchmark": "estimate_hour", "quick": args.quick, "seed": args.seed,
                           "samples": n, "seconds_of_data": seconds, "contacts": len(spans),
                           "backend": core.BACKEND, "threads": core.default_threads(),
                           "generate_s": t_gen, "save_s": t_save,
                           "file_mb": hour.stat().st_size / 2**20}  # fmt: skip
    wall = cli_time(hour, free, out)
    proj = wall * HOUR / n
    res["cli"] = {"wall_s": wall, "samples_per_s": n / wall, "projected_hour_s": proj,
                  "target_s": TARGET_S, "pass": proj < TARGET_S}  # fmt: skip
    ip = in_process(hour, free, out)
    split = ip["split"]
    res["in_process"] = {**split, "samples_per_s_monitor": n / split["monitor_run_s"],
                         "projected_hour_s": split["total_s"] * HOUR / n}  # fmt: skip
    res["cli_overhead_s"] = wall - split["total_s"]
    res["needs_model"], res["events"] = ip["needs_model"], ip["events"]
    res["detected_samples"] = ip["detected_samples"]
    res["parts"] = parts(ip["rec"], ip["robot"], ip["thresholds"], args.parts)
    if tmp is not None:
        tmp.cleanup()
    if args.json:
        print(json.dumps(res))
    else:
        report(res)
    return res


def report(res: dict[str, Any]) -> None:
    c, ip, p = res["cli"], res["in_process"], res["parts"]
    print(f"forcesense estimate, end to end: Panda, {res['samples']:,} samples at 1 kHz "
          f"({res['seconds_of_data']:g} s, {res['contacts']} contacts, {res['file_mb']:.0f} MiB"
          f"), backend {res['backend']}, {res['threads']} cores, seed {res['seed']}")  # fmt: skip
    print(f"  (generated in {res['generate_s']:.1f} s, saved in {res['save_s']:.1f} s; "
          f"calibration thresholds need the model: {res['needs_model']}; {res['events']} "
          f"collision events, {res['detected_samples']} samples detected)")  # fmt: skip
    print(f"\nCLI (subprocess): {c['wall_s']:.2f} s wall, {c['samples_per_s']:,.0f} samples/s, "
          f"projected one hour {c['projected_hour_s']:.1f} s")  # fmt: skip
    print(f"  {'PASS' if c['pass'] else 'MISS'}: an hour of 1 kHz data in "
          f"{c['projected_hour_s']:.1f} s (target < {TARGET_S:g} s)")  # fmt: skip
    print("\nin process                                 s      share")
    tot = ip["total_s"]
    for k, lab in (("load_s", "load the recording"), ("robot_s", "load the robot (meshes)"),
                   ("calibrate_s", "calibrate (load FREE + thresholds_from)"),
                   ("replay_s", "replay()"), ("monitor_run_s", "  of which ContactMonitor.run"),
                   ("write_s", "write OUT.npz"), ("total_s", "total")):  # fmt: skip
        print(f"  {lab:<40}{ip[k]:7.2f}  {ip[k] / tot:8.1%}")
    print(f"  CLI overhead (interpreter, imports, summary, checks): {res['cli_overhead_s']:.2f} s;"
          f" monitor {ip['samples_per_s_monitor']:,.0f} samples/s; projected hour in process "
          f"{ip['projected_hour_s']:.1f} s")  # fmt: skip
    sps = ip["samples_per_s_monitor"]
    print(f"  {'PASS' if sps >= TARGET_MONITOR else 'MISS'}: ContactMonitor.run "
          f"{sps:,.0f} samples/s, {ip['monitor_run_s']:.1f} s, {res['events']} events localized "
          f"(target ≥ {TARGET_MONITOR:,} samples/s)")  # fmt: skip
    print(f"\nthe monitor's parts on {p['samples']:,} samples (µs/sample): observer run "
          f"{p['observer_run_us']:.2f}, solve_many ({p['contact_model']}, weighted "
          f"{p['weighted']}) {p['solve_many_us']:.2f} (a point force: "
          f"{p['solve_many_point_force_us']:.2f}), the detector {p['detector_us']:.2f} (run "
          f"observer + detector {p['observer_detector_run_us']:.2f}); ContactMonitor.run "
          f"{p['monitor_run_us']:.2f}")  # fmt: skip
    if not math.isfinite(c["wall_s"]):  # pragma: no cover
        raise SystemExit("no CLI time")


if __name__ == "__main__":
    main()

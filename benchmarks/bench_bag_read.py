"""Benchmark: reading joint states from an MCAP bag into a Recording, against plain rosbags.

A ROS 2 MCAP bag with ``N`` ``sensor_msgs/JointState`` messages at 1 kHz (7 joints: position,
velocity and effort; full run: N = 3,600,000, one hour; ``--quick``: 20,000) is written once
into a temporary folder with ``forcesense.io.bags.write_bag``. Then it is read twice:

1. ``baseline``: rosbags' plain loop, ``AnyReader`` with one ``deserialize`` per message,
   position/velocity/effort and the header stamp collected into arrays;
2. ``forcesense``: ``forcesense.io.read_bag(path, robot joint order)`` → a
   ``Recording`` (the bulk numpy decoder, time selection, alignment, validation).

3. ``replay``: the model-based estimator over what was read (``ContactMonitor``: momentum
   observer and the wrench at the flange on the Panda model; on the first 60 s at most), so
   that reading and estimating rates can be compared: the replay is limited by the
   estimator, not by the bag.

Each run reports its wall time, messages per second and the factor versus real time
(recorded duration / reading time). The target: one hour of 1 kHz joint states read in under
36 s, i.e. at least 100× real time (scaled: ``N / 1000 / 100`` seconds for N messages). The
two readings must agree exactly (``max_abs_difference`` = 0). Exit status 0 whatever the
figures.

Usage::

    python benchmarks/bench_bag_read.py [--quick] [--messages N] [--json] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

RATE = 1000.0
JOINTS = tuple(f"panda_joint{k}" for k in range(1, 8))
TOPIC = "/joint_states"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="20,000 messages instead of 3.6 million")
    p.add_argument("--messages", type=int, default=None, help="number of messages")
    p.add_argument("--seed", type=int, default=0, help="seed of the joint signals")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of a table")
    p.add_argument("--keep", type=Path, default=None, help="write the bag here and keep it")
    p.add_argument("--skip-baseline", action="store_true", help="time forcesense only")
    return p.parse_args(argv)


def make_bag(path: Path, n: int, seed: int) -> dict[str, Any]:
    """Write n JointState messages at 1 kHz (smooth random motion) into an MCAP bag."""
    from forcesense.io.bags import JointStateTopic, write_bag

    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    amp, freq, phase = rng.uniform(0.2, 1.0, 7), rng.uniform(0.05, 0.5, 7), rng.uniform(0, 6, 7)
    q = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    dq = amp * 2 * np.pi * freq * np.cos(2 * np.pi * freq * t[:, None] + phase)
    tau = 5.0 * q + rng.normal(0, 0.05, q.shape)
    topic = JointStateTopic(TOPIC, t, JOINTS, position=q, velocity=dq, effort=tau)
    start = time.perf_counter()
    write_bag(path, [topic], time_origin_ns=1_700_000_000_000_000_000)
    wall = time.perf_counter() - start
    return {"write_s": wall, "bytes": path.stat().st_size, "messages": n}


def read_baseline(path: Path) -> tuple[float, dict[str, np.ndarray]]:
    """The baseline: rosbags' AnyReader.messages + one deserialize per message, into arrays."""
    from rosbags.highlevel import AnyReader

    start = time.perf_counter()
    stamps, pos, vel, eff = [], [], [], []
    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC]
        for conn, _, raw in reader.messages(connections=conns):
            msg: Any = reader.deserialize(raw, conn.msgtype)
            stamps.append(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)
            pos.append(msg.position)
            vel.append(msg.velocity)
            eff.append(msg.effort)
    out = {
        "stamp": np.array(stamps, np.int64),
        "q": np.array(pos),
        "dq": np.array(vel),
        "tau": np.array(eff),
    }
    return time.perf_counter() - start, out


def read_forcesense(path: Path) -> tuple[float, Any]:
    """forcesense.io.read_bag into a Recording."""
    from forcesense.io import read_bag

    start = time.perf_counter()
    rec = read_bag(path, joint_names=JOINTS)
    return time.perf_counter() - start, rec


def _figures(wall: float, n: int) -> dict[str, float]:
    duration = n / RATE
    return {
        "wall_s": wall,
        "messages_per_s": n / wall if wall > 0 else 0.0,
        "real_time_factor": duration / wall if wall > 0 else 0.0,
    }


def replay_rate(rec: Any) -> float:
    """Wall time [s] of the observer + flange wrench over ``rec`` (Panda model)."""
    from forcesense.robot import load_robot
    from forcesense.sensorless import (
        ContactMonitor,
        ContactWrenchEstimator,
        JointTorqueInput,
        MomentumObserver,
    )

    robot = load_robot("panda", load_meshes=False)
    mon = ContactMonitor(
        MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05)),
        contact=ContactWrenchEstimator(robot, "panda_link8", np.zeros(3), "force"),
    )
    t0 = time.perf_counter()
    mon.run(rec)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    n = args.messages or (20_000 if args.quick else 3_600_000)
    if n < 10:
        raise SystemExit("--messages must be at least 10")
    tmp = Path(tempfile.mkdtemp(prefix="bench_bag_read."))
    folder = args.keep or tmp
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"joint_states_{n}.mcap"
    try:
        made = make_bag(path, n, args.seed) if not path.exists() else {"write_s": 0.0}
        made.update(bytes=path.stat().st_size, messages=n)
        fs_wall, rec = read_forcesense(path)
        runs = {"forcesense": {**_figures(fs_wall, n), "samples": len(rec)}}
        m = min(n, 60_000)
        rep_wall = replay_rate(rec.slice(0, m))
        runs["replay"] = {**_figures(rep_wall, m), "samples": m}
        diff = None
        if not args.skip_baseline:
            base_wall, base = read_baseline(path)
            runs["baseline"] = {**_figures(base_wall, n), "samples": len(base["stamp"])}
            t_base = (base["stamp"] - base["stamp"][0]) * 1e-9
            diff = max(
                float(np.max(np.abs(rec.t - t_base))),
                *(float(np.max(np.abs(getattr(rec, k) - base[k]))) for k in ("q", "dq", "tau")),
            )
    finally:
        if args.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)
    target_s = n / RATE / 100.0
    fs = runs["forcesense"]
    out: dict[str, Any] = {
        "benchmark": "bag_read",
        "quick": args.quick,
        "messages": n,
        "duration_s": n / RATE,
        "joints": len(JOINTS),
        "bag": {"storage": "mcap", **made},
        "runs": runs,
        "target_s": target_s,
        "target_real_time_factor": 100.0,
        "meets_target": fs["wall_s"] < target_s,
        "speedup_vs_baseline": (
            runs["baseline"]["wall_s"] / fs["wall_s"]
            if "baseline" in runs and fs["wall_s"]
            else 0.0
        ),
        "all_samples_read": fs["samples"] == n,
        "io_limited": runs["replay"]["messages_per_s"] > fs["messages_per_s"],
    }
    if diff is not None:
        out["max_abs_difference"] = diff
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(
            f"MCAP bag: {n} JointState messages at 1 kHz ({n / RATE:g} s, {len(JOINTS)} joints), "
            f"{made['bytes'] / 1e6:.1f} MB, written in {made['write_s']:.1f} s"
        )
        print(f"{'run':<12}{'wall s':>10}{'msgs/s':>14}{'x real time':>14}{'samples':>10}")
        for name, r in runs.items():
            print(
                f"{name:<12}{r['wall_s']:>10.2f}{r['messages_per_s']:>14,.0f}"
                f"{r['real_time_factor']:>14.0f}{r['samples']:>10}"
            )
        print(
            f"target: under {target_s:.2f} s (100x real time): "
            f"{'MET' if out['meets_target'] else 'MISSED'}; forcesense / baseline speed-up "
            f"{out['speedup_vs_baseline']:.1f}x; max |difference| {out.get('max_abs_difference')}"
        )
        limit = "the bag" if out["io_limited"] else "the estimator"
        print(f"replay with estimation is limited by {limit}: reading "
              f"{fs['messages_per_s']:,.0f} samples/s, estimating "
              f"{runs['replay']['messages_per_s']:,.0f} samples/s")  # fmt: skip
    return out


if __name__ == "__main__":
    main()

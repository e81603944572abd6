"""Benchmark: tool payload identification and gravity compensation accuracy.

A 1.2 kg tool with its centre of mass at (10, −5, 60) mm and a sensor bias, read at 24 suggested
orientations (:func:`suggest_poses`) with 0.05 N / 0.002 N·m noise, is identified by
:func:`identify_payload`; the identified model then compensates readings at 200 fresh random
orientations with no contact. Repeated over seeded trials.

Figures (targets): mass error ≤ 2 g, centre-of-mass error ≤ 1 mm, compensated non-contact force
≤ 0.1 N RMS. Baselines in the same run: the raw readings (no compensation) and the common
practice of re-zeroing (taring the raw reading) at one orientation, each as the share of
non-contact error removed (anchor: recursive gravity/bias compensation removes over 95 %).

Usage::

    python benchmarks/bench_payload.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from forcesense.ftsensor import Payload, compensate, identify_payload, suggest_poses, tool_wrench

TOOL = Payload(1.2, [0.010, -0.005, 0.060], [1.5, -0.7, 3.0, 0.05, -0.02, 0.01])
NOISE = np.array([0.05] * 3 + [0.002] * 3)


def trial(seed: int, n_poses: int, n_fresh: int) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    R = suggest_poses(n_poses, rng).R_world_sensor
    meas = tool_wrench(TOOL, R) + TOOL.bias + rng.normal(size=(n_poses, 6)) * NOISE
    ident = identify_payload(meas, R)
    fresh = Rotation.random(n_fresh, random_state=rng).as_matrix()
    raw = tool_wrench(TOOL, fresh) + TOOL.bias + rng.normal(size=(n_fresh, 6)) * NOISE
    comp = compensate(raw, ident.payload, fresh)
    tared = raw - raw[0]  # re-zero once at the first fresh orientation, tool mounted
    rms = lambda x: float(np.sqrt(np.mean(np.sum(x[:, :3] ** 2, axis=1))))  # noqa: E731
    return {
        "mass_err_g": 1e3 * abs(ident.payload.mass - TOOL.mass),
        "mass_std_g": 1e3 * ident.mass_std,
        "com_err_mm": 1e3 * float(np.linalg.norm(ident.payload.com_in_sensor - TOOL.com_in_sensor)),
        "comp_force_rms": rms(comp),
        "comp_torque_rms": float(np.sqrt(np.mean(np.sum(comp[:, 3:] ** 2, axis=1)))),
        "raw_force_rms": rms(raw),
        "tared_force_rms": rms(tared[1:]),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="10 trials instead of 200")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    n_trials = 10 if args.quick else 200
    t0 = time.perf_counter()
    rows = [trial(args.seed * 100_000 + k, 24, 200) for k in range(n_trials)]
    res = {k: np.array([r[k] for r in rows]) for k in rows[0]}
    removed = 100.0 * (1.0 - res["comp_force_rms"] / res["raw_force_rms"])
    removed_tare = 100.0 * (1.0 - res["tared_force_rms"] / res["raw_force_rms"])
    out: dict[str, Any] = {
        "trials": n_trials,
        "poses": 24,
        "mass_err_g": {
            "median": float(np.median(res["mass_err_g"])),
            "p95": float(np.percentile(res["mass_err_g"], 95)),
            "reported_std": float(np.mean(res["mass_std_g"])),
        },
        "com_err_mm": {
            "median": float(np.median(res["com_err_mm"])),
            "p95": float(np.percentile(res["com_err_mm"], 95)),
        },
        "comp_force_rms_N": {
            "median": float(np.median(res["comp_force_rms"])),
            "p95": float(np.percentile(res["comp_force_rms"], 95)),
        },
        "comp_torque_rms_Nm": float(np.median(res["comp_torque_rms"])),
        "removed_pct": float(np.median(removed)),
        "baseline_raw_force_rms_N": float(np.median(res["raw_force_rms"])),
        "baseline_tare_removed_pct": float(np.median(removed_tare)),
        "seconds": time.perf_counter() - t0,
    }
    out["pass"] = {
        "mass": out["mass_err_g"]["p95"] <= 2.0,
        "com": out["com_err_mm"]["p95"] <= 1.0,
        "compensated": out["comp_force_rms_N"]["p95"] <= 0.1,
        "removed": out["removed_pct"] > 95.0,
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print(
        f"Payload identification: {n_trials} trials, 24 suggested orientations, noise 0.05 N / "
        "0.002 N·m, 1.2 kg tool\n"
    )
    print(f"  {'figure':<38}{'median':>10}{'95th pct':>10}{'target':>10}")
    m, c, f = out["mass_err_g"], out["com_err_mm"], out["comp_force_rms_N"]
    print(
        f"  {'mass error [g]':<38}{m['median']:>10.3f}{m['p95']:>10.3f}{'≤ 2':>10}  "
        f"{ok[out['pass']['mass']]}   (reported std {m['reported_std']:.3f} g)"
    )
    print(
        f"  {'centre-of-mass error [mm]':<38}{c['median']:>10.4f}{c['p95']:>10.4f}{'≤ 1':>10}  "
        f"{ok[out['pass']['com']]}"
    )
    print(
        f"  {'compensated non-contact force [N RMS]':<38}{f['median']:>10.4f}{f['p95']:>10.4f}"
        f"{'≤ 0.1':>10}  {ok[out['pass']['compensated']]}"
    )
    print(f"  {'compensated torque [N·m RMS]':<38}{out['comp_torque_rms_Nm']:>10.5f}")
    print("\n  share of non-contact force error removed (fresh orientations):")
    print(
        f"    baseline, raw readings:           0 %   ({out['baseline_raw_force_rms_N']:.2f} N RMS)"
    )
    print(f"    baseline, re-zero at one pose: {out['baseline_tare_removed_pct']:6.1f} %")
    print(
        f"    identified payload + bias:     {out['removed_pct']:6.1f} %   (anchor > 95 %)  "
        f"{ok[out['pass']['removed']]}"
    )
    print(f"\n({out['seconds']:.2f} s)")
    return out


if __name__ == "__main__":
    main()

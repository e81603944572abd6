"""Benchmark: held-out accuracy of the F/T calibration against the noise-limited floor.

For each sensor model (cross-beam, Stewart, 3-axis) a calibration is fitted from m simulated
rig loads (gauge noise 1 µε, 16-bit ADC, fixed gauge offsets of 20 µε rms, the defaults of
:func:`~forcesense.ftsensor.loadset.simulate_loadset`) and evaluated on held-out loads of the
same sensor. The baseline, measured in the same run, is the noise-limited floor: the error the
TRUE calibration K = pinv(C) gives on the SAME noisy held-out signals with the true offsets
removed, ``W_floor = K_true·(u − offsets)·1e-6`` (signals in µε, K_true per unit strain). No
calibration can beat it on average; a least-squares fit with p coefficients per gauge from m
loads should approach it as about sqrt(1 + p/m).

Figures, per axis, averaged over seeded repetitions (fresh loads and noise, same sensor):

* ratio = calibrated RMSE / floor RMSE (mean over repetitions), target ≤ 1.10;
* the floor in % of full scale (rated load per axis), target ≤ 0.1 % FS. Commercial anchor:
  the ATI Mini40 specifies 1.25–1.5 % FS measurement uncertainty.

Usage::

    python benchmarks/bench_calibration_accuracy.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.ftsensor import (
    CrossBeamSensor,
    ForceSensor3,
    StewartSensor,
    evaluate,
    fit_calibration,
    random_loads,
    simulate_loadset,
)

RATIO_TARGET = 1.10
FLOOR_PCT_FS_TARGET = 0.1
OFFSET_RMS = 20e-6  # gauge zero offsets [strain]
ANCHOR = "ATI Mini40: 1.25-1.5 % FS"

SENSORS = {
    "cross-beam": CrossBeamSensor.default,
    "stewart": StewartSensor.default,
    "force3": ForceSensor3.default,
}


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes (a few seconds)")
    p.add_argument("--seed", type=int, default=0, help="base random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of tables")
    return p.parse_args(argv)


def run_case(
    sensor: Any, offsets: np.ndarray, n_loads: int, n_test: int, reps: int, seed: list[int]
) -> dict[str, Any]:
    """Fit and evaluate ``reps`` calibrations of one sensor from ``n_loads`` loads."""
    k_true = sensor.ideal_calibration()
    fs = sensor.rated_load()
    ratios, rmse_sq, floor_sq = [], [], []
    for rep in range(reps):
        rng = np.random.default_rng([*seed, n_loads, rep])
        w_cal = random_loads(sensor, n_loads, rng)
        cal = simulate_loadset(sensor, w_cal, rng, gauge_offsets=offsets)
        fit = fit_calibration(cal.signals, cal.wrenches, groups=cal.groups, full_scale=fs)
        w_test = random_loads(sensor, n_test, rng)
        test = simulate_loadset(sensor, w_test, rng, gauge_offsets=offsets)
        rmse = evaluate(fit.calibration, test.signals, w_test).rmse
        w_floor = (test.signals - offsets * 1e6) @ k_true.T * 1e-6
        floor = np.sqrt(np.mean((w_floor - w_test) ** 2, axis=0))
        ratios.append(rmse / floor)
        rmse_sq.append(rmse**2)
        floor_sq.append(floor**2)
    ratio = np.mean(ratios, axis=0)
    ratio_sd = np.std(ratios, axis=0, ddof=1) / np.sqrt(reps) if reps > 1 else np.zeros_like(ratio)
    rmse_all = np.sqrt(np.mean(rmse_sq, axis=0))
    floor_all = np.sqrt(np.mean(floor_sq, axis=0))
    floor_pct = 100.0 * floor_all / fs
    axes = {}
    for i, name in enumerate(sensor.axis_names):
        axes[name] = {
            "full_scale": float(fs[i]),
            "rmse": float(rmse_all[i]),
            "floor": float(floor_all[i]),
            "ratio": float(ratio[i]),
            "ratio_sem": float(ratio_sd[i]),
            "floor_pct_fs": float(floor_pct[i]),
            "rmse_pct_fs": float(100.0 * rmse_all[i] / fs[i]),
            "ratio_pass": bool(ratio[i] <= RATIO_TARGET),
            "floor_pass": bool(floor_pct[i] <= FLOOR_PCT_FS_TARGET),
        }
    return {
        "n_loads": n_loads,
        "n_test": n_test,
        "reps": reps,
        "n_gauges": sensor.n_gauges,
        "expected_ratio": float(np.sqrt(1.0 + (sensor.n_axes + 1) / n_loads)),
        "axes": axes,
    }


def table(name: str, case: dict[str, Any]) -> str:
    head = (
        f"{name}: {case['n_gauges']} gauges, {case['n_loads']} calibration loads, "
        f"{case['n_test']} held-out loads, {case['reps']} repetitions "
        f"(least-squares expectation sqrt(1+p/m) = {case['expected_ratio']:.3f})"
    )
    lines = [
        head,
        f"  {'axis':<4}{'FS':>9}{'RMSE':>11}{'floor':>11}{'ratio':>8}{'±sem':>7}{'target':>8}"
        f"{'':>6}{'floor %FS':>11}{'target':>8}{'':>6}",
    ]
    for ax, r in case["axes"].items():
        lines.append(
            f"  {ax:<4}{r['full_scale']:>9.4g}{r['rmse']:>11.4g}{r['floor']:>11.4g}"
            f"{r['ratio']:>8.3f}{r['ratio_sem']:>7.3f}{'≤' + format(RATIO_TARGET, '.2f'):>8}"
            f"{'PASS' if r['ratio_pass'] else 'FAIL':>6}{r['floor_pct_fs']:>11.4f}"
            f"{'≤' + format(FLOOR_PCT_FS_TARGET, '.2f'):>8}"
            f"{'PASS' if r['floor_pass'] else 'FAIL':>6}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    t0 = time.perf_counter()
    sizes = (60,) if args.quick else (60, 120)
    n_test = 300 if args.quick else 2000
    reps = 3 if args.quick else 20
    results = []
    for s_idx, (name, make) in enumerate(SENSORS.items()):
        sensor = make()
        offsets = np.random.default_rng([args.seed, s_idx]).normal(size=sensor.n_gauges)
        offsets *= OFFSET_RMS
        for m in sizes:
            case = run_case(sensor, offsets, m, n_test, reps, [args.seed, s_idx])
            results.append({"sensor": name, **case})
    elapsed = time.perf_counter() - t0
    out = {
        "benchmark": "calibration_accuracy",
        "quick": args.quick,
        "seed": args.seed,
        "ratio_target": RATIO_TARGET,
        "floor_pct_fs_target": FLOOR_PCT_FS_TARGET,
        "commercial_anchor": ANCHOR,
        "results": results,
        "all_pass": all(
            r["ratio_pass"] and r["floor_pass"] for c in results for r in c["axes"].values()
        ),
        "elapsed_s": elapsed,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            "Calibration accuracy on held-out loads vs the noise-limited floor (true K on the "
            "same noisy signals)\nnoise 1 µε, 16-bit ADC, gauge offsets 20 µε rms; "
            f"ratio = mean over repetitions of RMSE/floor; anchor {ANCHOR}\n"
        )
        for case in results:
            print(table(case["sensor"], case))
            print()
        print(f"all targets met: {out['all_pass']}    ({elapsed:.2f} s)")
    return out


if __name__ == "__main__":
    main()

"""Benchmark: are the reported calibration uncertainties right? (Monte Carlo check).

The cross-beam sensor is calibrated many times from the SAME rig loads (and the same gauge
offsets) with fresh gauge noise each time. The spread across repetitions is the empirical
uncertainty, the baseline measured in the same run; the calibration reports its own (GUM,
first order, k = 1). Two figures, per axis, as the ratio reported / empirical:

(a) the wrench predicted at fixed test signals (the noise-free signals of a few test loads):
    the reported ``std_calibration`` (RMS over repetitions) vs the standard deviation of the
    predictions across repetitions, pooled (RMS) over the test loads;
(b) the K matrix: the reported ``K_std`` (mean over repetitions) vs the standard deviation of
    each element of ``K`` across repetitions; median ratio over the elements of each row (axis)
    and over all elements.

Target: every ratio within 20 % (0.8–1.2). With R repetitions a standard deviation is estimated
to about 1/sqrt(2(R − 1)) relative (5 % for R = 200, 13 % for the quick R = 30).

Usage::

    python benchmarks/bench_uncertainty.py [--quick] [--seed N] [--json] [--loads M]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.ftsensor import CrossBeamSensor, fit_calibration, random_loads, simulate_loadset

LOW, HIGH = 0.8, 1.2
OFFSET_RMS = 20e-6  # gauge zero offsets [strain]
N_TEST_LOADS = 5


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="30 repetitions instead of 200")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of tables")
    p.add_argument("--loads", type=int, default=60, help="calibration loads (default 60)")
    p.add_argument("--reps", type=int, default=None, help="repetitions (default 200, quick 30)")
    return p.parse_args(argv)


def _within(r: float) -> bool:
    return bool(LOW <= r <= HIGH)


def run(n_loads: int, reps: int, seed: int) -> dict[str, Any]:
    sensor = CrossBeamSensor.default()
    fs = sensor.rated_load()
    setup = np.random.default_rng([seed, 0])
    offsets = setup.normal(size=sensor.n_gauges) * OFFSET_RMS
    w_cal = random_loads(sensor, n_loads, setup)
    w_test = random_loads(sensor, N_TEST_LOADS, setup)
    u_test = (sensor.strains(w_test) + offsets) * 1e6  # noise-free test signals [µε]

    preds, std_cal, ks, k_std = [], [], [], []
    for rep in range(reps):
        rng = np.random.default_rng([seed, 1, rep])
        ls = simulate_loadset(sensor, w_cal, rng, gauge_offsets=offsets)
        cal = fit_calibration(ls.signals, ls.wrenches, groups=ls.groups, full_scale=fs).calibration
        pred = cal.predict_with_uncertainty(u_test)
        preds.append(pred.wrench)
        std_cal.append(pred.std_calibration)
        ks.append(cal.K)
        k_std.append(cal.K_std)
    preds_a, std_cal_a = np.array(preds), np.array(std_cal)  # (R, T, a)
    ks_a, k_std_a = np.array(ks), np.array(k_std)  # (R, a, n)

    # (a) prediction at fixed signals, pooled over the test loads (RMS).
    emp_w = np.sqrt(np.mean(np.var(preds_a, axis=0, ddof=1), axis=0))  # (a,)
    rep_w = np.sqrt(np.mean(std_cal_a**2, axis=(0, 1)))  # (a,)
    ratio_w = rep_w / emp_w
    # (b) K elements.
    emp_k = np.std(ks_a, axis=0, ddof=1)  # (a, n)
    rep_k = np.mean(k_std_a, axis=0)
    ratio_k = rep_k / emp_k
    median_row = np.median(ratio_k, axis=1)
    median_all = float(np.median(ratio_k))
    q10, q90 = (float(v) for v in np.quantile(ratio_k, [0.1, 0.9]))

    axes = {}
    for i, name in enumerate(sensor.axis_names):
        axes[name] = {
            "wrench_std_reported": float(rep_w[i]),
            "wrench_std_empirical": float(emp_w[i]),
            "wrench_ratio": float(ratio_w[i]),
            "wrench_pass": _within(ratio_w[i]),
            "K_std_median_ratio": float(median_row[i]),
            "K_pass": _within(median_row[i]),
        }
    return {
        "sensor": "cross-beam",
        "n_loads": n_loads,
        "n_test_loads": N_TEST_LOADS,
        "reps": reps,
        "relative_precision": float(1.0 / np.sqrt(2.0 * (reps - 1))),
        "axes": axes,
        "K_std_median_ratio": median_all,
        "K_std_ratio_q10": q10,
        "K_std_ratio_q90": q90,
        "K_pass": _within(median_all),
    }


def table(res: dict[str, Any]) -> str:
    ok = {True: "PASS", False: "FAIL"}
    lines = [
        f"{res['sensor']}: {res['n_loads']} fixed calibration loads, {res['reps']} repetitions "
        f"with fresh noise, {res['n_test_loads']} fixed test signals "
        f"(ratio precision ≈ ±{100 * res['relative_precision']:.0f} %)",
        "",
        "(a) predicted wrench at fixed signals: reported std_calibration vs empirical std",
        f"  {'axis':<4}{'reported':>12}{'empirical':>12}{'ratio':>8}{'target':>11}{'':>6}",
    ]
    for ax, r in res["axes"].items():
        lines.append(
            f"  {ax:<4}{r['wrench_std_reported']:>12.4g}{r['wrench_std_empirical']:>12.4g}"
            f"{r['wrench_ratio']:>8.3f}{f'{LOW}-{HIGH}':>11}{ok[r['wrench_pass']]:>6}"
        )
    lines += [
        "",
        "(b) K elements: mean reported K_std vs empirical std of K (median ratio per row)",
        f"  {'axis':<4}{'median ratio':>14}{'target':>11}{'':>6}",
    ]
    for ax, r in res["axes"].items():
        lines.append(
            f"  {ax:<4}{r['K_std_median_ratio']:>14.3f}{f'{LOW}-{HIGH}':>11}{ok[r['K_pass']]:>6}"
        )
    lines.append(
        f"  {'all':<4}{res['K_std_median_ratio']:>14.3f}{f'{LOW}-{HIGH}':>11}"
        f"{ok[res['K_pass']]:>6}   (10-90 % of elements: "
        f"{res['K_std_ratio_q10']:.3f}-{res['K_std_ratio_q90']:.3f})"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    reps = args.reps if args.reps is not None else (30 if args.quick else 200)
    t0 = time.perf_counter()
    res = run(args.loads, reps, args.seed)
    elapsed = time.perf_counter() - t0
    all_pass = res["K_pass"] and all(r["wrench_pass"] and r["K_pass"] for r in res["axes"].values())
    out = {
        "benchmark": "uncertainty",
        "quick": args.quick,
        "seed": args.seed,
        "target": [LOW, HIGH],
        **res,
        "all_pass": all_pass,
        "elapsed_s": elapsed,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print("Reported vs Monte Carlo uncertainty of the calibration (GUM, k = 1)\n")
        print(table(res))
        print(f"\nall targets met: {all_pass}    ({elapsed:.2f} s)")
    return out


if __name__ == "__main__":
    main()

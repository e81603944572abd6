"""Benchmark: wall time of :func:`fit_calibration` on a large load set.

Synthetic data: a random 8×6 compliance C (8 gauges, 6 axes, scaled to 1000 µε at full scale),
N random loads, gauge offsets and 1 µε gauge noise, signals in µε. The figure is the best of k
wall times (``time.perf_counter``) of a linear ``fit_calibration`` (validation, weighted least
squares, coefficient covariance, observability check and the report on the training loads).
The baseline, measured in the same run on the same data, is the least work any calibration
must do: one plain ``np.linalg.lstsq`` of W on [1, u].

Target: < 0.1 s for N = 100,000 (best of 5). Quick mode times N = 20,000 (best of 3) against
the target scaled linearly in N.

Usage::

    python benchmarks/bench_fit_speed.py [--quick] [--seed N] [--json] [--samples N]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from forcesense.ftsensor import fit_calibration

TARGET_S_PER_100K = 0.1
N_GAUGES, N_AXES = 8, 6
SCALE = np.array([200.0, 200.0, 400.0, 10.0, 10.0, 10.0])  # full scale [N, N·m]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="20,000 samples, best of 3")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of a table")
    p.add_argument("--samples", type=int, default=None, help="samples (default 100,000)")
    p.add_argument("--repeat", type=int, default=None, help="timed runs (default 5, quick 3)")
    return p.parse_args(argv)


def make_data(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Return signals (n, 8) [µε] and wrenches (n, 6) [N, N·m]."""
    rng = np.random.default_rng(seed)
    c = rng.normal(size=(N_GAUGES, N_AXES)) * (1000.0 / np.sqrt(N_AXES) / SCALE)  # µε per unit
    offsets = rng.normal(size=N_GAUGES) * 20.0
    w = rng.uniform(-1.0, 1.0, (n, N_AXES)) * SCALE
    u = w @ c.T + offsets + rng.normal(size=(n, N_GAUGES))
    return u, w


def best_time(fn: Callable[[], Any], repeat: int) -> tuple[float, list[float]]:
    fn()  # warm-up (imports, allocator, BLAS threads)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), times


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    n = args.samples if args.samples is not None else (20_000 if args.quick else 100_000)
    repeat = args.repeat if args.repeat is not None else (3 if args.quick else 5)
    u, w = make_data(n, args.seed)
    design = np.column_stack([np.ones(n), u])

    def fit() -> Any:
        return fit_calibration(u, w)

    def baseline() -> Any:
        return np.linalg.lstsq(design, w, rcond=None)

    t_fit, fit_times = best_time(fit, repeat)
    t_base, base_times = best_time(baseline, repeat)
    target = TARGET_S_PER_100K * n / 100_000
    rmse = fit().report.rmse
    out = {
        "benchmark": "fit_speed",
        "quick": args.quick,
        "seed": args.seed,
        "samples": n,
        "gauges": N_GAUGES,
        "axes": N_AXES,
        "repeat": repeat,
        "fit_best_s": t_fit,
        "fit_times_s": fit_times,
        "lstsq_best_s": t_base,
        "lstsq_times_s": base_times,
        "ratio_fit_to_lstsq": t_fit / t_base,
        "target_s": target,
        "pass": bool(t_fit < target),
        "train_rmse": [float(v) for v in rmse],
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        scaled = "" if n == 100_000 else f", scaled linearly to {n:,} samples"
        print(
            f"fit_calibration speed: {n:,} samples, {N_GAUGES} gauges, {N_AXES} axes, "
            f"best of {repeat}\n"
        )
        print(f"  {'':<34}{'best [s]':>10}{'ratio':>8}{'target [s]':>12}{'':>6}")
        print(
            f"  {'fit_calibration (linear)':<34}{t_fit:>10.4f}{t_fit / t_base:>8.2f}"
            f"{'<' + format(target, '.3g'):>12}{'PASS' if out['pass'] else 'FAIL':>6}"
        )
        print(f"  {'baseline: lstsq of W on [1, u]':<34}{t_base:>10.4f}{1.0:>8.2f}")
        print(f"\n  target: < {TARGET_S_PER_100K} s for 100,000 samples{scaled}")
        print(f"  training RMSE per axis (sanity): {np.array2string(rmse, precision=3)}")
    return out


if __name__ == "__main__":
    main()

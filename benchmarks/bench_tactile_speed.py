"""Benchmark: tactile array processing speed, one frame per call on one core.

:meth:`~forcesense.tactile.array.ArrayProcessor.process` on 16×16 (2 mm pitch) and 32×32
(1 mm pitch) frames of the same 32 mm pad, each frame holding 1–3 Hertzian contacts
(``p0·sqrt(1 − r²/a²)``, a = 2–4 mm, p0 = 20–100 kPa, random centres, Gaussian read noise
of 50 Pa rms; threshold 500 Pa): total force, centre of pressure, segmentation (8-connected),
per-contact force, centroid, area, peak and wrench, and the wrench on the link. Median and
99th percentile of 20,000 calls (quick: 500) after a warm-up, cycling through 64 frames; the
same with a shear frame (three-axis taxels) beside it.

Baseline, timed in the same run on the same frames: a straightforward implementation, per
frame ``scipy.ndimage.label`` then, per contact in a Python loop, a boolean mask, its sums,
``scipy.ndimage.center_of_mass`` and the wrench ``Σ r × f`` of its taxels. The two agree on
force and centre of pressure (reported).

Targets (issue 9): ≤ 50 µs per 16×16 frame, ≤ 200 µs per 32×32 frame (median).

Usage::

    python benchmarks/bench_tactile_speed.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy import ndimage

from forcesense.tactile.array import ArrayProcessor, TaxelArray

PAD = 0.032  # [m] side of the pad
THRESHOLD = 500.0  # [Pa]
SIZES = {16: 50.0, 32: 200.0}  # rows = cols -> target median [µs]
N_FRAMES = 64


def hertz_frames(array: TaxelArray, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """``n`` (rows, cols) pressure frames [Pa], each with 1–3 Hertzian contacts plus noise."""
    if array.shape is None:
        raise ValueError("hertz_frames needs a grid")
    xy = array.positions[:, :2]
    gap = 2.0 * float(array.pitch or 0.0)
    frames = []
    for _ in range(n):
        p = rng.normal(0.0, 50.0, array.n)
        placed: list[tuple[np.ndarray, float]] = []
        for _ in range(int(rng.integers(1, 4))):
            for _ in range(100):  # separate contacts: centres at least a1 + a2 + 2 pitches apart
                a = rng.uniform(0.002, 0.004)
                centre = rng.uniform(-PAD / 2 + a, PAD / 2 - a, 2)
                if all(np.hypot(*(centre - c)) > a + b + gap for c, b in placed):
                    break
            placed.append((centre, a))
            r2 = np.sum((xy - centre) ** 2, axis=1)
            p += rng.uniform(2e4, 1e5) * np.sqrt(np.clip(1.0 - r2 / a**2, 0.0, None))
        frames.append(p.reshape(array.shape))
    return frames


def baseline(array: TaxelArray, pressure: np.ndarray) -> dict[str, Any]:
    """A straightforward per-frame implementation: label, then a Python loop over contacts."""
    pos, area = array.positions, array.areas[0]
    labels, k = ndimage.label(pressure > THRESHOLD, structure=np.ones((3, 3)))
    contacts = []
    wrench = np.zeros(6)
    for j in range(1, k + 1):
        mask = labels == j
        p = pressure[mask]
        force = float(p.sum() * area)
        row, col = ndimage.center_of_mass(pressure, labels, j)
        r = pos[mask.ravel()]
        f = -(p * area)[:, None] * array.normals[mask.ravel()]
        w = np.concatenate([f.sum(axis=0), np.cross(r, f).sum(axis=0)])
        wrench += w
        centroid = (p[:, None] * r).sum(axis=0) / p.sum()
        contacts.append(
            {"force": force, "centroid": centroid, "grid": (row, col), "peak": float(p.max()),
             "area": float(mask.sum() * area), "wrench": w}
        )  # fmt: skip
    total = sum(c["force"] for c in contacts)
    cop = sum(c["force"] * c["centroid"] for c in contacts) / total if contacts else np.nan
    return {"total_force": total, "cop": cop, "contacts": contacts, "wrench": wrench}


def timed(fn: Callable[[int], Any], n: int, n_frames: int) -> dict[str, float]:
    """Median and p99 [µs] of ``n`` single calls ``fn(i)`` after 200 warm-up calls."""
    for i in range(200):
        fn(i % n_frames)
    ts = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        j = i % n_frames
        t0 = clock()
        fn(j)
        ts[i] = clock() - t0
    return {"median_us": 1e6 * float(np.median(ts)), "p99_us": 1e6 * float(np.percentile(ts, 99))}


def run_size(size: int, target_us: float, calls: int, rng: np.random.Generator) -> dict[str, Any]:
    array = TaxelArray.grid(size, size, PAD / size)
    proc = ArrayProcessor(array, threshold=THRESHOLD, connectivity=8)
    frames = hertz_frames(array, rng, N_FRAMES)
    shears = [rng.normal(0.0, 2e3, (size, size, 2)) for _ in range(N_FRAMES)]
    ours = timed(lambda j: proc.process(frames[j]), calls, N_FRAMES)
    with_shear = timed(lambda j: proc.process(frames[j], shear=shears[j]), calls, N_FRAMES)
    base = timed(lambda j: baseline(array, frames[j]), calls, N_FRAMES)
    cop_err, force_err, wrench_err, n_contacts = 0.0, 0.0, 0.0, []
    for p in frames:
        r, b = proc.process(p), baseline(array, p)
        n_contacts.append(r.n_contacts)
        if r.n_contacts != len(b["contacts"]):
            raise RuntimeError("processor and baseline disagree on the number of contacts")
        cop_err = max(cop_err, float(np.max(np.abs(r.cop - b["cop"]))))
        force_err = max(force_err, abs(r.total_force - b["total_force"]) / b["total_force"])
        wrench_err = max(wrench_err, float(np.max(np.abs(r.wrench_in_link - b["wrench"]))))
    return {
        "taxels": array.n,
        "pitch_mm": 1e3 * PAD / size,
        "median_us": ours["median_us"],
        "p99_us": ours["p99_us"],
        "shear_median_us": with_shear["median_us"],
        "shear_p99_us": with_shear["p99_us"],
        "baseline_median_us": base["median_us"],
        "baseline_p99_us": base["p99_us"],
        "speedup": base["median_us"] / ours["median_us"],
        "target_us": target_us,
        "pass": ours["median_us"] <= target_us,
        "mean_contacts": float(np.mean(n_contacts)),
        "max_contacts": int(np.max(n_contacts)),
        "agreement": {
            "cop_max_abs_m": cop_err,
            "force_max_rel": force_err,
            "wrench_max_abs": wrench_err,
        },
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="500 calls per figure")
    p.add_argument("--json", action="store_true")
    p.add_argument("--seed", type=int, default=0, help="seed of the frames")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    calls = 500 if args.quick else 20_000
    frames = {f"{s}x{s}": run_size(s, target, calls, rng) for s, target in SIZES.items()}
    out: dict[str, Any] = {
        "benchmark": "tactile_speed",
        "quick": bool(args.quick),
        "seed": args.seed,
        "calls": calls,
        "threshold_pa": THRESHOLD,
        "frames": frames,
        "pass": all(f["pass"] for f in frames.values()),
        "seconds": time.perf_counter() - t_start,
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print("Tactile array processing: one frame per call, one core, 1–3 Hertzian contacts")
    print(f"  {'frame':<8}{'median µs':>11}{'p99 µs':>9}{'+shear µs':>11}"
          f"{'baseline µs':>13}{'p99':>9}{'speed-up':>10}{'target':>9}")  # fmt: skip
    for name, f in frames.items():
        print(f"  {name:<8}{f['median_us']:>11.1f}{f['p99_us']:>9.1f}{f['shear_median_us']:>11.1f}"
              f"{f['baseline_median_us']:>13.1f}{f['baseline_p99_us']:>9.1f}"
              f"{f['speedup']:>9.1f}×{f['target_us']:>6.0f} µs {ok[f['pass']]}")  # fmt: skip
    for name, f in frames.items():
        a = f["agreement"]
        print(f"  {name}: {f['mean_contacts']:.2f} contacts per frame on average; vs baseline "
              f"CoP {a['cop_max_abs_m']:.1e} m, force {a['force_max_rel']:.1e} (relative), "
              f"wrench {a['wrench_max_abs']:.1e}")  # fmt: skip
    print(f"\noverall: {ok[out['pass']]} ({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

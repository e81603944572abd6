"""Benchmark: centre of pressure and slip detection on the simulated MuJoCo taxel pad.

Data (:func:`forcesense.tactile.sim.simulate_slip`): a 16 × 16 pad of 2 mm taxels (a bed of
compliant springs in MuJoCo) under a sphere pressed with 1–4 N (radius 8–15 mm, starting up
to 4 mm off the pad's centre), then pulled sideways in a random direction with a force
growing at 2–8 N/s from 0.1–0.2 s; friction μ 0.3–0.9. Half the trials slip (the pull grows
past μ·N); in the other half the pull stops at 20–80 % of μ·N (a stable grasp: no slip).
Frames at 1 kHz with 100 Pa of white noise on pressure and shear (0.3 % of the peak pressure
of a 2 N press), processed by :class:`~forcesense.tactile.array.ArrayProcessor` (threshold
5σ = 500 Pa). ``--trials`` (default 60), ``--noise``.

Scored against the simulation's truth:

* centre of pressure: |CoP − the pad point under the sphere's centre| over every frame with a
  settled contact (after the 50 ms press ramp), in units of the pitch; baseline: the centre
  of the most loaded taxel;
* slip: :class:`~forcesense.tactile.slip.SlipDetector` (default settings, μ unknown). A slip
  trial is right when the first detection falls between 2 ms before and 20 ms after the true
  onset (the object's relative speed above 1 mm/s), a stable trial when nothing is detected;
  the accuracy is the share of right trials; latency = first detection − true onset; also the
  share of frames classified right. Baseline: slip when the CoP has moved more than 0.25
  pitch from where it was when the press settled;
* friction: μ from the detected onset (:func:`~forcesense.tactile.slip.estimate_friction`)
  against the scene's;
* incipient slip, with μ given to the detector: the share of slip trials warned before the
  true onset and the lead time, the share of stable trials warned at all (their pull stays
  at 20–80 % of μ·N; the warning fires at 85 %).

Targets (issue 9): CoP within a tenth of the pitch; slip accuracy ≥ 96 %, latency ≤ 20 ms
(anchors: 95.6 % and 96.8 % for PapillArray, 95.6 % for GelSight Mini; onset detected after
20.4 ± 6 ms).

Usage::

    python benchmarks/bench_tactile_sim.py [--quick] [--seed N] [--trials N] [--noise PA] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.tactile.array import ArrayProcessor, TaxelArray
from forcesense.tactile.sim import SlipScenario, simulate_slip
from forcesense.tactile.slip import SlipConfig, SlipDetector, estimate_friction

PITCH = 0.002
SETTLED = 0.08  # [s] after the 50 ms press ramp


def scenarios(n: int, seed: int, noise: float) -> list[SlipScenario]:
    """``n`` random trials, alternately slipping and stable."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        slips = i % 2 == 0
        N, mu, rate = rng.uniform(1.0, 4.0), rng.uniform(0.3, 0.9), rng.uniform(2.0, 8.0)
        start = rng.uniform(0.1, 0.2)
        out.append(SlipScenario(
            normal_force=N, friction=mu, tangential_rate=rate,
            tangential_limit=None if slips else rng.uniform(0.2, 0.8) * mu * N,
            direction=rng.uniform(-np.pi, np.pi), start_xy=tuple(rng.uniform(-0.004, 0.004, 2)),
            ramp_start=start, duration=start + mu * N / rate + 0.15 if slips else 0.6,
            object_size=(rng.uniform(0.008, 0.015),), pressure_noise=noise,
            seed=seed * 1000 + i,
        ))  # fmt: skip
    return out


def baseline_slip(results: list[Any], t: np.ndarray) -> np.ndarray:
    """Slip where the CoP moved > 0.25 pitch from its position when the press settled."""
    out = np.zeros(len(results), bool)
    ref = None
    for k, r in enumerate(results):
        if t[k] < SETTLED or not np.all(np.isfinite(r.cop)):
            continue
        if ref is None:
            ref = r.cop
        out[k] = np.linalg.norm(r.cop[:2] - ref[:2]) > 0.25 * PITCH
    return out


def score(detected: np.ndarray, t: np.ndarray, onset: float | None) -> tuple[bool, float | None]:
    """(trial right, latency [s] or None)."""
    if not detected.any():
        return onset is None, None
    first = float(t[np.argmax(detected)])
    if onset is None:
        return False, None
    lat = first - onset
    return -0.002 <= lat <= 0.020, lat


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="6 trials")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--trials", type=int, default=60)
    p.add_argument("--noise", type=float, default=100.0, help="pressure noise [Pa]")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    n = 6 if args.quick else args.trials
    array = TaxelArray.grid(16, 16, PITCH)
    proc = ArrayProcessor(array, threshold=max(5.0 * args.noise, 100.0))
    cop_err, peak_err = [], []
    trials: dict[str, list[Any]] = {"detector": [], "baseline": []}
    latency: dict[str, list[float]] = {"detector": [], "baseline": []}
    frame_right: dict[str, list[float]] = {"detector": [], "baseline": []}
    mu_err = []
    lead, warned_stable = [], []
    t_sim = 0.0
    for sc in scenarios(n, args.seed, args.noise):
        ts = time.perf_counter()
        rec = simulate_slip(sc)
        t_sim += time.perf_counter() - ts
        results = [proc.process(rec.pressure[k], shear=rec.shear[k], t=float(rec.t[k]))
                   for k in range(len(rec))]  # fmt: skip
        for k, r in enumerate(results):
            truth = rec.contact_point[k]
            if rec.t[k] >= SETTLED and np.all(np.isfinite(truth)) and np.all(np.isfinite(r.cop)):
                cop_err.append(np.linalg.norm(r.cop[:2] - truth[:2]) / PITCH)
                peak = array.positions[int(np.argmax(r.pressure))]
                peak_err.append(np.linalg.norm(peak[:2] - truth[:2]) / PITCH)
        states = SlipDetector().run(results)
        detected = {"detector": np.array([s.slip for s in states]),
                    "baseline": baseline_slip(results, rec.t)}  # fmt: skip
        for key, d in detected.items():
            right, lat = score(d, rec.t, rec.slip_onset)
            trials[key].append(right)
            if lat is not None:
                latency[key].append(lat)
            frame_right[key].append(float(np.mean(d == rec.slip)))
        known = SlipDetector(SlipConfig(friction=sc.friction)).run(results)
        warn = [s.t for s in known if s.incipient]
        if rec.slip_onset is None:
            warned_stable.append(bool(warn))
        elif warn and warn[0] < rec.slip_onset:
            lead.append(rec.slip_onset - warn[0])
        if rec.slip_onset is not None and detected["detector"].any():
            onset = float(rec.t[np.argmax(detected["detector"])])
            mu_err.append(abs(estimate_friction(results, onset).mu / sc.friction - 1.0))
    ce, pe = np.array(cop_err), np.array(peak_err)

    def stats(x: list[float]) -> dict[str, float | None]:
        if not x:
            return {"median_ms": None, "p90_ms": None, "max_ms": None}
        a = 1e3 * np.array(x)
        return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
                "max_ms": float(a.max())}  # fmt: skip

    out: dict[str, Any] = {
        "benchmark": "tactile_sim", "quick": args.quick, "seed": args.seed, "trials": n,
        "noise_pa": args.noise, "frames_cop": len(ce),
        "cop_error_pitch": {"median": float(np.median(ce)), "p95": float(np.percentile(ce, 95)),
                            "max": float(ce.max()), "within_tenth": float(np.mean(ce <= 0.1))},
        "cop_error_pitch_baseline": {"median": float(np.median(pe)),
                                     "p95": float(np.percentile(pe, 95)), "max": float(pe.max())},
        "slip": {key: {"accuracy": float(np.mean(trials[key])),
                       "slip_trials_right": int(sum(trials[key][0::2])),
                       "stable_trials_right": int(sum(trials[key][1::2])),
                       "frame_accuracy": float(np.mean(frame_right[key])),
                       "latency": stats(latency[key])} for key in trials},
        "incipient_known_mu": {"slip_trials_warned": len(lead),
                               "lead_ms_median": float(1e3 * np.median(lead)) if lead else None,
                               "stable_trials_warned": int(sum(warned_stable))},
        "friction_relative_error": {"median": float(np.median(mu_err)) if mu_err else None,
                                    "max": float(np.max(mu_err)) if mu_err else None},
        "seconds": {"simulation": t_sim, "total": time.perf_counter() - t0},
    }  # fmt: skip
    lat = out["slip"]["detector"]["latency"]
    out["pass"] = {"cop_tenth_pitch": out["cop_error_pitch"]["p95"] <= 0.1,
                   "slip_accuracy_96": out["slip"]["detector"]["accuracy"] >= 0.96,
                   "latency_20ms": lat["max_ms"] is not None and lat["max_ms"] <= 20.0}  # fmt: skip
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print(f"Tactile pad in MuJoCo: 16 × 16 taxels, 2 mm pitch, {n} trials (half slip), noise "
          f"{args.noise:g} Pa, frames at 1 kHz")  # fmt: skip
    c, b = out["cop_error_pitch"], out["cop_error_pitch_baseline"]
    print(f"\n  centre of pressure vs the point under the sphere ({len(ce)} frames), in pitches:")
    print(f"    CoP            median {c['median']:.4f}  p95 {c['p95']:.4f}  max {c['max']:.4f}"
          f"   target p95 ≤ 0.1: {ok[out['pass']['cop_tenth_pitch']]} "
          f"({100 * c['within_tenth']:.3f} % of frames within 0.1)")  # fmt: skip
    print(f"    peak taxel     median {b['median']:.4f}  p95 {b['p95']:.4f}  max {b['max']:.4f}"
          "   (baseline)")  # fmt: skip
    print(
        "\n  slip (first detection within −2 … +20 ms of the true onset; none in a stable trial):"
    )
    for key, label in (("detector", "SlipDetector"), ("baseline", "CoP moved > ¼ pitch")):
        s = out["slip"][key]
        la = s["latency"]
        lat_txt = ("latency n/a" if la["median_ms"] is None else
                   f"latency median {la['median_ms']:.1f} ms, p90 {la['p90_ms']:.1f}, max "
                   f"{la['max_ms']:.1f}")  # fmt: skip
        print(f"    {label:<22} accuracy {100 * s['accuracy']:.1f} % (slip {s['slip_trials_right']}"
              f", stable {s['stable_trials_right']} of {n // 2 + n % 2}/{n // 2}), frames "
              f"{100 * s['frame_accuracy']:.1f} %, {lat_txt}")  # fmt: skip
    print(f"    targets: accuracy ≥ 96 %: {ok[out['pass']['slip_accuracy_96']]}; latency ≤ 20 ms: "
          f"{ok[out['pass']['latency_20ms']]}")  # fmt: skip
    f = out["friction_relative_error"]
    if f["median"] is not None:
        print(f"\n  μ from the detected onset: relative error median {100 * f['median']:.1f} %, "
              f"max {100 * f['max']:.1f} %")  # fmt: skip
    inc = out["incipient_known_mu"]
    lead_txt = (
        "" if inc["lead_ms_median"] is None else f", median lead {inc['lead_ms_median']:.0f} ms"
    )
    print(f"  incipient slip with μ known: warned before the onset in {inc['slip_trials_warned']}"
          f" of {n // 2 + n % 2} slip trials{lead_txt}; stable trials warned "
          f"{inc['stable_trials_warned']} of {n // 2}")  # fmt: skip
    s = out["seconds"]
    print(f"\n({s['total']:.1f} s, simulation {s['simulation']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

"""Benchmark: does a learned estimator know when its input is outside its training data?

Twin recordings of the Panda (:mod:`forcesense.learned.generate`, ±10 % masses, friction,
pushes on links 4–7) in two halves of the workspace: joint 1 (the base yaw) about
[0.6, 1.6] rad for training and in-distribution tests, about [−1.6, −0.6] rad for the
out-of-distribution (OOD) set. A hybrid MLP ensemble is trained on half of the first half's
recordings; the in-distribution test set is the first half's held-out recordings.

Flags compared (each is True where an input is called out of distribution):

* forcesense: :class:`~forcesense.learned.ood.InputDistribution` of the training features
  (Mahalanobis D² with floored principal variances, the threshold at 1.5 × the 0.999
  quantile of the training D²), the flag every :class:`LearnedEstimator` estimate carries;
* baseline: the ensemble's spread (the largest per-joint std), thresholded at 1.5 × its 0.999
  quantile on the training rows.

Targets (issue 8): the flag fires on ≥ 90 % of OOD samples and ≤ 5 % of in-distribution ones.

Usage::

    python benchmarks/bench_learned_ood.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.learned.dataset import make_training_set, split_by_recording
from forcesense.learned.estimator import LearnedEstimator
from forcesense.learned.features import FeatureSpec
from forcesense.learned.generate import GenerationConfig, generate
from forcesense.learned.hybrid import model_based_tau_ext
from forcesense.learned.models import MLPConfig
from forcesense.learned.train import TrainConfig
from forcesense.robot import load_robot

SIGNALS = ("current", "q", "dq", "ddq")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="few short recordings")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    n_in, n_out, duration = (6, 2, 2.0) if args.quick else (24, 8, 8.0)
    common = {"duration": duration, "max_amplitude": 0.6}
    inside = generate(GenerationConfig(joint1_range=(0.6, 1.6), **common), n_in,
                      seed=1000 * args.seed, workers=args.workers)  # fmt: skip
    outside = generate(GenerationConfig(joint1_range=(-1.6, -0.6), **common), n_out,
                       seed=1000 * args.seed + 500, workers=args.workers)  # fmt: skip
    robot = load_robot("panda")
    spec = FeatureSpec.for_recording(inside[0], SIGNALS)
    base_in, base_out = model_based_tau_ext(robot, inside), model_based_tau_ext(robot, outside)
    data = make_training_set(inside, spec, "tau_ext", base=base_in)
    tr, va, te = split_by_recording(data, (0.5, 0.17, 0.33), seed=args.seed)
    tcfg = TrainConfig(epochs=5 if args.quick else 80, patience=2 if args.quick else 10,
                       batch_size=512, seed=args.seed)  # fmt: skip
    est = LearnedEstimator.fit(tr, va, model=MLPConfig(hidden=(64, 64)), config=tcfg,
                               n_members=2 if args.quick else 5)  # fmt: skip
    ood_set = make_training_set(outside, spec, "tau_ext", base=base_out)
    spread = {}
    for key, part in (("train", tr), ("in", te), ("out", ood_set)):
        r = est.predict(part.X, part.base)
        spread[key] = (r.ood, r.std.max(axis=1))
    thr_std = 1.5 * float(np.quantile(spread["train"][1], 0.999))
    out: dict[str, Any] = {
        "recordings": {"train": sorted(set(tr.recording.tolist())),
                       "in_distribution_test": sorted(set(te.recording.tolist())),
                       "out_of_distribution": n_out},
        "samples": {"train": len(tr), "in": len(te), "out": len(ood_set)},
        "forcesense": {"in_flagged": float(spread["in"][0].mean()),
                       "out_flagged": float(spread["out"][0].mean())},
        "baseline_ensemble_std": {"in_flagged": float(np.mean(spread["in"][1] > thr_std)),
                                  "out_flagged": float(np.mean(spread["out"][1] > thr_std))},
    }  # fmt: skip
    f = out["forcesense"]
    out["pass"] = {"out_90": f["out_flagged"] >= 0.9, "in_5": f["in_flagged"] <= 0.05}
    out["seconds"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print("Out-of-distribution flag, Panda twin: trained with joint 1 in [0.6, 1.6] rad, "
          "shown [-1.6, -0.6] rad")  # fmt: skip
    print(f"samples: train {len(tr)}, in-distribution test {len(te)}, out of distribution "
          f"{len(ood_set)}\n")  # fmt: skip
    print(f"  {'flag':<36}{'in-distribution':>16}{'out of distribution':>21}")
    b = out["baseline_ensemble_std"]
    print(f"  {'forcesense (feature distribution)':<36}{100 * f['in_flagged']:>15.1f}%"
          f"{100 * f['out_flagged']:>20.1f}%")  # fmt: skip
    print(f"  {'baseline (ensemble spread)':<36}{100 * b['in_flagged']:>15.1f}%"
          f"{100 * b['out_flagged']:>20.1f}%")  # fmt: skip
    print(f"\n  targets: out ≥ 90 % {ok[out['pass']['out_90']]}, in ≤ 5 % "
          f"{ok[out['pass']['in_5']]}")  # fmt: skip
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

"""Benchmark: learned end-effector force on the Panda twin, pure and hybrid vs model-based.

Data (:func:`forcesense.learned.generate.generate`): the MuJoCo twin of the Panda with every
link's mass scaled by U(0.9, 1.1) and its centre of mass moved by up to 5 mm (a different
robot per recording), unmodelled joint friction (0.5 N·m Coulomb, 0.2 N·m·s/rad viscous),
sensor noise, random smooth motion (30 % of the speed limits) and random pushes of 3–30 N on
the hand (0.5–2 s each, 0.3 per second). Recordings are split by recording: 60 % train, 20 %
validation (early stopping), 20 % held-out test.

Estimators, each scored by the end-effector force it implies (τ → W at the hand by
least squares τ = J_handᵀ·W, :func:`forcesense.sensorless.contact.end_effector_wrench`)
against the true contact force, on the held-out recordings:

* model-based (the baseline): the momentum observer (K_O = 50 /s) from the motor currents
  through the nominal drive, with the nominal (mismatched, frictionless) model;
* pure: an MLP ensemble x = [i, q, q̇, q̈] → τ_ext (the seed course's W = NN(x));
* hybrid: the same network trained on τ_ext − model-based, added to the model-based estimate.

Targets (issue 8): hybrid force RMSE ≤ ½ of the model-based one; pure ≤ 1.0 N.

Usage::

    python benchmarks/bench_learned_accuracy.py [--quick] [--seed N] [--json]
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
HAND = "panda_hand"


def hand_forces(robot: Any, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(N, 3) force at the hand [N], world axes, from τ_ext rows by least squares."""
    out = np.empty((len(q), 3))
    for k in range(len(q)):
        J = robot.point_jacobian(q[k], HAND, np.zeros(3))  # (6, nv) [v; ω] of the hand origin
        w = np.linalg.lstsq(J.T, tau[k], rcond=None)[0]
        out[k] = w[:3]
    return out


def true_forces(rec: Any, k: np.ndarray) -> np.ndarray:
    """(len(k), 3) total true contact force on the hand [N], world axes."""
    f = np.zeros((len(rec), 3))
    for c in rec.contacts:
        f += np.where(np.asarray(c.active)[:, None], c.force_in_world, 0.0)
    return f[k]


def rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.square(e), axis=1))))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="6 recordings of 3 s, small training")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    n, duration = (6, 3.0) if args.quick else (40, 10.0)
    cfg = GenerationConfig(duration=duration, links=(HAND,))
    recs = generate(cfg, n, seed=1000 * args.seed, workers=args.workers)
    t_gen = time.perf_counter() - t0
    robot = load_robot("panda")
    base = model_based_tau_ext(robot, recs)
    spec = FeatureSpec.for_recording(recs[0], SIGNALS)
    tcfg = TrainConfig(epochs=8 if args.quick else 150, patience=3 if args.quick else 12,
                       batch_size=1024, seed=args.seed)  # fmt: skip
    model = MLPConfig(hidden=(128, 128))
    members = 2 if args.quick else 3
    fits: dict[str, Any] = {}
    t1 = time.perf_counter()
    for kind in ("pure", "hybrid"):
        data = make_training_set(recs, spec, "tau_ext", base=base if kind == "hybrid" else None)
        tr, va, te = split_by_recording(data, (0.6, 0.2, 0.2), seed=args.seed)
        est = LearnedEstimator.fit(tr, va, model=model, config=tcfg, n_members=members)
        fits[kind] = (est, te, len(tr))
    t_fit = time.perf_counter() - t1
    test_ids = sorted(set(fits["hybrid"][1].recording.tolist()))
    errs: dict[str, list[np.ndarray]] = {"model_based": [], "pure": [], "hybrid": []}
    tau_err: dict[str, list[np.ndarray]] = {k: [] for k in errs}
    ood = []
    for i in test_ids:
        rec = recs[i]
        k = spec.build(rec)[1]
        q = np.asarray(rec.q)[k]
        truth_tau = np.asarray(rec.tau_ext)[k]
        f_true = true_forces(rec, k)
        est_h = fits["hybrid"][0].estimate(rec, base=base[i])
        est_p = fits["pure"][0].estimate(rec)
        ood.append(est_p.ood)
        for key, tau in (("model_based", base[i][k]), ("pure", est_p.value),
                         ("hybrid", est_h.value)):  # fmt: skip
            errs[key].append(hand_forces(robot, q, tau) - f_true)
            tau_err[key].append(tau - truth_tau)
    res = {k: rmse(np.vstack(v)) for k, v in errs.items()}
    res_tau = {k: float(np.sqrt(np.mean(np.vstack(v) ** 2))) for k, v in tau_err.items()}
    out: dict[str, Any] = {
        "recordings": n, "duration_s": duration,
        "samples_train": fits["hybrid"][2],
        "test_recordings": test_ids, "members": members, "hidden": list(model.hidden),
        "force_rmse_N": res, "tau_rmse_Nm": res_tau,
        "hybrid_over_model_based": res["hybrid"] / res["model_based"],
        "ood_rate_test": float(np.mean(np.concatenate(ood))),
        "seconds": {"generate": t_gen, "fit": t_fit, "total": time.perf_counter() - t0},
    }  # fmt: skip
    out["pass"] = {"hybrid_half": out["hybrid_over_model_based"] <= 0.5,
                   "pure_1N": res["pure"] <= 1.0}  # fmt: skip
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print("Learned end-effector force, Panda twin (±10 % masses, 5 mm CoM, unmodelled friction, "
          "pushes of 3-30 N on the hand)")  # fmt: skip
    print(f"{n} recordings of {duration:g} s, split by recording 60/20/20; held-out "
          f"recordings {test_ids}; MLP {model.hidden} × {members} members\n")  # fmt: skip
    print(f"  {'estimator':<34}{'force RMSE [N]':>15}{'τ RMSE [N·m]':>14}")
    labels = (("model_based", "model-based (observer, currents)"), ("pure", "pure network"),
              ("hybrid", "hybrid (observer + network)"))  # fmt: skip
    for key, label in labels:
        print(f"  {label:<34}{res[key]:>15.3f}{res_tau[key]:>14.3f}")
    print(f"\n  hybrid / model-based = {out['hybrid_over_model_based']:.3f}   target ≤ 0.5: "
          f"{ok[out['pass']['hybrid_half']]}")  # fmt: skip
    print(f"  pure network {res['pure']:.3f} N   target ≤ 1.0 N: {ok[out['pass']['pure_1N']]}")
    print(f"  held-out samples flagged out of distribution: {100 * out['ood_rate_test']:.1f} %")
    s = out["seconds"]
    print(f"\n({s['total']:.1f} s: generation {s['generate']:.1f} s, training {s['fit']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

"""Benchmark: learned end-effector force on the Panda twin, pure and hybrid vs model-based.

Data (:func:`forcesense.learned.generate.generate`): the MuJoCo twin of the Panda with every
link's mass scaled by U(0.9, 1.1) and its centre of mass moved by up to 5 mm (one robot, the
same in every recording: the robot the estimators are trained for), unmodelled joint
friction (0.5 N·m Coulomb, 0.2 N·m·s/rad viscous),
sensor noise, random smooth motion (30 % of the speed limits, about a random centre per
recording) and random pushes of 3–30 N on the hand (0.5–2 s each, ``--contact-rate`` per
second, default 0.3). Two data sets, chosen by the arguments:

* the default, 120 recordings of 10 s (``--recordings``, ``--duration``), every sample used
  for training (``--every 1``);
* ``--recordings 4000 --duration 2 --every 8``: many short recordings, which cover far more of
  the configuration space (8,000 s of simulated motion against 1,200 s); the networks train
  on every 8th sample (neighbouring 1 kHz samples are near-copies; 600,000 rows). This is
  what the pure network needs (4.3 N → 1.3 N). About 28 minutes.

Split by recording: 60 % train, 20 % validation (early stopping), 20 % held-out test; the test
uses every sample.

Estimators of the force on the hand (world axes), scored against the true contact force on
the held-out recordings:

* model-based (the baseline): the momentum observer (K_O = 50 /s) from the motor currents
  through the nominal drive, with the nominal (mismatched, frictionless) model, its τ̂_ext
  mapped to the hand's wrench by least squares τ = J_handᵀ·W;
* pure: an MLP ensemble x = [i, q, q̇, q̈] → force (the seed course's W = NN(x)), trained on
  the true force (``make_training_set(..., target="custom")``);
* hybrid: the same network trained on τ_ext − τ̂_ext (joint space, where the model's misses
  are simple: friction per joint, the mass error's torques), added to τ̂_ext at run time and
  mapped to the hand like the baseline. (Trained on the force residual instead, it reaches
  3.29 N against 1.81 N with 40 recordings: the joint-space residual is the easier function.)

Near a singularity of the hand's Jacobian the force is not observable from joint torques, and
the least-squares map τ → W of the model-based and hybrid estimates blows up (one held-out
recording of the 4000 × 2 s set passes σ_min(J) = 0.0007 and gives the hybrid 82 N RMSE there);
the RMSE over the samples with σ_min(J_hand) > 0.02 is printed beside the one over all.

Targets (issue 8): hybrid force RMSE ≤ ½ of the model-based one; pure ≤ 1.0 N.

Usage::

    python benchmarks/bench_learned_accuracy.py [--quick] [--seed N] [--json]
        [--recordings N --duration S --every K --contact-rate R --workers W]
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
OBSERVABLE = 0.02  # σ_min(J_hand) above which the hand force is observable from τ
HAND = "panda_hand"


def hand_forces(robot: Any, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """(N, 3) force at the hand [N], world axes, from τ_ext rows: τ = Jᵀ·W by least squares."""
    J = np.stack([robot.point_jacobian(qk, HAND, np.zeros(3)) for qk in q])  # (N, 6, nv)
    A = np.einsum("nij,nkj->nik", J, J)  # J·Jᵀ
    W = np.linalg.solve(A, np.einsum("nij,nj->ni", J, tau)[:, :, None])[:, :, 0]
    return W[:, :3]


def smallest_singular_value(robot: Any, q: np.ndarray) -> np.ndarray:
    """(N,) σ_min of the hand's 6 × nv Jacobian per sample.

    Near 0 at a singularity, where the force is not observable from joint torques (the
    τ = Jᵀ·W least squares blows up).
    """
    J = np.stack([robot.point_jacobian(qk, HAND, np.zeros(3)) for qk in q])
    return np.linalg.svd(J, compute_uv=False)[:, -1]


def true_forces(rec: Any) -> np.ndarray:
    """(N, 3) total true contact force on the hand [N], world axes."""
    f = np.zeros((len(rec), 3))
    for c in rec.contacts:
        f += np.where(np.asarray(c.active)[:, None], c.force_in_world, 0.0)
    return f


def rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(np.square(e), axis=1))))


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="6 recordings of 3 s, small training")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--recordings", type=int, default=120, help="recordings (full run)")
    p.add_argument("--duration", type=float, default=10.0, help="seconds per recording")
    p.add_argument("--contact-rate", type=float, default=0.3, help="pushes per second")
    p.add_argument("--every", type=int, default=1, help="train on every N-th sample")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    n, duration = (6, 3.0) if args.quick else (args.recordings, args.duration)
    every = 1 if args.quick else args.every
    cfg = GenerationConfig(duration=duration, links=(HAND,), contact_rate=args.contact_rate)
    recs = generate(cfg, n, seed=1000 * args.seed, workers=args.workers)
    t_gen = time.perf_counter() - t0
    robot = load_robot("panda")
    tau_model = model_based_tau_ext(robot, recs)
    truth = [true_forces(r) for r in recs]
    spec = FeatureSpec.for_recording(recs[0], SIGNALS)
    tcfg = TrainConfig(epochs=8 if args.quick else 150, patience=3 if args.quick else 12,
                       batch_size=1024, seed=args.seed)  # fmt: skip
    model = MLPConfig(hidden=(128, 128))
    members = 2 if args.quick else 3
    fits: dict[str, Any] = {}
    t1 = time.perf_counter()
    for kind in ("pure", "hybrid"):
        if kind == "pure":
            data = make_training_set(recs, spec, "custom", custom=truth,
                                     target_names=("fx", "fy", "fz"))  # fmt: skip
        else:
            data = make_training_set(recs, spec, "tau_ext", base=tau_model)
        tr, va, te = split_by_recording(data, (0.6, 0.2, 0.2), seed=args.seed)
        tr, va = (d.subset(np.flatnonzero(d.t >= 0)[::every]) for d in (tr, va))
        del data
        est = LearnedEstimator.fit(tr, va, model=model, config=tcfg, n_members=members)
        fits[kind] = (est, te, len(tr))
    t_fit = time.perf_counter() - t1
    test_ids = sorted(set(fits["hybrid"][1].recording.tolist()))
    base = {i: hand_forces(robot, np.asarray(recs[i].q), tau_model[i]) for i in test_ids}
    errs: dict[str, list[np.ndarray]] = {"model_based": [], "pure": [], "hybrid": []}
    contact: list[np.ndarray] = []
    sigma: list[np.ndarray] = []
    ood = []
    for i in test_ids:
        rec = recs[i]
        k = spec.build(rec)[1]
        f_true = truth[i][k]
        est_h = fits["hybrid"][0].estimate(rec, base=tau_model[i])
        f_h = hand_forces(robot, np.asarray(rec.q)[k], est_h.value)
        est_p = fits["pure"][0].estimate(rec)
        ood.append(est_p.ood)
        for key, f in (("model_based", base[i][k]), ("pure", est_p.value),
                       ("hybrid", f_h)):  # fmt: skip
            errs[key].append(f - f_true)
        contact.append(np.linalg.norm(f_true, axis=1) > 0)
        sigma.append(smallest_singular_value(robot, np.asarray(rec.q)[k]))
    res = {k: rmse(np.vstack(v)) for k, v in errs.items()}
    seen = np.concatenate(sigma) > OBSERVABLE
    res_seen = {k: rmse(np.vstack(v)[seen]) for k, v in errs.items()}
    on = np.concatenate(contact)
    res_contact = {k: rmse(np.vstack(v)[on]) if on.any() else None for k, v in errs.items()}
    out: dict[str, Any] = {
        "recordings": n, "duration_s": duration, "contact_rate": args.contact_rate,
        "train_every": every,
        "samples_train": fits["hybrid"][2],
        "test_recordings": test_ids, "members": members, "hidden": list(model.hidden),
        "force_rmse_N": res, "force_rmse_in_contact_N": res_contact,
        "contact_share": float(on.mean()),
        "force_rmse_observable_N": res_seen, "observable_share": float(seen.mean()),
        "observable_sigma_min": OBSERVABLE,
        "hybrid_over_model_based_observable": res_seen["hybrid"] / res_seen["model_based"],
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
    print(f"  {'estimator':<34}{'force RMSE [N]':>15}{'in contact':>12}")
    labels = (("model_based", "model-based (observer, currents)"), ("pure", "pure network"),
              ("hybrid", "hybrid (observer + network)"))  # fmt: skip
    for key, label in labels:
        c = res_contact[key]
        print(f"  {label:<34}{res[key]:>15.3f}" + (f"{c:>12.3f}" if c is not None else
                                                     f"{'n/a':>12}"))  # fmt: skip
    print(f"\n  where the force is observable from τ (σ_min(J_hand) > {OBSERVABLE:g}, "
          f"{100 * seen.mean():.3f} % of the samples): model-based {res_seen['model_based']:.3f}"
          f", pure {res_seen['pure']:.3f}, hybrid {res_seen['hybrid']:.3f} N (hybrid / "
          f"model-based {out['hybrid_over_model_based_observable']:.3f})")  # fmt: skip
    print(f"\n  hybrid / model-based = {out['hybrid_over_model_based']:.3f}   target ≤ 0.5: "
          f"{ok[out['pass']['hybrid_half']]}")  # fmt: skip
    print(f"  pure network {res['pure']:.3f} N   target ≤ 1.0 N: {ok[out['pass']['pure_1N']]}")
    print(f"  held-out samples flagged out of distribution: {100 * out['ood_rate_test']:.1f} %")
    s = out["seconds"]
    print(f"\n({s['total']:.1f} s: generation {s['generate']:.1f} s, training {s['fit']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

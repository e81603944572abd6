"""Benchmark: a hybrid learned correction of the UR5's model-based TCP force, against an F/T sensor.

Data: the UR5 (CB2, 2013) logs of K. Kufieta (``../shared/data/ur5_kkufieta``), loaded, and the
drive identified, exactly as in ``bench_real_ur5_force.py`` (whose functions this script
imports): the drive model (current to joint torque, friction) is identified on the free-space
movements No1 and No4, and the test is ``Movement_No10_Standstill_ForceSensor_Fx`` (the arm
stands still while a hand pushes on the tool; a 6-axis F/T sensor logs on its own clock).

Baseline (model-based): forcesense's TCP force of ``bench_real_ur5_force.py``'s headline row,
τ_ext = k·i − τ_f(q̇) − RNEA(q, q̇, q̈) with the identified drive and the nominal URDF (signals
through the identification's 10 Hz zero-phase filter), mapped to the three TCP force components
by weighted least squares over the six joints (``tcp_force``).

Method (hybrid): an MLP ensemble (``forcesense.learned``, 3 members, features the filtered
current, q, q̇, q̈ of every joint at the current sample) learns a correction that is
added to the model-based force. It is trained on free-space movements only, where the true
external force is zero, so its target is minus the model-based estimate there:
``make_training_set(..., "custom", custom=zeros, base=model-based force)``; at test time
``LearnedEstimator.estimate(rec, base=model-based force)`` returns base + correction. The
free-space movements: all of the dataset's except the test, No1, No4_Acc,
No5_Acc_slow_no_disturbance and No9_Singularity_Free_NoDist (the force benchmark reserves
none of them; it identifies on No1 and No4, so on those two the model-based error is
in-sample). The network's size and weight decay are chosen among three fixed candidates
(``CANDIDATES``) by leave-one-movement-out on the four free-space movements (mean |e| of the
held-out movement, one member each); the final ensemble's validation (early stopping) is one
whole free-space movement held out (chosen by ``--seed``, ``split_by_recording``). Nothing is
chosen on Movement_No10.

Ground truth and scoring as in ``bench_real_ur5_force.py``: the F/T sensor's clock on the
controller's (start files refined by cross-correlation against the model-based estimate), its
bias removed on the no-contact interval before the first push, its frame the mapping's mount
(``[mounts.ft]``, nothing fitted on the test movement), the UR controller's own
``log_tcp_force`` negated into forcesense's sign (``[mounts.tcp_wrench]``); RMSE per force axis
(``base_link`` axes) and of the error vector's length |e|, on the same samples for both
estimates, each tared on the same no-contact interval (as the sensor is) and as they come. The
UR's own estimate is printed as a reference.

Anchor (the issue's): a network cut a KUKA iiwa's own estimate's error by 57 %. Here the
baseline's error on Movement_No10 lies mostly inside the static friction band at standstill
(see ``bench_real_ur5_force.py``), which no function of (i, q, q̇, q̈) learned in free space
can resolve; the free-space movements are also mostly in motion, so the test's standstill
samples are largely out of the training distribution (the share flagged OOD is printed).
The guarded hybrid (``on_ood="base"``) drops the correction on those samples and falls back
to the model-based force.

``--quick`` runs on the subsets in ``tests/data`` (identification and training on the
Movement_No9 subset, split in time; few epochs): its figures exercise the code, they mean
nothing.

Usage::

    python benchmarks/bench_real_ur5_hybrid.py [--data DIR] [--quick] [--json] [--seed N]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import bench_real_ur5_force as U
from forcesense.io.logs import bundled_mapping
from forcesense.learned import (
    FeatureSpec,
    LearnedEstimator,
    make_training_set,
    split_by_recording,
    split_in_time,
)
from forcesense.learned.models import MLPConfig
from forcesense.learned.train import TrainConfig
from forcesense.recording import Recording
from forcesense.robot.filtering import filter_recording
from forcesense.robot.identify import DriveIdentification
from forcesense.robot.model import load_robot

FREE = (
    "Movement_No1",
    "Movement_No4_Acc",
    "Movement_No5_Acc_slow_no_disturbance",
    "Movement_No9_Singularity_Free_NoDist",
)
SIGNALS = ("current", "q", "dq", "ddq")
STATIC = ("sin_q", "cos_q")
MEMBERS = 3
# The candidates (features, hidden layers, Adam weight decay), chosen among by
# leave-one-movement-out on the free-space movements (full runs; --quick takes the first).
# The static candidate sees the configuration only: a correction of the model's
# configuration-dependent error (gravity: masses, centres of mass, the gain), which carries
# over to a standstill the moving training data never held; the others also see the motion.
CANDIDATES = (
    (SIGNALS, (64, 64), 0.0),
    (SIGNALS, (32, 32), 1e-3),
    (SIGNALS, (16,), 1e-2),
    (STATIC, (32, 32), 1e-3),
)


def _len_rms(f: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(f**2, axis=1))))


def select(data_sets: dict[tuple[str, ...], Any], names: list[str], seed: int
           ) -> dict[str, Any]:  # fmt: skip
    """Leave-one-movement-out |e| [N] of each candidate (one member; free space only)."""
    out: dict[str, Any] = {}
    for signals, hidden, wd in CANDIDATES:
        data_set = data_sets[signals]
        folds = {}
        for i, name in enumerate(names):
            tr, va = (
                data_set.subset(data_set.recording != i),
                data_set.subset(data_set.recording == i),
            )
            cfg = TrainConfig(epochs=150, patience=15, weight_decay=wd, seed=seed)
            e = LearnedEstimator.fit(tr, va, model=MLPConfig(hidden=hidden), config=cfg,
                                     n_members=1)  # fmt: skip
            folds[name] = {
                "model-based": _len_rms(va.base),
                "hybrid": _len_rms(e.predict(va.X, va.base).value),
            }
        mean = float(np.mean([f["hybrid"] for f in folds.values()]))
        label = f"{'x'.join(map(str, hidden))}, wd {wd:g}" + (", static" if signals == STATIC
                                                              else "")  # fmt: skip
        out[label] = {"signals": list(signals), "hidden": list(hidden), "weight_decay": wd,
                      "folds": folds, "mean_hybrid": mean}  # fmt: skip
    return out


def filtered(rec: Recording, ident: DriveIdentification) -> Recording:
    """The recording with current, q, q̇, q̈ through the identification's zero-phase filter."""
    f = filter_recording(rec, signal="current", cutoff=ident.cutoff)
    return dataclasses.replace(rec, q=f.q, dq=f.dq, ddq=f.ddq, current=f.signal)


def run(data: Path, quick: bool, seed: int) -> dict[str, Any]:
    mapping = bundled_mapping("ur5_kkufieta")
    robot = load_robot(mapping.robot, load_meshes=False)
    if quick:
        ident_dirs = free_dirs = [U.SUBSET / U.SUBSET_TRAIN]
        test_dir = U.SUBSET / U.TEST
    else:
        ident_dirs = [data / "ur5_kkufieta" / m for m in U.TRAIN]
        free_dirs = [data / "ur5_kkufieta" / m for m in FREE]
        test_dir = data / "ur5_kkufieta" / U.TEST
    free_logs = {d.name: U.load_movement(d, mapping) for d in free_dirs}
    ident_logs = [free_logs[d.name] for d in ident_dirs]
    streams, test_log, rec = U.load_movement(test_dir, mapping)
    if "ft" not in streams or "tcp_wrench" not in streams:
        raise SystemExit(f"{test_dir} lacks log_force_sensor.csv or log_tcp_force.csv")

    # -- the drive, identified as bench_real_ur5_force.run does
    t_id = time.perf_counter()
    prior, _ = U.controller_gains([log for _, log, _ in ident_logs], robot.nv)
    if quick and not np.any(np.isfinite(prior)):
        prior, _ = U.controller_gains([test_log], robot.nv)
    no_prior = [n for n, g in zip(robot.joint_names, prior, strict=True) if not np.isfinite(g)]
    if no_prior and len(no_prior) < robot.nv:
        prior = np.where(np.isfinite(prior), prior, np.nanmedian(prior))
    notes = dict.fromkeys(no_prior, "the other joints' median: too few standstill samples")
    ident, gain_source = U.identify([r for _, _, r in ident_logs], robot, prior, quick, notes)
    seconds_ident = time.perf_counter() - t_id

    # -- model-based force on the free-space movements (truth: zero) and the training set
    t_fit = time.perf_counter()
    recs, customs, bases, keep = [], [], [], []
    for _, _, r in free_logs.values():
        base, valid = U.tcp_force(r, robot, ident)
        recs.append(filtered(r, ident))
        customs.append(np.zeros_like(base))
        bases.append(base)
        keep.append(valid)

    def training_set(signals: tuple[str, ...]) -> Any:
        spec = FeatureSpec(robot=rec.robot, joint_names=tuple(rec.joint_names), signals=signals)
        ds = make_training_set(recs, spec, "custom", custom=customs,
                               target_names=("fx", "fy", "fz"), base=bases)  # fmt: skip
        return ds.subset(np.concatenate([v[spec.span :] for v in keep]))

    data_sets = {signals: training_set(signals) for signals in dict.fromkeys(
        c[0] for c in (CANDIDATES[:1] if quick else CANDIDATES))}  # fmt: skip
    selection = {} if quick or len(recs) < 2 else select(data_sets, list(free_logs), seed)
    if selection:
        best = min(selection.values(), key=lambda c: c["mean_hybrid"])
        signals, hidden, wd = tuple(best["signals"]), tuple(best["hidden"]), best["weight_decay"]
    else:
        signals, hidden, wd = CANDIDATES[0]
    data_set = data_sets[signals]
    spec = data_set.spec
    if len(recs) > 1:
        tr, va, _ = split_by_recording(data_set, (0.75, 0.25, 0.0), seed=seed)
        val_name = [list(free_logs)[i] for i in np.unique(va.recording)]
    else:
        tr, va, _ = split_in_time(data_set, (0.8, 0.2, 0.0))
        val_name = [f"last 20 % of {next(iter(free_logs))}"]
    cfg = TrainConfig(
        epochs=5 if quick else 150,
        patience=3 if quick else 15,
        batch_size=256,
        weight_decay=wd,
        seed=seed,
    )
    est_l = LearnedEstimator.fit(
        tr,
        va,
        model=MLPConfig(hidden=hidden),
        config=cfg,
        n_members=2 if quick else MEMBERS,
    )
    seconds_fit = time.perf_counter() - t_fit
    val_pred = est_l.predict(va.X, va.base).value
    free_val = {
        "model-based": U.rmse(va.base, va.truth),
        "hybrid": U.rmse(val_pred, va.truth),
    }

    # -- ground truth on the test movement, as bench_real_ur5_force.run does
    a = U.align_ft(streams, rec, robot, ident)
    t0, t1, thr, bias, est, valid = a["t0"], a["t1"], a["thr"], a["bias"], a["est"], a["valid"]
    quiet, tare, on_robot = a["quiet"], a["tare"], a["on_robot"]
    ok = valid & on_robot.all_valid()
    ft_s = on_robot.values["ft"][:, :3] - bias[:3]
    ur_mount = mapping.mounts["tcp_wrench"]  # UR logs the reaction: negated into our sign
    R_wb = robot.frame_pose(rec.q[0], ur_mount.parent)[:3, :3]
    ur = ur_mount.apply(on_robot.values["tcp_wrench"][:, :3]) @ R_wb.T
    ur_tare = ur[quiet].mean(axis=0)
    R_wf = U.flange_rotations(rec, robot)
    contact = ok & (np.linalg.norm(ft_s, axis=1) > thr)
    M = mapping.mounts["ft"].matrix  # the mapping's F/T mount on tool0: nothing fitted here
    truth = np.einsum("nij,jk,nk->ni", R_wf, M, ft_s)

    # -- the hybrid on the test movement
    hyb = est_l.estimate(filtered(rec, ident), base=est)
    hybrid = np.full_like(est, np.nan)
    hybrid[hyb.index] = hyb.value
    ood = np.zeros(len(rec), bool)
    ood[hyb.index] = hyb.ood
    has = np.zeros(len(rec), bool)
    has[hyb.index] = True
    ok &= has
    hyb_tare = hybrid[quiet].mean(axis=0)
    # the guarded hybrid: the model-based force where the input is out of distribution
    safe = est_l.estimate(filtered(rec, ident), base=est, on_ood="base")
    guarded = np.full_like(est, np.nan)
    guarded[safe.index] = safe.value
    guarded_tare = guarded[quiet].mean(axis=0)

    rows: dict[str, dict[str, Any]] = {}
    for sel_name, sel in (("all", ok), ("contact", contact & ok)):
        rows[sel_name] = {
            "model-based (tared)": U.rmse((est - tare)[sel], truth[sel]),
            "hybrid (tared)": U.rmse((hybrid - hyb_tare)[sel], truth[sel]),
            "model-based (as estimated)": U.rmse(est[sel], truth[sel]),
            "hybrid (as estimated)": U.rmse(hybrid[sel], truth[sel]),
            "hybrid, OOD → model-based (tared)": U.rmse((guarded - guarded_tare)[sel], truth[sel]),
            "UR log_tcp_force (tared)": U.rmse((ur - ur_tare)[sel], truth[sel]),
        }
    mb, hy = rows["all"]["model-based (tared)"], rows["all"]["hybrid (tared)"]
    mb_raw, hy_raw = rows["all"]["model-based (as estimated)"], rows["all"]["hybrid (as estimated)"]
    return {
        "identified_on": [d.name for d in ident_dirs],
        "trained_on": [n for n in free_logs if n not in val_name] or list(free_logs),
        "validation": val_name,
        "test": test_dir.name,
        "samples": int(ok.sum()),
        "contact_samples": int((contact & ok).sum()),
        "rows_train": len(tr),
        "rows_validation": len(va),
        "gain_source": gain_source,
        "features": list(spec.names),
        "signals": list(signals),
        "hidden": list(hidden),
        "weight_decay": wd,
        "selection": selection,
        "members": est_l.info["n_members"],
        "best_epoch": est_l.info["best_epoch"],
        "epochs_max": cfg.epochs,
        "free_space_validation_rmse": free_val,
        "ood_share_test": float(ood[ok].mean()),
        "no_contact_interval_s": [t0, t1],
        "tare_N": {"model-based": tare.tolist(), "hybrid": hyb_tare.tolist()},
        "model_based": mb,
        "hybrid": hy,
        "reduction": 1.0 - hy["vector"] / mb["vector"],
        "reduction_axes": [1.0 - h / m for h, m in zip(hy["axes"], mb["axes"], strict=True)],
        "reduction_as_estimated": 1.0 - hy_raw["vector"] / mb_raw["vector"],
        "rmse": rows,
        "seconds_identification": seconds_ident,
        "seconds_training": seconds_fit,
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--data",
        type=Path,
        default=U.ROOT.parent / "shared" / "data",
        help="folder holding ur5_kkufieta/",
    )
    p.add_argument("--quick", action="store_true", help="use the small subsets in tests/data")
    p.add_argument("--seed", type=int, default=0, help="validation movement and network seeds")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    out: dict[str, Any] = {"benchmark": "real_ur5_hybrid", "quick": args.quick, "seed": args.seed}
    out.update(run(args.data, args.quick, args.seed))
    out["seconds"] = time.perf_counter() - t_start
    if args.json:
        print(json.dumps(out, indent=1, default=lambda x: None))
        return out
    print(f"UR5 TCP force, model-based vs hybrid (model-based + MLP correction): {out['test']}")
    print(f"  drive identified on {', '.join(out['identified_on'])}")
    print(
        f"  correction trained on free space (target −model-based force): "
        f"{', '.join(out['trained_on'])}; validation {', '.join(out['validation'])} "
        f"({out['rows_train']} / {out['rows_validation']} rows)"
    )
    print(
        f"  MLP {'×'.join(map(str, out['hidden']))} (weight decay {out['weight_decay']:g}), "
        f"{out['members']} members, features "
        f"{', '.join(out['signals'])} (filtered), best epochs {out['best_epoch']} of "
        f"{out['epochs_max']}"
    )
    if out["selection"]:
        print("  settings by leave-one-movement-out on free space, |e| [N] model-based → hybrid:")
        for label, c in out["selection"].items():
            folds = "; ".join(f"{n.split('_')[1]} {f['model-based']:.1f} → {f['hybrid']:.1f}"
                              for n, f in c["folds"].items())  # fmt: skip
            print(f"    {label:<18} {folds}  (mean hybrid {c['mean_hybrid']:.2f})")
    fv = out["free_space_validation_rmse"]
    print(
        f"  free-space validation |e| [N]: model-based {fv['model-based']['vector']:.2f}, "
        f"hybrid {fv['hybrid']['vector']:.2f}"
    )
    print(f"  test samples flagged out of distribution: {100 * out['ood_share_test']:.0f} %")
    head = "".join(f"{h:>8}" for h in [*U.AXES, "|e|", "||F||"])
    width = max(len(k) for k in out["rmse"]["all"]) + 2
    for sel in ("all", "contact"):
        n = out["samples"] if sel == "all" else out["contact_samples"]
        title = f"RMSE vs F/T [N], {sel} samples ({n}), base_link axes"
        print(f"\n  {title:<{width + 2}}{head}")
        for label, r in out["rmse"][sel].items():
            print(f"    {label:<{width}}{U._fmt(r)}")
    print(
        f"\n  reduction of |e| (tared): {100 * out['reduction']:+.0f} % "
        f"(per axis {', '.join(f'{100 * x:+.0f} %' for x in out['reduction_axes'])}); "
        f"as estimated {100 * out['reduction_as_estimated']:+.0f} %; anchor: "
        "a network cut a KUKA iiwa's own estimate's error by 57 %"
    )
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

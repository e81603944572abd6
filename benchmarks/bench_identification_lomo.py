"""Benchmark: what ``forcesense identify`` gives on real free-space data, held out.

The identification is :func:`forcesense.robot.priors.identify_with_priors`, exactly what the
CLI runs at its defaults (Coulomb + viscous friction, 10 Hz zero-phase filter, gains that the
data cannot determine falling back on priors, the base inertial parameters identified when the
data allow: ``--inertial auto``); the "nominal model" row is the same with ``--inertial off``
(identified drive, the URDF's inertials).

UR5 (``../shared/data/ur5_kkufieta``, motor currents): leave-one-movement-out over the four
free-space movements (No1, No4, No5, No9): identify on three, score the fourth. The score is
the free-motion residual τ_ext = k·i − τ_f(q̇) − τ_model(q, q̇, q̈) on the held-out movement
(per joint RMS [N·m], the identification's filter), and the phantom TCP force it implies: the
RMS length of f = argmin ‖J_vᵀ(q)·f − τ_ext‖ at ``tool0`` [N] (no contact: ideally 0).

Panda (``../shared/data/panda_freespace_cognetti``, measured joint torques, no currents):
identify on the first half of the exciting trajectory, score the second half: the per-joint
RMS of τ_measured − τ_f(q̇) − τ_model [N·m] (the issue's target: ≤ 0.5 N·m per joint).

Rows: ``nominal`` (``--inertial off``), ``auto`` (the CLI's default: the inertials only when
a split of the training data says they help), ``identified`` (``--inertial on``).

``--quick`` runs on the subsets in ``tests/data`` (UR5: the Movement_No9 subset split in two
halves, each held out once, nominal row only; Panda: the subset's halves): its figures
exercise the code, they mean nothing.

Measured (full data; UR5 phantom force RMS, nominal inertials → auto): held out No1 15.1 →
22.6 N, No4 35.1 → 32.4 N, No5 31.8 → 19.2 N, No9 13.6 → 13.5 N (auto kept the inertials in
every fold; in the No1 fold they do worse on the held-out movement). Panda, second half:
0.84 / 2.64 / 1.88 / 2.98 / 0.50 / 0.60 / 0.05 N·m → 0.40 / 0.40 / 0.38 / 0.24 / 0.07 / 0.10 /
0.05 N·m (auto keeps the inertials; target ≤ 0.5 N·m per joint met).

Usage::

    python benchmarks/bench_identification_lomo.py [--data DIR] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.io import read_log
from forcesense.io.realdata import load_panda_cognetti
from forcesense.recording import Recording
from forcesense.robot.filtering import filter_recording
from forcesense.robot.identified_model import identified_model
from forcesense.robot.identify_result import DriveIdentification
from forcesense.robot.model import RobotModel, load_robot
from forcesense.robot.priors import identify_with_priors

ROOT = Path(__file__).resolve().parents[1]
UR5_FREE = (
    "Movement_No1",
    "Movement_No4_Acc",
    "Movement_No5_Acc_slow_no_disturbance",
    "Movement_No9_Singularity_Free_NoDist",
)
QUICK_UR5 = "Movement_No9_Singularity_Free_NoDist"
QUICK_KW: dict[str, Any] = {"min_reversals": 1}


def residual(
    ident: DriveIdentification, robot: RobotModel, rec: Recording
) -> tuple[np.ndarray, np.ndarray]:
    """Per-joint RMS of τ_ext [N·m] and the (n,) phantom TCP force length [N] on ``rec``."""
    ev = ident.evaluate(rec, robot)
    model = robot if ident.base_parameters is None else identified_model(robot, ident)
    tau_ext = ident.predict_torque(rec) - ident.model_torque(rec, robot)
    valid = filter_recording(rec.reordered(robot.joint_names), signal=None,
                             cutoff=ident.cutoff).valid  # fmt: skip
    q = rec.reordered(robot.joint_names).q
    force = np.array([
        np.linalg.lstsq(model.point_jacobian(q[k], robot.end_effector, np.zeros(3))[:3].T,
                        tau_ext[k], rcond=None)[0]
        for k in np.flatnonzero(valid)
    ])  # fmt: skip
    return ev.rmse, np.linalg.norm(force, axis=1)


def bench_ur5(data: Path, quick: bool) -> dict[str, Any]:
    robot = load_robot("ur5", load_meshes=False)
    if quick:
        rec = read_log(ROOT / "tests" / "data" / "ur5_kkufieta" / QUICK_UR5, "ur5_kkufieta")
        half = len(rec) // 2
        movements = {"first half": rec.slice(0, half), "second half": rec.slice(half)}
        kw = QUICK_KW
    else:
        base = data / "ur5_kkufieta"
        movements = {m: read_log(base / m, "ur5_kkufieta") for m in UR5_FREE}
        kw = {}
    folds: dict[str, Any] = {}
    for held in movements:
        train = [r for m, r in movements.items() if m != held]
        folds[held] = _rows(train, movements[held], robot, quick, kw)
    return {"folds": folds}


def _rows(
    train: list[Recording], test: Recording, robot: RobotModel, quick: bool, kw: dict[str, Any]
) -> dict[str, Any]:
    """Scores on ``test`` of the nominal model, the CLI default (auto), the identified model."""
    rows: dict[str, Any] = {}
    modes = (("nominal", "off"),) if quick else (("nominal", "off"), ("auto", "auto"))
    for label, mode in modes:
        t0 = time.perf_counter()
        res = identify_with_priors(train, robot, inertial=mode, **kw)
        ident = res.identification
        rms, force = residual(ident, robot, test)
        rows[label] = {
            "seconds": time.perf_counter() - t0,
            "inertial": ident.base_parameters is not None,
            "residual_rms_Nm": rms.tolist(),
            "phantom_force_rms_N": float(np.sqrt(np.mean(force**2))),
            "gains": ident.drive.gains.tolist(),
            "fell_back": sorted(ident.prior_std),
        }
        if "inertial_check" in ident.provenance:
            rows[label]["inertial_check"] = ident.provenance["inertial_check"]
    if "auto" in rows:
        if rows["auto"]["inertial"]:
            rows["identified"] = rows["auto"]  # the same identification as --inertial on
        else:
            t0 = time.perf_counter()
            res = identify_with_priors(train, robot, inertial="on", **kw)
            rms, force = residual(res.identification, robot, test)
            rows["identified"] = {
                "seconds": time.perf_counter() - t0,
                "inertial": True,
                "residual_rms_Nm": rms.tolist(),
                "phantom_force_rms_N": float(np.sqrt(np.mean(force**2))),
                "gains": res.identification.drive.gains.tolist(),
                "fell_back": sorted(res.identification.prior_std),
            }
    return rows


def bench_panda(data: Path, quick: bool) -> dict[str, Any]:
    robot = load_robot("panda", load_meshes=False)
    folder = ROOT / "tests" / "data" if quick else data
    rec = load_panda_cognetti(folder / "panda_freespace_cognetti")
    half = len(rec) // 2
    train, test = rec.slice(0, half), rec.slice(half)
    kw: dict[str, Any] = {"min_reversals": 0, "min_velocity_span": 0.0} if quick else {}
    out: dict[str, Any] = {"samples_train": len(train), "samples_test": len(test)}
    for label, mode in (("nominal", "off"), ("auto", "auto"), ("identified", "on")):
        t0 = time.perf_counter()
        res = identify_with_priors([train], robot, signal="tau", inertial=mode, **kw)
        rms, _ = residual(res.identification, robot, test)
        out[label] = {
            "seconds": time.perf_counter() - t0,
            "inertial": res.identification.base_parameters is not None,
            "residual_rms_Nm": rms.tolist(),
        }
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data",
                    help="folder holding ur5_kkufieta/ and panda_freespace_cognetti/")  # fmt: skip
    ap.add_argument("--quick", action="store_true", help="the small subsets in tests/data")
    ap.add_argument("--json", action="store_true", help="print JSON")
    ap.add_argument("--only", choices=("ur5", "panda"), help="run one dataset")
    ap.add_argument("--seed", type=int, default=0, help="unused: nothing here is random")
    args = ap.parse_args(argv)
    out: dict[str, Any] = {}
    if args.only in (None, "ur5"):
        out["ur5"] = bench_ur5(args.data, args.quick)
    if args.only in (None, "panda"):
        out["panda"] = bench_panda(args.data, args.quick)
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    for held, row in out.get("ur5", {}).get("folds", {}).items():
        print(f"UR5, held out {held}:")
        for label, r in row.items():
            fell = ", ".join(r["fell_back"]) or "-"
            print(f"  {label:<11} τ_ext RMS [N·m] "
                  + " ".join(f"{v:6.2f}" for v in r["residual_rms_Nm"])
                  + f"   phantom force RMS {r['phantom_force_rms_N']:6.2f} N"
                  + f"   ({r['seconds']:.0f} s, priors: {fell})")  # fmt: skip
    if "panda" in out:
        print("Panda, second half held out:")
        for label in ("nominal", "auto", "identified"):
            r = out["panda"][label]
            print(f"  {label:<11} τ residual RMS [N·m] "
                  + " ".join(f"{v:6.3f}" for v in r["residual_rms_Nm"]))  # fmt: skip
    return out


if __name__ == "__main__":
    main()

"""Benchmark: drive identification and model torque residuals on two real free-space datasets.

UR5 (kkufieta, CB2, 125 Hz, motor currents): the current-to-torque gains and Coulomb + viscous
friction are identified on Movement_No1 + Movement_No4_Acc and predict the joint torque of the
held-out movements No5 and No9; the figure is the per-joint RMSE [N·m] of the predicted torque
k·i − τ_f(q̇) against the model torque RNEA(q, q̇, q̈) of the bundled UR5 URDF. Baselines in the
same run: predicting zero (the RMS of the model torque), gains identified without friction, and
the controller's own target torque ``log_m_target`` against the same model torque. Joints whose
gain the data cannot determine are refused by the identification, left out
(``identify_drive(..., refused="leave_out")``) and reported with the reason.

Panda (Gaz/Cognetti, about 1 kHz, measured link-side joint torques): the model residual
τ_measured − RNEA(q, q̇, q̈) (q̈ by filtered differentiation) on the second half of the exciting
trajectory, per joint, with no friction model, with a friction model identified on the first
half, and with friction plus base inertial parameters identified on the first half.

All signals go through the identification's 10 Hz zero-phase filter. ``--quick`` runs on the
small subsets in ``tests/data`` (identify on the first half, test on the second half of each);
its figures exercise the code and are not meaningful.

Usage::

    python benchmarks/bench_real_drive.py [--data DIR] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.io.realdata import load_panda_cognetti, load_ur5_kkufieta
from forcesense.recording import Recording
from forcesense.robot.excitation import inverse_dynamics_series
from forcesense.robot.filtering import filter_recording, lowpass
from forcesense.robot.identify import compare_torques, identify_drive
from forcesense.robot.model import RobotModel, load_robot

ROOT = Path(__file__).resolve().parents[1]
UR5_TRAIN = ("Movement_No1", "Movement_No4_Acc")
UR5_TEST = ("Movement_No5_Acc_slow_no_disturbance", "Movement_No9_Singularity_Free_NoDist")
SUBSET_UR5 = "Movement_No9_Singularity_Free_NoDist"


def _cmd_vs_model(rec: Recording, robot: RobotModel, cutoff: float) -> list[float]:
    """RMS of the controller's target torque (filtered alike) minus the model torque."""
    f = filter_recording(rec, signal=None, cutoff=cutoff)
    model = inverse_dynamics_series(robot, f.q, f.dq, f.ddq)
    cmd = lowpass(np.asarray(rec.tau_cmd), float(1 / np.median(np.diff(rec.t))), cutoff)
    v = f.valid
    return np.sqrt(np.mean((cmd[v] - model[v]) ** 2, axis=0)).tolist()


def bench_ur5(data: Path, quick: bool) -> dict[str, Any]:
    robot = load_robot("ur5", load_meshes=False)
    if quick:
        rec = load_ur5_kkufieta(ROOT / "tests" / "data" / "ur5_kkufieta" / SUBSET_UR5)
        half = len(rec) // 2
        train, tests = [rec.slice(0, half)], {"subset second half": rec.slice(half)}
        kw: dict[str, Any] = {"min_reversals": 1}
    else:
        base = data / "ur5_kkufieta"
        train = [load_ur5_kkufieta(base / m) for m in UR5_TRAIN]
        tests = {m: load_ur5_kkufieta(base / m) for m in UR5_TEST}
        kw = {}
    ident = identify_drive(
        train,
        robot,
        nominal_gains=np.ones(robot.nv),
        max_gain_rel_std=0.1,
        refused="leave_out",
        **kw,
    )
    used = [j.identified for j in ident.joints]
    joints_used = [n for n, u in zip(robot.joint_names, used, strict=True) if u]
    no_fric = identify_drive(
        train,
        robot,
        friction="none",
        joints=joints_used,
        nominal_gains=np.ones(robot.nv),
        max_gain_rel_std=np.inf,
        **kw,
    )
    out: dict[str, Any] = {
        "train": list(UR5_TRAIN) if not quick else ["subset first half"],
        "identified": used,
        "refused": ident.refused,
        "gains": ident.drive.gains.tolist(),
        "gains_std": ident.gains_std.tolist(),
        "coulomb": ident.drive.coulomb.tolist(),
        "viscous": ident.drive.viscous.tolist(),
        "gains_no_friction": no_fric.drive.gains.tolist(),
        "fit_residual_rms": ident.residual_rms.tolist(),
        "tests": {},
    }
    for name, rec in tests.items():
        ev, ev0 = ident.evaluate(rec, robot), no_fric.evaluate(rec, robot)
        out["tests"][name] = {
            "rmse": ev.rmse.tolist(),
            "rmse_moving": ev.rmse_moving.tolist(),
            "baseline_zero": ev.model_rms.tolist(),
            "baseline_zero_moving": ev.model_rms_moving.tolist(),
            "baseline_no_friction": ev0.rmse.tolist(),
            "baseline_m_target": _cmd_vs_model(rec, robot, float(ident.cutoff or 10.0)),
            "moving_fraction": ev.moving_fraction.tolist(),
            "samples": ev.n_samples,
        }
    return out


def bench_panda(data: Path, quick: bool) -> dict[str, Any]:
    robot = load_robot("panda", load_meshes=False)
    folder = ROOT / "tests" / "data" if quick else data
    rec = load_panda_cognetti(folder / "panda_freespace_cognetti")
    half = len(rec) // 2
    train, test = rec.slice(0, half), rec.slice(half)
    kw: dict[str, Any] = {"min_reversals": 0, "min_velocity_span": 0.0} if quick else {}
    fric = identify_drive(train, robot, signal="tau", friction="viscous", **kw)
    f = filter_recording(test, signal="tau", cutoff=fric.cutoff)
    v = f.valid
    if f.signal is None:
        raise SystemExit("the Panda recording has no torques")
    model = inverse_dynamics_series(robot, f.q[v], f.dq[v], f.ddq[v])
    plain = compare_torques(robot.joint_names, f.signal[v], model, f.dq[v], fric.min_speed)
    ev = fric.evaluate(test, robot)
    out: dict[str, Any] = {
        "samples_train": len(train),
        "samples_test": len(test),
        "residual_no_friction": plain.rmse.tolist(),
        "residual_friction": ev.rmse.tolist(),
        "measured_torque_rms": np.sqrt(np.mean(f.signal[v] ** 2, axis=0)).tolist(),
        "coulomb": fric.drive.coulomb.tolist(),
        "viscous": fric.drive.viscous.tolist(),
    }
    if not quick:
        inert = identify_drive(train, robot, signal="tau", friction="viscous", inertial=True)
        out["residual_friction_inertial"] = inert.evaluate(test, robot).rmse.tolist()
        out["inertial_coulomb"] = inert.drive.coulomb.tolist()
        out["inertial_viscous"] = inert.drive.viscous.tolist()
        if inert.base_parameters is not None:
            out["base_parameters"] = len(inert.base_parameters.names)
            out["base_condition_number"] = inert.base_parameters.condition_number
    return out


def _row(label: str, values: list[float], fmt: str = "{:>8.3f}") -> str:
    return f"  {label:<34}" + "".join(
        fmt.format(x) if np.isfinite(x) else f"{'—':>8}" for x in values
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--data",
        type=Path,
        default=ROOT.parent / "shared" / "data",
        help="folder holding ur5_kkufieta/ and panda_freespace_cognetti/",
    )
    p.add_argument("--quick", action="store_true", help="use the small subsets in tests/data")
    p.add_argument("--seed", type=int, default=0, help="unused (the data are fixed)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "benchmark": "real_drive",
        "quick": args.quick,
        "ur5": bench_ur5(args.data, args.quick),
        "panda": bench_panda(args.data, args.quick),
    }
    out["seconds"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(out, indent=1, default=lambda x: None))
        return out
    u = out["ur5"]
    mask = lambda vals: [x if ok else np.nan for x, ok in zip(vals, u["identified"], strict=True)]  # noqa: E731
    print(f"UR5 (kkufieta): identified on {', '.join(u['train'])}; per joint [N·m]\n")
    print(_row("gain k [N·m/A]", mask(u["gains"])))
    print(_row("  ± standard uncertainty", mask(u["gains_std"])))
    print(_row("Coulomb f_c [N·m]", mask(u["coulomb"])))
    print(_row("viscous f_v [N·m·s/rad]", mask(u["viscous"])))
    for j, why in u["refused"].items():
        print(f"  refused {j}: {why}")
    for name, r in u["tests"].items():
        print(f"\n  held out: {name} ({r['samples']} samples)")
        print(_row("RMSE identified drive", mask(r["rmse"])))
        print(_row("  moving samples only", mask(r["rmse_moving"])))
        print(_row("baseline: gains, no friction", mask(r["baseline_no_friction"])))
        print(_row("baseline: predict zero", r["baseline_zero"]))
        print(_row("baseline: log_m_target vs model", r["baseline_m_target"]))
    pa = out["panda"]
    print(
        f"\nPanda (Gaz/Cognetti): residual τ_meas − model on the second half "
        f"({pa['samples_test']} samples) [N·m]\n"
    )
    print(_row("measured torque RMS", pa["measured_torque_rms"]))
    print(_row("no friction model", pa["residual_no_friction"]))
    print(_row("friction identified (1st half)", pa["residual_friction"]))
    if "residual_friction_inertial" in pa:
        print(_row("friction + base inertials", pa["residual_friction_inertial"]))
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

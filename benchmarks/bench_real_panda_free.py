"""Benchmark: the Panda's external-torque estimate in free motion, where it should stay at zero.

Data: a real Franka Emika Panda on an exciting trajectory (Gaz, Cognetti et al.,
``../shared/data/panda_freespace_cognetti``, read with
:func:`forcesense.io.realdata.load_panda_cognetti`): q, q̇ and the measured link-side joint
torques τ at about 1 kHz for 21 s, nothing touching the robot. So the true τ_ext is zero and
whatever an estimator reports is its error: model error (inertials, friction, torque-sensor
offsets), noise and its filters' lag. Per joint the figures are the RMS of τ_ext [N·m], its
largest |τ_ext| [N·m] and the RMS relative to the RMS of the measured torque on the same samples.

Split in time: the first half is the training part (identification only), every figure is on
the second half (the test part); the estimators are run on the test part alone, so their state
never saw a training sample, and all rows use the same samples (those valid for every estimator:
after each one's settle time, away from the offline filter's edges).

Methods, all with the bundled ``load_robot("panda")`` URDF unless identified:

* ``MomentumObserver`` (K_O = 50 /s) with measured torques (``JointTorqueInput``), its q̇ through
  the observer's 30 Hz first-order low-pass (``velocity_cutoff``; the setting of an earlier
  ad-hoc run, inside the documented 10–50 Hz, not tuned here), and without it;
* ``InverseDynamicsResidual`` (its default 20 Hz filtered differentiation);
* the observer after identification on the training part (:func:`identify_drive`,
  ``signal="tau"``: gains fixed at 1, Coulomb + viscous friction): the measured torques enter as
  the drive's input signal (``Recording.current``, the drive model's unit-gain case), so the
  observer uses τ − τ_f(q̇). First with the nominal inertials, then with the base inertial
  parameters identified jointly (``inertial=True``) through
  :func:`forcesense.robot.identified_model`: the URDF model with the standard parameters
  closest to the nominal ones whose base parameters are β̂ (the script checks its RNEA against
  ``DriveIdentification.model_torque``). Such a π need not be physically consistent
  (:func:`~forcesense.robot.inertial_consistency`: bodies whose pseudo-inertia is not positive,
  M(q) with negative eigenvalues: reported); the observer never inverts M, but do not simulate
  with it. The residual with the same identified model is reported too.

Baselines in the same run: the measured torque itself (the estimate τ_ext = 0 − τ of a robot
with no model) and an offline reference independent of forcesense's estimators and filters:
zero-phase 2nd-order Butterworth at 20 Hz (scipy ``filtfilt``) of q, q̇, τ, q̈ by ``np.gradient``
of the filtered q̇, then ``pinocchio.rnea(q, q̇, q̈) − τ`` with the nominal model (non-causal, no
lag; its 20 Hz band is wider than the observer's K_O/2π = 8 Hz, so it keeps more noise). A last
block runs the nominal observer over the whole recording, the setting of the ad-hoc run.

Measured (full data: 20544 samples at 978 Hz, 54 gaps flagged, longest interval 8.8 ms; train
t < 10.39 s, 10081 test samples evaluated). RMS of τ_ext per joint 1…7 [N·m], test part:

=====================================  =====  =====  =====  =====  =====  =====  =====
measured torque (no model: −τ)         2.47   19.32  10.75  15.18  1.06   1.11   0.28
offline reference (nominal model)      0.95   2.67   1.96   2.93   0.59   0.72   0.27
observer, nominal, q̇ 30 Hz             0.78   2.58   1.82   2.91   0.59   0.72   0.27
observer, nominal, q̇ unfiltered        0.90   2.69   1.88   2.94   0.59   0.72   0.27
residual, nominal                      0.88   2.67   1.87   2.94   0.59   0.72   0.27
observer + friction                    0.75   2.64   1.81   2.96   0.50   0.61   0.04
observer + friction + base inertials   0.39   0.50   0.36   0.32   0.07   0.10   0.05
residual + friction + base inertials   0.50   0.74   0.50   0.45   0.08   0.11   0.05
=====================================  =====  =====  =====  =====  =====  =====  =====

Relative to the measured torque's RMS, the best row is 16 / 2.6 / 3.3 / 2.1 / 6.9 / 9.0 / 16 %
(nominal observer: 32 / 13 / 17 / 19 / 55 / 65 / 98 %), its largest |τ_ext| 1.4 / 2.8 / 1.9 /
1.6 / 0.35 / 0.30 / 0.26 N·m (nominal: 2.3 / 7.5 / 5.2 / 5.7 / 1.2 / 1.6 / 0.33). The whole
recording with the nominal observer gives 0.767 / 2.615 / 1.835 / 2.989 / 0.571 / 0.661 / 0.271
N·m, the ad-hoc figures. The nominal model's error is mostly a slowly varying bias (joint 2
about −1.6 N·m, joint 4 +2.7 N·m on the test part): friction alone removes the distal joints'
error (joint 7 from 0.27 to 0.04 N·m; its friction-only fit has negative Coulomb levels where
it soaks up model error) but not that bias; with the base inertials the bias goes (below
0.2 N·m) and every Coulomb level is positive (0.17–0.55 N·m). 30 of the 43 base parameters
are poorly determined and the identified model is physically inconsistent (every body's
pseudo-inertia has a negative eigenvalue; min eigenvalue of M(q) on the test part −0.02 kg·m²,
at random configurations −0.08 kg·m²). About 15–35 µs per sample per estimator, with the
machine's load.
``--quick`` runs on the 1.5 s subset in ``tests/data`` (identification on its first 0.75 s,
which over-fits): its figures exercise the code, they mean nothing.

Usage::

    python benchmarks/bench_real_panda_free.py [--data DIR] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.signal import butter, filtfilt

from forcesense.io.realdata import load_panda_cognetti
from forcesense.recording import Recording
from forcesense.robot.excitation import inverse_dynamics_series
from forcesense.robot.filtering import filter_recording
from forcesense.robot.identified_model import identified_model, inertial_consistency
from forcesense.robot.identify import DriveIdentification, identify_drive
from forcesense.robot.model import RobotModel, load_robot
from forcesense.sensorless.estimation.estimator import ExternalTorqueEstimator
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sensorless.estimation.residual import InverseDynamicsResidual

ROOT = Path(__file__).resolve().parents[1]
FOLDER = "panda_freespace_cognetti"
GAIN = 50.0  # K_O [1/s]
VELOCITY_CUTOFF = 30.0  # the observer's q̇ low-pass [Hz]
OFFLINE_CUTOFF = 20.0  # the offline reference's zero-phase filter [Hz]
OFFLINE_EDGE = 0.1  # [s] dropped at each end of the offline reference (filter transients)
TRAIN_FRACTION = 0.5


# ------------------------------------------------------------------------------ models
def inertial_check(ident: DriveIdentification, robot: RobotModel, rec: Recording) -> float:
    """Largest |RNEA of the rebuilt model − Y_B·β̂| [N·m] on ``rec`` (round-off if all is well)."""
    f = filter_recording(rec, signal=None, cutoff=ident.cutoff, edge_samples=0)
    ours = inverse_dynamics_series(robot, f.q, f.dq, f.ddq)
    return float(np.max(np.abs(ours - ident.model_torque(rec, robot))))


def min_mass_eigenvalue(robot: RobotModel, q: np.ndarray) -> float:
    """Smallest eigenvalue of M(q) over the rows of ``q`` [kg·m²] (< 0: infeasible inertials)."""
    return float(min(np.linalg.eigvalsh(robot.mass_matrix(qk))[0] for qk in q))


# ------------------------------------------------------------------------------ estimates
def offline_reference(robot: RobotModel, rec: Recording) -> tuple[np.ndarray, np.ndarray]:
    """pin.rnea(q, q̇, q̈) − τ with zero-phase filtered signals (scipy), and its valid mask."""
    if rec.tau is None:
        raise SystemExit("the Panda recording has no torques")
    rate = 1.0 / float(np.median(np.diff(rec.t)))
    b, a = butter(2, OFFLINE_CUTOFF / (rate / 2.0))
    q, dq, tau = (filtfilt(b, a, x, axis=0) for x in (rec.q, rec.dq, rec.tau))
    ddq = np.gradient(dq, rec.t, axis=0)
    data = robot.model.createData()
    model = np.array([pin.rnea(robot.model, data, *x) for x in zip(q, dq, ddq, strict=True)])
    valid = (rec.t >= rec.t[0] + OFFLINE_EDGE) & (rec.t <= rec.t[-1] - OFFLINE_EDGE)
    return model - tau, valid


def figures(tau_ext: np.ndarray, ref_rms: np.ndarray) -> dict[str, list[float]]:
    """RMS, max |·|, mean [N·m] per joint and RMS relative to ``ref_rms`` [-]."""
    rms = np.sqrt(np.mean(tau_ext**2, axis=0))
    return {
        "rms": rms.tolist(),
        "max_abs": np.max(np.abs(tau_ext), axis=0).tolist(),
        "mean": np.mean(tau_ext, axis=0).tolist(),
        "rel_rms": (rms / ref_rms).tolist(),
    }


def run_estimator(
    est: ExternalTorqueEstimator, rec: Recording
) -> tuple[np.ndarray, np.ndarray, int]:
    """τ_ext (N, nv) [N·m], the valid mask and the number of gaps the estimator flagged."""
    series = est.run(rec)
    return np.asarray(series.tau_ext), np.asarray(series.valid), int(np.sum(series.gap))


# ------------------------------------------------------------------------------ benchmark
def run(data: Path, quick: bool) -> dict[str, Any]:
    robot = load_robot("panda", load_meshes=False)
    folder = (ROOT / "tests" / "data" if quick else data) / FOLDER
    rec = load_panda_cognetti(folder).reordered(robot.joint_names)
    if rec.tau is None:
        raise SystemExit(f"{folder}: no measured torques")
    # The drive model's unit-gain case: the measured torque is the drive's input signal.
    rec = replace(rec, current=rec.tau)
    split = int(TRAIN_FRACTION * len(rec))
    train, test = rec.slice(0, split), rec.slice(split)
    kw: dict[str, Any] = {"min_reversals": 0, "min_velocity_span": 0.0} if quick else {}
    t0 = time.perf_counter()
    fric = identify_drive(train, robot, signal="tau", friction="viscous", **kw)
    inert = identify_drive(train, robot, signal="tau", friction="viscous", inertial=True, **kw)
    t_ident = time.perf_counter() - t0
    if inert.base_parameters is None:
        raise RuntimeError("the inertial identification returned no base parameters")
    robot_id = identified_model(robot, inert)
    consistency = inertial_consistency(robot_id)
    check = inertial_check(inert, robot_id, test.slice(0, min(len(test), 500)))

    nominal = JointTorqueInput(robot)
    with_fric = JointTorqueInput(robot, drive=fric.drive)
    with_inert = JointTorqueInput(robot_id, drive=inert.drive)
    residual = InverseDynamicsResidual(robot, nominal)
    estimators: dict[str, ExternalTorqueEstimator] = {
        f"observer, nominal, q̇ {VELOCITY_CUTOFF:g} Hz": MomentumObserver(
            robot, nominal, gain=GAIN, velocity_cutoff=VELOCITY_CUTOFF
        ),
        "observer, nominal, q̇ unfiltered": MomentumObserver(robot, nominal, gain=GAIN),
        "residual, nominal": residual,
        "observer + friction": MomentumObserver(
            robot, with_fric, gain=GAIN, velocity_cutoff=VELOCITY_CUTOFF
        ),
        "observer + friction + base inertials": MomentumObserver(
            robot_id, with_inert, gain=GAIN, velocity_cutoff=VELOCITY_CUTOFF
        ),
        "residual + friction + base inertials": InverseDynamicsResidual(robot_id, with_inert),
    }
    offline, valid = offline_reference(robot, test)
    results: dict[str, np.ndarray] = {"offline reference (nominal)": offline}
    timing: dict[str, float] = {}
    for label, est in estimators.items():
        t1 = time.perf_counter()
        tau_ext, ok, _ = run_estimator(est, test)
        timing[label] = (time.perf_counter() - t1) / len(test)
        results[label] = tau_ext
        valid &= ok
    tau = np.asarray(test.tau)[valid]
    tau_rms = np.sqrt(np.mean(tau**2, axis=0))
    rows = {"measured torque (no model: −τ)": figures(-tau, tau_rms)}
    rows.update({label: figures(x[valid], tau_rms) for label, x in results.items()})

    whole_obs = MomentumObserver(robot, nominal, gain=GAIN, velocity_cutoff=VELOCITY_CUTOFF)
    whole, whole_ok, gaps = run_estimator(whole_obs, rec)
    whole_tau_rms = np.sqrt(np.mean(np.asarray(rec.tau)[whole_ok] ** 2, axis=0))
    base = inert.base_parameters
    return {
        "data": str(folder),
        "samples": len(rec),
        "rate_hz": rec.rate,
        "gaps": gaps,
        "max_interval_s": float(np.max(np.diff(rec.t))),
        "samples_train": len(train),
        "samples_test": len(test),
        "samples_evaluated": int(valid.sum()),
        "split_time_s": float(test.t[0]),
        "gain_per_s": GAIN,
        "velocity_cutoff_hz": VELOCITY_CUTOFF,
        "residual_cutoff_hz": residual.cutoff,
        "offline_cutoff_hz": OFFLINE_CUTOFF,
        "identification_s": t_ident,
        "friction": {
            "coulomb": fric.drive.coulomb.tolist(),
            "viscous": fric.drive.viscous.tolist(),
            "fit_residual_rms": fric.residual_rms.tolist(),
        },
        "inertial": {
            "coulomb": inert.drive.coulomb.tolist(),
            "viscous": inert.drive.viscous.tolist(),
            "fit_residual_rms": inert.residual_rms.tolist(),
            "base_parameters": len(base.names),
            "poorly_determined": len(base.poorly_determined),
            "condition_number": base.condition_number,
            "model_check_max_abs_Nm": check,
            "min_mass_eigenvalue_test": min_mass_eigenvalue(robot_id, test.q[::50]),
            "min_mass_eigenvalue_nominal": min_mass_eigenvalue(robot, test.q[::50]),
            "min_mass_eigenvalue_random": consistency.mass_matrix_min_eig,
            "inconsistent_bodies": list(consistency.inconsistent_bodies),
            "pseudo_inertia_min_eig": consistency.pseudo_inertia_min_eig.tolist(),
        },
        "measured_torque_rms": tau_rms.tolist(),
        "estimates": rows,
        "seconds_per_sample": timing,
        "whole_recording": {
            "label": f"observer, nominal, q̇ {VELOCITY_CUTOFF:g} Hz, whole recording",
            "samples": int(whole_ok.sum()),
            **figures(whole[whole_ok], whole_tau_rms),
        },
    }


def _row(label: str, values: list[float], fmt: str = "{:>8.3f}") -> str:
    return f"  {label:<40}" + "".join(
        fmt.format(x) if np.isfinite(x) else f"{'—':>8}" for x in values
    )


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--data",
        type=Path,
        default=ROOT.parent / "shared" / "data",
        help=f"folder holding {FOLDER}/",
    )
    p.add_argument("--quick", action="store_true", help="use the small subset in tests/data")
    p.add_argument("--seed", type=int, default=0, help="unused (the data are fixed)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    out: dict[str, Any] = {"benchmark": "real_panda_free", "quick": args.quick}
    out.update(run(args.data, args.quick))
    out["seconds"] = time.perf_counter() - t_start
    if args.json:
        print(json.dumps(out, indent=1, default=lambda x: None))
        return out
    print(
        f"Panda free motion (Gaz/Cognetti): {out['samples']} samples at {out['rate_hz']:.0f} Hz, "
        f"{out['gaps']} gaps (longest interval {out['max_interval_s'] * 1e3:.1f} ms)"
    )
    print(
        f"  train t < {out['split_time_s']:.2f} s ({out['samples_train']} samples), "
        f"test the rest ({out['samples_test']}, {out['samples_evaluated']} evaluated)"
    )
    print(
        f"  observer K_O = {out['gain_per_s']:g} /s, q̇ low-pass {out['velocity_cutoff_hz']:g} Hz; "
        f"residual {out['residual_cutoff_hz']:g} Hz; offline reference zero-phase "
        f"{out['offline_cutoff_hz']:g} Hz"
    )
    joints = "".join(f"{'j' + str(j + 1):>8}" for j in range(len(out["measured_torque_rms"])))
    fr, it = out["friction"], out["inertial"]
    print(f"\n  identified on the training part ({out['identification_s']:.1f} s)")
    print(f"  {'':<40}{joints}")
    print(_row("friction only: Coulomb f_c [N·m]", fr["coulomb"]))
    print(_row("  viscous f_v [N·m·s/rad]", fr["viscous"]))
    print(_row("  fit residual RMS [N·m]", fr["fit_residual_rms"]))
    print(_row("+ base inertials: Coulomb f_c [N·m]", it["coulomb"]))
    print(_row("  viscous f_v [N·m·s/rad]", it["viscous"]))
    print(_row("  fit residual RMS [N·m]", it["fit_residual_rms"]))
    print(
        f"  {it['base_parameters']} base parameters ({it['poorly_determined']} poorly "
        f"determined), condition number {it['condition_number']:.3g}; identified_model vs Y_B·β̂: "
        f"{it['model_check_max_abs_Nm']:.1e} N·m; min eig M(q) on the test part "
        f"{it['min_mass_eigenvalue_test']:.3g} kg·m² "
        f"(nominal {it['min_mass_eigenvalue_nominal']:.3g}), "
        f"{it['min_mass_eigenvalue_random']:.3g} at random configurations"
    )
    print(
        "  physically inconsistent bodies (pseudo-inertia not positive): "
        f"{', '.join(it['inconsistent_bodies']) or 'none'}"
    )
    print(_row("  pseudo-inertia min eig [kg·m²]", it["pseudo_inertia_min_eig"], "{:>8.4f}"))
    blocks = (
        ("RMS of τ_ext [N·m]", "rms", "{:>8.3f}", 1.0),
        ("max |τ_ext| [N·m]", "max_abs", "{:>8.2f}", 1.0),
        ("mean of τ_ext (bias) [N·m]", "mean", "{:>8.3f}", 1.0),
        ("RMS of τ_ext / RMS of measured τ [%]", "rel_rms", "{:>8.1f}", 100.0),
    )
    for title, key, fmt, scale in blocks:
        print(f"\n  {title}, test part\n  {'':<40}{joints}")
        for label, r in out["estimates"].items():
            print(_row(label, [scale * x for x in r[key]], fmt))
    w = out["whole_recording"]
    print(f"\n  {w['label']} ({w['samples']} samples)\n  {'':<40}{joints}")
    print(_row("RMS [N·m]", w["rms"]))
    print(_row("max |τ_ext| [N·m]", w["max_abs"], "{:>8.2f}"))
    print(_row("RMS / RMS of measured τ [%]", [100 * x for x in w["rel_rms"]], "{:>8.1f}"))
    per = out["seconds_per_sample"]
    print("\n  time per sample [µs]: " + ", ".join(f"{k} {v * 1e6:.0f}" for k, v in per.items()))
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

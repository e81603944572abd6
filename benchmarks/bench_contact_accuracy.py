"""Benchmark: contact force accuracy in the twin, from noisy joint torques only.

Panda twin holding a pose (PD + gravity), torque noise 0.05 N·m, 2¹⁸-count encoders, with and
without ±5 % link-mass and ±5 mm centre-of-mass model errors (:meth:`ModelMismatch.random`):
static pushes of 5–30 N at random points on the surfaces of links 5–7 (into the surface, inside a
friction cone), estimated by the momentum observer and the damped J_cᵀ point-force solve at the
true point, over the hold of each push, with the estimate tared at rest just before the contact
(the untared figure is printed beside it); and the end-effector force during motion (a slowly
turning 10 N force at the hand while the arm follows a sinusoid). Baseline in the same run: the
same τ_ext solved by a plain ``numpy.linalg.lstsq``.

Targets: static pushes within 0.5 N RMSE with mismatch (0.3 N without); end-effector force in
motion within 1 N RMSE.

Usage::

    python benchmarks/bench_contact_accuracy.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.robot import load_robot
from forcesense.sensorless.contact.wrench import ContactWrenchEstimator
from forcesense.sensorless.estimation.inputs import JointTorqueInput
from forcesense.sensorless.estimation.observer import MomentumObserver
from forcesense.sim import JointReference, ModelMismatch, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home, into_surface, surface_point

LINKS = ("panda_link5", "panda_link6", "panda_link7")


def push_trial(robot: Any, seed: int, mismatch: bool) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    q0 = home(robot)
    link = LINKS[seed % 3]
    p, _, n = surface_point(robot, link, q0, rng)
    force = into_surface(n, rng.uniform(5.0, 30.0), rng)
    suite = SensorSuite(torque_noise=0.05, encoder_counts=2**18)
    mm = ModelMismatch.random(robot, seed=seed) if mismatch else None
    rec = simulate(robot, duration=1.2, reference=JointReference.hold(q0), sensors=suite,
                   mismatch=mm, contacts=[ScriptedForce(link, p, force, Push(0.2, 0.9, 0.15))],
                   seed=seed)  # fmt: skip
    obs = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05))
    tau = obs.run(rec).tau_ext
    # Tared at rest before the contact (0.1–0.2 s: the model's static error at this pose),
    # as a user zeroes a sensorless estimate; "untared" below keeps the raw estimate.
    raw = tau.copy()
    tau = tau - tau[(rec.t > 0.1) & (rec.t < 0.2)].mean(axis=0)
    est = ContactWrenchEstimator(robot, link, p, "force", torque_noise=0.05)
    hold = np.flatnonzero((rec.t > 0.45) & (rec.t < 0.85))
    errs, errs_lsq, errs_raw = [], [], []
    for k in hold:
        f = est.update(rec.q[k], tau[k]).vector[:3]
        errs.append(f - force)
        errs_raw.append(est.update(rec.q[k], raw[k]).vector[:3] - force)
        J = robot.point_jacobian(rec.q[k], link, p)[:3]
        errs_lsq.append(np.linalg.lstsq(J.T, tau[k], rcond=None)[0] - force)
    rms = lambda e: float(np.sqrt(np.mean(np.sum(np.square(e), axis=1))))  # noqa: E731
    return {"rmse": rms(errs), "rmse_lstsq": rms(errs_lsq), "rmse_untared": rms(errs_raw),
            "force": float(np.linalg.norm(force))}  # fmt: skip


def motion_trial(robot: Any, seed: int) -> dict[str, float]:
    q0 = home(robot)
    ee = "panda_hand"

    def turning(t: float) -> np.ndarray:
        return 10.0 * np.array([np.cos(0.7 * t), np.sin(0.7 * t), 0.0])

    suite = SensorSuite(torque_noise=0.05, encoder_counts=2**18)
    mm = ModelMismatch.random(robot, seed=seed)
    src = ScriptedForce(ee, np.zeros(3), turning, Push(0.5, 2.5, 0.3))
    ref = JointReference.sinusoid(q0, 0.1, 0.2)
    rec = simulate(robot, duration=3.2, reference=ref, sensors=suite, mismatch=mm,
                   contacts=[src], seed=seed)  # fmt: skip
    tau = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05)).run(rec).tau_ext
    tau = tau - tau[(rec.t > 0.1) & (rec.t < 0.4)].mean(axis=0)  # tared before the contact
    est = ContactWrenchEstimator(robot, ee, np.zeros(3), "force", torque_noise=0.05)
    hold = np.flatnonzero((rec.t > 1.0) & (rec.t < 2.7))
    errs = [est.update(rec.q[k], tau[k]).vector[:3] - src.wrench_at(float(rec.t[k]))[0]
            for k in hold]  # fmt: skip
    return {"rmse": float(np.sqrt(np.mean(np.sum(np.square(errs), axis=1))))}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="3 pushes per case, one motion trial")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    robot = load_robot("panda")
    n = 3 if args.quick else 30
    t0 = time.perf_counter()
    out: dict[str, Any] = {"trials": n}
    for key, mm in (("no_mismatch", False), ("mismatch", True)):
        rows = [push_trial(robot, args.seed * 1000 + k, mm) for k in range(n)]
        out[key] = {
            "rmse_N": float(np.sqrt(np.mean([r["rmse"] ** 2 for r in rows]))),
            "worst_N": float(max(r["rmse"] for r in rows)),
            "baseline_lstsq_rmse_N": float(np.sqrt(np.mean([r["rmse_lstsq"] ** 2 for r in rows]))),
            "untared_rmse_N": float(np.sqrt(np.mean([r["rmse_untared"] ** 2 for r in rows]))),
        }
    motion = [motion_trial(robot, args.seed * 1000 + k) for k in range(1 if args.quick else 5)]
    out["motion_ee_rmse_N"] = float(np.sqrt(np.mean([m["rmse"] ** 2 for m in motion])))
    out["seconds"] = time.perf_counter() - t0
    out["pass"] = {
        "static_mismatch": out["mismatch"]["rmse_N"] <= 0.5,
        "static_exact": out["no_mismatch"]["rmse_N"] <= 0.3,
        "motion": out["motion_ee_rmse_N"] <= 1.0,
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    ok = {True: "PASS", False: "FAIL"}
    print(f"Contact force accuracy, Panda twin, torque noise 0.05 N·m, {n} pushes of 5–30 N on "
          "links 5–7 per case\n")  # fmt: skip
    print(f"  {'case':<28}{'RMSE [N]':>10}{'worst':>9}{'lstsq':>9}{'untared':>9}{'target':>9}")
    for key, target, pk in (("no_mismatch", 0.3, "static_exact"), ("mismatch", 0.5,
                                                                   "static_mismatch")):  # fmt: skip
        r = out[key]
        print(f"  {'static push, ' + key.replace('_', ' '):<28}{r['rmse_N']:>10.3f}"
              f"{r['worst_N']:>9.3f}{r['baseline_lstsq_rmse_N']:>9.3f}{r['untared_rmse_N']:>9.3f}"
              f"{target:>9}  "
              f"{ok[out['pass'][pk]]}")  # fmt: skip
    print(
        f"  {'end effector in motion':<28}{out['motion_ee_rmse_N']:>10.3f}{'':>18}{1.0:>9}  "
        f"{ok[out['pass']['motion']]}"
    )
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

"""Benchmark: friction at standstill, the stick state and the std that covers the error.

A Panda on the MuJoCo twin, position-controlled (PD + gravity), moves joint-space steps and
holds still between them (min-jerk moves 0.1–0.6 s and 1.0–1.5 s), pushed at the hold by a
scripted force at link 5 (random direction, 0.7–1.0 s). Motor currents (noise 0.01 A) through
the drive (gear 100, η 0.9), 2¹⁸-count encoders, drive velocity noise 0.002 rad/s. Two twins:

* **stiction** (the default): the twin's friction is viscous only and the Coulomb friction is a
  Dahl bristle model added as a joint torque (``DahlStiction`` below: F = σ₀·z,
  dz = dq − |dq|·z/z_ss, z_ss = f_c/σ₀ the presliding range, integrated exactly per step), so a
  joint at rest keeps the friction its last motion left, as real gears do;
* **smooth**: the twin's own smooth-sign friction (``JointFriction``), which has no stiction: a
  joint at rest has zero friction.

The estimators (momentum observer k = 50 /s, inverse-dynamics residual 20 Hz) use the true drive
model (gains, f_c = ``JointFriction.typical``, viscous), not fitted on the recording, with
``friction="smooth"`` (today's default), ``"band"`` and ``"stick"``. Errors are taken against the
true τ_ext passed through the estimator's own low-pass (the std does not claim to cover the
filter's lag), at valid samples after 0.3 s; rest = |q̇| < 0.03 rad/s, the rest are moving.
Reported per mode: RMS error / f_c at rest and moving, z = error/std: its spread std(z) at rest,
moving and over all, and the share of |z| > 3; "known" = rest samples whose stick state is known
(|ρ| ≥ 0.5: the rest interval at most 1.5·f_s wide, against 2·f_s unknown).

Targets (the stiction twin, ``"stick"``): std(z) in 0.7–1.3 at rest, moving and over all; the
rest error with the state known at most 0.75 × that of ``"smooth"``.

Usage::

    python benchmarks/bench_standstill_friction.py [--quick] [--seed N] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.robot import load_robot
from forcesense.robot.drive import DriveModel
from forcesense.sensorless.estimation import (
    FRICTION_MODES,
    InverseDynamicsResidual,
    JointTorqueInput,
    MomentumObserver,
)
from forcesense.sensorless.estimation.filters import FilteredDerivative
from forcesense.sim import JointFriction, MotorDrive, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce
from forcesense.sim.scenarios import home

SIGMA_I, SIGMA_V, GAIN, DT = 0.01, 0.002, 50.0, 1e-3
REST_SPEED = 0.03  # [rad/s]
KNOWN_RHO = 0.5  # the stick state counts as known where |ρ| ≥ this (interval ≤ 1.5·f_s wide)
Z_LOW, Z_HIGH, GAIN_MAX = 0.7, 1.3, 0.75


class DahlStiction:
    """Dahl friction per joint as a contact-source hook (adds −F to ``qfrc_applied``, no truth).

    F = σ₀·z with z relaxing to ±z_ss over the displacement (exact for q̇ held over a step).
    """

    def __init__(self, coulomb: np.ndarray, presliding: float) -> None:
        self.z_ss = float(presliding)
        self.sigma0 = np.asarray(coulomb, dtype=float) / self.z_ss
        self.z: np.ndarray | None = None

    def setup(self, builder: Any) -> None:
        """Nothing to add to the scene."""

    def apply(self, twin: Any, t: float) -> None:
        """Add the friction torque of this step."""
        v = twin.data.qvel[twin.dof_index]
        if self.z is None:
            self.z = np.zeros_like(v)
        twin.data.qfrc_applied[twin.dof_index] -= self.sigma0 * self.z
        target = self.z_ss * np.sign(v)
        decay = np.exp(-np.abs(v) * twin.model.opt.timestep / self.z_ss)
        self.z = target + (self.z - target) * decay

    def truth(self, twin: Any, t: float) -> list[Any]:
        """Friction is internal: no external contact."""
        return []


class MoveHold:
    """Min-jerk joint steps between holds (a duck-typed ``JointReference``)."""

    def __init__(self, q0: np.ndarray, steps: list[np.ndarray], times: list[tuple[float, float]]):
        self.q0, self.steps, self.times = q0, steps, times
        self.nv = len(q0)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, q̇, q̈) references at times t [s]."""
        t = np.asarray(t, dtype=float)[:, None]
        q = np.tile(self.q0, (len(t), 1))
        dq, ddq = np.zeros_like(q), np.zeros_like(q)
        for s, (t0, t1) in zip(self.steps, self.times, strict=True):
            T = t1 - t0
            x = np.clip((t - t0) / T, 0.0, 1.0)
            inside = (t > t0) & (t < t1)
            q = q + s * (10 * x**3 - 15 * x**4 + 6 * x**5)
            dq = dq + s * (30 * x**2 - 60 * x**3 + 30 * x**4) / T * inside
            ddq = ddq + s * (60 * x - 180 * x**2 + 120 * x**3) / T**2 * inside
        return q, dq, ddq

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"kind": "move-hold", "times": self.times}


def record(robot: Any, twin: str, seed: int, presliding: float) -> Any:
    """One 2 s recording of the move-hold-push scenario on the chosen twin."""
    fr = JointFriction.typical(robot).resolved(robot.nv)
    rng = np.random.default_rng([seed, 16])
    if twin == "stiction":
        friction = JointFriction(coulomb=0.0, viscous=fr.viscous)
        extra: list[Any] = [DahlStiction(np.asarray(fr.coulomb), presliding)]
    else:
        friction, extra = JointFriction(coulomb=fr.coulomb, viscous=fr.viscous), []
    sensors = SensorSuite(current_noise=SIGMA_I, encoder_counts=2**18, velocity_noise=SIGMA_V,
                          friction=friction, drive=MotorDrive.typical(robot))  # fmt: skip
    steps = [rng.choice([-1.0, 1.0], robot.nv) * a for a in (0.3, 0.2)]
    ref = MoveHold(home(robot), steps, [(0.1, 0.6), (1.0, 1.5)])
    push = ScriptedForce("panda_link5", [0.0, 0.05, 0.0], rng.normal(0.0, 8.0, 3),
                         Push(0.7, 0.3, rise=0.1))  # fmt: skip
    rec = simulate(robot, duration=2.0, reference=ref, sensors=sensors,  # type: ignore[arg-type]
                   contacts=[*extra, push], seed=seed)  # fmt: skip
    truth = sensors.true_drive(robot)
    drive = DriveModel(robot.joint_names, truth.gains, fr.coulomb, fr.viscous)
    return rec, drive, np.asarray(fr.coulomb)


def filtered_truth(est: Any, tau_ext: np.ndarray) -> np.ndarray:
    """The true τ_ext through the estimator's own low-pass."""
    out = np.zeros_like(tau_ext)
    if isinstance(est, MomentumObserver):
        a = np.exp(-est.gain * DT)
        for k in range(1, len(out)):
            out[k] = a * out[k - 1] + (1.0 - a) * tau_ext[k]
        return out
    f = FilteredDerivative(est.cutoff, tau_ext.shape[1])
    for k, x in enumerate(tau_ext):
        out[k] = f.step(x, DT if k else 0.0)[0]
    return out


def score(rec: Any, drive: DriveModel, fc: np.ndarray, robot: Any, kind: str) -> dict[str, Any]:
    """Errors and z-scores of every friction mode for one estimator kind."""
    rest = np.abs(rec.dq) < REST_SPEED
    out: dict[str, Any] = {}
    for mode in FRICTION_MODES:
        inputs = JointTorqueInput(robot, drive=drive, current_noise=SIGMA_I, friction=mode)
        est = (MomentumObserver(robot, inputs, gain=GAIN, velocity_noise=SIGMA_V)
               if kind == "observer" else
               InverseDynamicsResidual(robot, inputs, velocity_noise=SIGMA_V))  # fmt: skip
        known = np.zeros_like(rest)
        if mode == "stick":  # replay the stick state to mark the samples where it is known
            for k in range(len(rec)):
                est.step(rec.t[k], rec.q[k], rec.dq[k], rec.current[k])
                known[k] = np.abs(est._fstate.rho) >= KNOWN_RHO  # type: ignore[union-attr]
        series = est.run(rec)
        err = (series.tau_ext - filtered_truth(est, rec.tau_ext)) / fc
        z = err * fc / series.std
        ok = series.valid[:, None] & (rec.t[:, None] > 0.3) & np.ones_like(rest)
        at_rest, moving = rest & ok, ~rest & ok
        rms = lambda x: float(np.sqrt(np.mean(x**2)))  # noqa: E731
        out[mode] = {
            "err_rest_over_fc": rms(err[at_rest]),
            "err_moving_over_fc": rms(err[moving]),
            "z_std_rest": float(np.std(z[at_rest])),
            "z_std_moving": float(np.std(z[moving])),
            "z_std_all": float(np.std(z[ok])),
            "z_over_3": float(np.mean(np.abs(z[ok]) > 3.0)),
            "_err": err,
        }
        if mode == "stick":
            out["known_rest"] = known & at_rest
    mask = out.pop("known_rest")
    for mode in FRICTION_MODES:
        e = out[mode].pop("_err")
        out[mode]["err_known_rest_over_fc"] = float(np.sqrt(np.mean(e[mask] ** 2)))
    out["known_rest_share"] = float(mask.sum() / max((rest & (rec.t[:, None] > 0.3)).sum(), 1))
    return out


def run(seeds: list[int], presliding: list[float], twins: list[str]) -> dict[str, Any]:
    robot = load_robot("panda")
    table: dict[str, Any] = {}
    for twin in twins:
        for d in presliding if twin == "stiction" else [0.0]:
            key = f"{twin}" + (f" z_ss={d:g} rad" if twin == "stiction" else "")
            per_seed = [record(robot, twin, s, d) for s in seeds]
            for kind in ("observer", "residual"):
                scores = [score(rec, drv, fc, robot, kind) for rec, drv, fc in per_seed]
                merged: dict[str, Any] = {}
                for mode in FRICTION_MODES:
                    merged[mode] = {m: float(np.mean([s[mode][m] for s in scores]))
                                    for m in scores[0][mode]}  # fmt: skip
                merged["known_rest_share"] = float(np.mean([s["known_rest_share"] for s in scores]))
                table[f"{key} / {kind}"] = merged
    return table


def verdict(table: dict[str, Any]) -> dict[str, bool]:
    out = {}
    for key, row in table.items():
        if not key.startswith("stiction"):
            continue
        st, sm = row["stick"], row["smooth"]
        zs = (st["z_std_rest"], st["z_std_moving"], st["z_std_all"])
        out[f"{key}: z spread in [{Z_LOW}, {Z_HIGH}]"] = all(Z_LOW <= z <= Z_HIGH for z in zs)
        out[f"{key}: known-state rest error ≤ {GAIN_MAX}× smooth"] = bool(
            st["err_known_rest_over_fc"] <= GAIN_MAX * sm["err_known_rest_over_fc"]
        )
    return out


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="one seed, z_ss = 1e-3 rad")
    p.add_argument("--seed", type=int, default=0, help="first seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of tables")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    t0 = time.perf_counter()
    if args.quick:
        seeds, pre = [args.seed], [1e-3]
    else:
        seeds, pre = list(range(args.seed, args.seed + 5)), [5e-4, 1e-3, 2e-3]
    table = run(seeds, pre, ["stiction", "smooth"])
    out = {"seeds": seeds, "table": table, "verdict": verdict(table),
           "seconds": time.perf_counter() - t0}  # fmt: skip
    if args.json:
        print(json.dumps(out, indent=2))
        return out
    cols = ("err_rest_over_fc", "err_known_rest_over_fc", "err_moving_over_fc", "z_std_rest",
            "z_std_moving", "z_std_all", "z_over_3")  # fmt: skip
    print(f"seeds {seeds}; errors / f_c (RMS), z = error/std")
    print(f"{'twin / estimator':34s} {'mode':6s} " + " ".join(f"{c[:14]:>14s}" for c in cols))
    for key, row in table.items():
        for mode in FRICTION_MODES:
            print(f"{key:34s} {mode:6s} " + " ".join(f"{row[mode][c]:14.3f}" for c in cols))
        print(f"{'':34s} known-state share of rest samples {row['known_rest_share']:.2f}")
    for k, v in out["verdict"].items():
        print(("PASS " if v else "FAIL ") + k)
    print(f"({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

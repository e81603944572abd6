"""Benchmark: collision detection, isolation and intent classification on the Panda twin.

One simulated Panda whose true inertials differ from the model (every link's mass ±5 %, its
centre of mass ±5 mm, uniform), 0.05 N·m joint-torque noise, 2¹⁸-count encoders, tracking
smooth random motion of up to ~1 rad/s (inverse-dynamics controller on the nominal model).
External torques come from the momentum observer (``forcesense.sensorless.MomentumObserver``,
K = 100 /s, ``--gain``, on the measured joint torques); the output names it.
The gain trades latency for noise: a half-sine impact of peak A through the observer crosses a
threshold θ after about √(2Tθ/(K·A·π)); measured on 100 impacts, 50 /s detects 89 % within
10 ms, 100 /s 94 %, 200 /s 95 % (the rest: points near the joint axes, whose torque stays
within a few thresholds), all with no false alarm.

* **Calibration**: thresholds from 60 s of free motion (quick: 20 s), another trajectory, and
  2 s holds at 10 random poses (quick: 2).
* **False alarms** over 10 min of free motion (quick: 20 s), other trajectories.
* **Detection delay**: 20 N, 50 ms half-sine impacts at random surface points of links 3–7
  (force into the surface, 0.3 friction cone), the robot holding random poses (2 s apart);
  delay = time of detection − true onset, also for the "strong" impacts whose largest true
  joint torque reaches 2 N·m (a lever of 0.1 m: points close to the joint axes give little
  torque and are slower to see). Anchors: IMU-fused detection 3–39 ms, SafePR 25–275 ms.
* **Isolation**: the link of the final event (primary) and whether the true link is among the
  candidates, for links 4–7 (target ≥ 95 %). The dynamic detector isolates with a
  ``ContactLocalizer`` (the surface point contact that best explains the event's most
  significant residual, among the links the joint pattern allows); its joint-pattern link
  alone (the most distal significant joint) is printed too. Impact points are drawn on the
  surface a finger can reach (``surface_point``: not inside a neighbouring link's hull).
* **Classification**: impacts (accidental) against 10 N pushes held 1–1.5 s and 10 N
  turning hand guidance at the end effector held 1.2–2 s (intentional); target ≥ 95 %.

Each figure is printed beside a baseline from the same run: the same detector with static
thresholds (|mean| + 4σ of the calibration residual per joint, no velocity or model terms).

Usage::

    python benchmarks/bench_detection.py [--quick] [--seed N] [--json]
        [--false-alarm-s S] [--gain K]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np

from forcesense.recording import Recording
from forcesense.robot import load_robot
from forcesense.sensorless import JointTorqueInput, MomentumObserver
from forcesense.sensorless.contact.localization import ContactLocalizer, SurfaceSampling
from forcesense.sensorless.estimation.samples import ExternalTorqueSeries, samples_of
from forcesense.sensorless.events import FEATURES, CollisionDetector, calibrate_thresholds
from forcesense.sensorless.events.intent import ContactClassifier
from forcesense.sim import JointController, JointReference, ModelMismatch, SensorSuite, simulate
from forcesense.sim.contacts import Push, ScriptedForce, Tap
from forcesense.sim.scenarios import home, into_surface, surface_point

K_O = 100.0  # [1/s]: 50 /s detects 89 % of the impacts within 10 ms, 100 /s 94 %, 200 /s 95 %
ANCHORS_MS = {"IMU-fused detection": (3, 39), "SafePR": (25, 275)}
TARGET_ISOLATION = 0.95
TARGET_CLASSIFICATION = 0.95
LINKS = [f"panda_link{i}" for i in range(3, 8)]
STRONG = 2.0  # [N·m] impacts whose largest true joint torque reaches this are "strong"


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="20 s of free motion, fewer contacts")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--json", action="store_true", help="print a JSON dict instead of a table")
    p.add_argument(
        "--false-alarm-s",
        type=float,
        default=None,
        help="free motion for the false-alarm count [s] (default 600, quick 20)",
    )
    p.add_argument("--gain", type=float, default=K_O, help="observer gain K_O [1/s]")
    return p.parse_args(argv)


def make_estimator(
    robot: Any, gain: float = K_O
) -> tuple[str, Callable[[Any], ExternalTorqueSeries]]:
    """Return (description, recording -> its ExternalTorqueSeries) of the momentum observer."""
    obs = MomentumObserver(robot, JointTorqueInput(robot, torque_noise=0.05), gain=gain)
    return f"momentum observer (forcesense.sensorless), K = {gain:g} /s", obs.run


class Setup:
    """The robot, its true mismatch, sensors, controller and the estimator."""

    def __init__(self, seed: int, gain: float = K_O) -> None:
        self.robot = robot = load_robot("panda")
        rng = np.random.default_rng(seed)
        links = robot.link_names
        self.mismatch = ModelMismatch(
            {k: float(s) for k, s in zip(links, rng.uniform(0.95, 1.05, len(links)), strict=True)},
            {k: rng.uniform(-0.005, 0.005, 3) for k in links},
        )  # fmt: skip
        self.sensors = SensorSuite(torque_noise=0.05, encoder_counts=2**18)
        self.controller = JointController(robot, mode="inverse_dynamics")
        self.observer, self.estimate = make_estimator(robot, gain)

    def run(
        self, duration: float, reference: Any, contacts: Any = (), seed: int = 0
    ) -> tuple[Recording, ExternalTorqueSeries]:
        """Simulate; return (recording, its ExternalTorqueSeries)."""
        rec = simulate(self.robot, duration=duration, reference=reference, sensors=self.sensors,
                       mismatch=self.mismatch, controller=self.controller, contacts=contacts,
                       seed=seed)  # fmt: skip
        return rec, self.estimate(rec)

    def calibration(self, duration: float, poses: int, seed: int) -> tuple[list, list]:
        """Free motion, then holds at random poses (2 s each), joined in time.

        Returns:
            (estimates, samples): per-sample lists, each run shifted to start 1 s after the
            previous one ended.
        """
        runs = [self.free(duration, seed)]
        rng = np.random.default_rng(seed)
        for k in range(poses):
            q0 = home(self.robot) + rng.uniform(-0.3, 0.3, self.robot.nv)
            runs.append(self.run(2.0, JointReference.hold(q0), seed=seed + k + 1))
        est: list = []
        smp: list = []
        for rec, series in runs:
            off = 0.0 if not est else est[-1].t + 1.0
            rows = (series.estimate(k) for k in range(len(series)))
            est += [replace(x, t=x.t + off) for x in rows]
            smp += [replace(x, t=x.t + off) for x in samples_of(rec)]
        return est, smp

    def free(self, duration: float, seed: int) -> tuple[Recording, ExternalTorqueSeries]:
        """Smooth random motion up to ~1 rad/s; (recording, its ExternalTorqueSeries)."""
        ref = JointReference.random_smooth(self.robot, seed=seed, velocity_fraction=0.4)
        return self.run(duration, ref, seed=seed)


def false_alarms(setup: Setup, detectors: dict, total: float, seed: int) -> dict:
    out = {name: {"events": 0, "max_level": 0.0} for name in detectors}
    done, k, vmax = 0.0, 0, 0.0
    while done < total - 1e-9:
        dur = min(60.0, total - done)
        rec, est = setup.free(dur, seed=seed + 1000 + k)
        vmax = max(vmax, float(np.abs(rec.dq).max()))
        for name, det in detectors.items():
            log = det.run(est, rec)
            out[name]["events"] += len(log.events)
            out[name]["max_level"] = max(out[name]["max_level"], float(log.level.max()))
        done, k = done + dur, k + 1
    for r in out.values():
        r["per_hour"] = r["events"] * 3600.0 / total
    return {"simulated_s": total, "max_speed_rad_s": vmax, **out}


def _impact_runs(setup: Setup, n: int, rng: np.random.Generator) -> list:
    runs, per = [], 5
    for trial in range((n + per - 1) // per):
        q0 = home(setup.robot) + rng.uniform(-0.3, 0.3, setup.robot.nv)
        contacts, truth = [], []
        for i in range(min(per, n - trial * per)):
            link = str(rng.choice(LINKS))
            p, _, nrm = surface_point(setup.robot, link, q0, rng)
            t0 = 1.5 + 2.0 * i  # the robot settles between impacts
            contacts.append(ScriptedForce(link, p, into_surface(nrm, 20.0, rng), Tap(t0, 0.05),
                                          contact_id=f"impact{i}"))  # fmt: skip
            truth.append((t0, link))
        rec, est = setup.run(1.5 + 2.0 * len(truth), JointReference.hold(q0), contacts,
                             seed=trial)  # fmt: skip
        tau_true = np.asarray(rec.tau_ext)  # the simulation records the true τ_ext
        peaks = [float(np.abs(tau_true[int(t0 * 1000) : int(t0 * 1000) + 80]).max())
                 for t0, _ in truth]  # fmt: skip
        runs.append((rec, est, [(*x, pk) for x, pk in zip(truth, peaks, strict=True)]))
    return runs


def _mean(x: Any) -> float | None:
    """Mean of a non-empty sequence, None for an empty one (JSON has no NaN)."""
    return float(np.mean(x)) if len(x) else None


def impacts(setup: Setup, detectors: dict, n: int, rng: np.random.Generator) -> dict:
    runs = _impact_runs(setup, n, rng)
    out = {}
    for name, det in detectors.items():
        delays, iso, strong = [], [], []
        for rec, est, truth in runs:
            log = det.run(est, rec)
            for t0, link, peak in truth:
                strong.append(peak >= STRONG)
                ev = [e for e in log.events if t0 - 0.01 <= e.detected_at < t0 + 0.2]
                if ev and ev[0].onset >= t0 - 0.1:  # not an alarm that was already on
                    delays.append(ev[0].detected_at - t0)
                    i = ev[0].isolation
                    iso.append((link, i.link, link in i.candidates,
                                det._isolate(i.ratio).link))  # fmt: skip
                else:
                    delays.append(np.inf)
                    iso.append((link, "", False, ""))
        d = np.array(delays) * 1e3
        ok = d[np.isfinite(d)]
        distal = [x for x in iso if x[0] != "panda_link3"]
        per_link = {lk: _mean([x[1] == lk for x in iso if x[0] == lk]) for lk in LINKS}
        out[name] = {
            "impacts": len(d), "detected": len(ok),
            "delay_ms_median": float(np.median(ok)) if len(ok) else None,
            "delay_ms_p95": float(np.percentile(ok, 95)) if len(ok) else None,
            "delay_ms_max": float(ok.max()) if len(ok) else None,
            "within_10ms": _mean(d <= 10.0 + 1e-6),
            "within_10ms_strong": _mean(d[np.array(strong, dtype=bool)] <= 10.0 + 1e-6),
            "strong_impacts": int(np.sum(strong)),
            "isolation_primary_links4to7": _mean([x[1] == x[0] for x in distal]),
            "isolation_candidates_links4to7": _mean([x[2] for x in distal]),
            "isolation_joint_pattern_links4to7": _mean([x[3] == x[0] for x in distal]),
            "isolation_primary_per_link": per_link,
        }  # fmt: skip
    return out


def _guidance(t0: float, rng: np.random.Generator) -> Callable[[float], np.ndarray]:
    phase, rate, tilt = rng.uniform(0, 2 * np.pi), rng.uniform(0.2, 0.5), rng.uniform(-0.5, 0.5)

    def force(t: float) -> np.ndarray:
        a = phase + 2 * np.pi * rate * (t - t0)
        v = np.array([np.cos(a), np.sin(a), tilt])
        return 10.0 * v / np.linalg.norm(v)

    return force


def classification(setup: Setup, detectors: dict, n: int, rng: np.random.Generator) -> dict:
    robot = setup.robot
    runs: list[tuple[Recording, ExternalTorqueSeries, list]] = []  # (recording, τ̂, truth)
    kinds = ["accidental", "push", "guidance", "accidental"]
    for trial in range((n + 3) // 4):
        q0 = home(robot) + rng.uniform(-0.3, 0.3, robot.nv)
        contacts, truth, t0 = [], [], 1.0
        for i, kind in enumerate(kinds):
            link = str(rng.choice(LINKS)) if kind != "guidance" else "panda_link7"
            p, _, nrm = surface_point(robot, link, q0, rng)
            f: Any
            prof: Callable[[float], float]
            if kind == "accidental":
                f, prof, dur = into_surface(nrm, 20.0, rng), Tap(t0, 0.05), 0.05
            elif kind == "push":
                dur = rng.uniform(1.0, 1.5)
                f, prof = into_surface(nrm, 10.0, rng), Push(t0, dur, rng.uniform(0.1, 0.3))
            else:
                dur = rng.uniform(1.2, 2.0)
                f, prof = _guidance(t0, rng), Push(t0, dur, rng.uniform(0.3, 0.5))
            contacts.append(ScriptedForce(link, p, f, prof, contact_id=f"c{i}"))
            truth.append((t0, t0 + dur, "accidental" if kind == "accidental" else "intentional"))
            t0 += dur + 1.5
        runs.append((*setup.run(t0, JointReference.hold(q0), contacts, seed=100 + trial),
                     truth))  # fmt: skip
    out = {}
    for name, det in detectors.items():
        right: list[bool] = []
        lat: dict[str, list[float]] = {"accidental": [], "intentional": []}
        for rec, est, truth in runs:
            det.reset()
            clf = ContactClassifier()
            steps = ((est.estimate(k), s) for k, s in enumerate(samples_of(rec)))
            res = [clf.update(e, det.update(e, s)) for e, s in steps]
            for t0, t1, label in truth:
                window = res[int(t0 * 1000) : int((t1 + 0.5) * 1000)]
                got = [c for c in window if c.decided_at is not None
                       and t0 - 0.05 <= (c.onset or -1) < t1]  # fmt: skip
                right.append(bool(got) and got[0].label == label)
                if got and got[0].label == label and got[0].latency is not None:
                    lat[label].append(got[0].latency * 1e3)
        out[name] = {"contacts": len(right), "accuracy": float(np.mean(right)),
                     **{f"latency_ms_{k}": float(np.median(v)) if v else None
                        for k, v in lat.items()}}  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    wall0 = time.perf_counter()
    setup = Setup(args.seed, args.gain)
    rng = np.random.default_rng(args.seed)
    cal_s, fa_s = (20.0, 20.0) if args.quick else (60.0, 600.0)
    fa_s = args.false_alarm_s if args.false_alarm_s is not None else fa_s
    n_imp, n_cls = (20, 12) if args.quick else (100, 60)
    est, smp = setup.calibration(cal_s, 2 if args.quick else 10, seed=args.seed + 1)
    dyn = calibrate_thresholds(est, smp, setup.robot)
    static = calibrate_thresholds(est, robot=setup.robot, kind="static")
    sampling = SurfaceSampling.from_robot(setup.robot)  # every link with a mesh
    localizer = ContactLocalizer(setup.robot, sampling, torque_noise=dyn.smooth_noise)
    detectors = {
        "dynamic": CollisionDetector(setup.robot, dyn, localizer=localizer),
        "baseline": CollisionDetector(setup.robot, static, still_velocity=None),
    }
    fa = false_alarms(setup, detectors, fa_s, args.seed)
    imp = impacts(setup, detectors, n_imp, rng)
    cls = classification(setup, detectors, n_cls, rng)
    d = imp["dynamic"]
    out: dict[str, Any] = {
        "benchmark": "detection",
        "quick": args.quick,
        "seed": args.seed,
        "robot": "panda",
        "observer": setup.observer,
        "calibration_s": cal_s,
        "thresholds": {
            "dynamic": {k: np.asarray(getattr(dyn, k)).tolist() for k in FEATURES},
            "baseline": {"base": np.asarray(static.base).tolist()},
        },
        "false_alarms": fa,
        "impacts": imp,
        "classification": cls,
        "anchors_ms": {k: list(v) for k, v in ANCHORS_MS.items()},
        "targets": {
            "false_alarms": 0,
            "isolation": TARGET_ISOLATION,
            "classification": TARGET_CLASSIFICATION,
            "detection_within_ms": 10,
        },
        "pass": {
            "false_alarms": fa["dynamic"]["events"] == 0,
            "isolation_primary": (d["isolation_primary_links4to7"] or 0) >= TARGET_ISOLATION,
            "isolation_candidates": (d["isolation_candidates_links4to7"] or 0) >= TARGET_ISOLATION,
            "classification": cls["dynamic"]["accuracy"] >= TARGET_CLASSIFICATION,
            "all_detected": d["detected"] == d["impacts"],
        },
        "wall_s": time.perf_counter() - wall0,
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        _print(out)
    return out


def _print(out: dict[str, Any]) -> None:
    fa, imp, cls = out["false_alarms"], out["impacts"], out["classification"]
    print(f"Collision detection on the Panda twin ({'quick' if out['quick'] else 'full'}), "
          f"±5 % mass, ±5 mm CoM mismatch\n  estimator: {out['observer']}\n")  # fmt: skip
    print(f"  {'':<44}{'dynamic':>12}{'baseline':>12}")
    rows = [
        (f"false alarms in {fa['simulated_s']:g} s (≤ {fa['max_speed_rad_s']:.2f} rad/s)",
         "events", "{:d}", fa),
        ("  false alarms per hour", "per_hour", "{:.1f}", fa),
        ("impacts detected", "detected", "{:d}", imp),
        ("detection delay median [ms]", "delay_ms_median", "{:.1f}", imp),
        ("detection delay 95th percentile [ms]", "delay_ms_p95", "{:.1f}", imp),
        ("detection delay max [ms]", "delay_ms_max", "{:.1f}", imp),
        ("detected within 10 ms", "within_10ms", "{:.0%}", imp),
        (f"  of those with peak |τ_ext| ≥ {STRONG:g} N·m", "within_10ms_strong", "{:.0%}", imp),
        ("isolation links 4-7, primary link", "isolation_primary_links4to7", "{:.0%}", imp),
        ("isolation links 4-7, among candidates", "isolation_candidates_links4to7", "{:.0%}",
         imp),
        ("  joint pattern alone (no localizer)", "isolation_joint_pattern_links4to7", "{:.0%}",
         imp),
        ("classification accuracy", "accuracy", "{:.0%}", cls),
        ("decision latency accidental [ms]", "latency_ms_accidental", "{:.0f}", cls),
        ("decision latency intentional [ms]", "latency_ms_intentional", "{:.0f}", cls),
    ]  # fmt: skip
    for label, key, fmt, src in rows:
        vals = [("n/a" if src[n][key] is None else fmt.format(src[n][key]))
                for n in ("dynamic", "baseline")]  # fmt: skip
        print(f"  {label:<44}{vals[0]:>12}{vals[1]:>12}")
    print(f"  (of {imp['dynamic']['impacts']} impacts, {cls['dynamic']['contacts']} contacts)")
    per = imp["dynamic"]["isolation_primary_per_link"]
    print("\n  primary-link isolation per link (dynamic): "
          + ", ".join(f"{k[-5:]} {'n/a' if v is None else format(v, '.0%')}"
                      for k, v in per.items()))  # fmt: skip
    print("  anchors: " + ", ".join(f"{k} {a}-{b} ms" for k, (a, b) in out["anchors_ms"].items()))
    print("  pass: " + ", ".join(f"{k} {'PASS' if v else 'FAIL'}" for k, v in out["pass"].items()))
    print(f"  wall time {out['wall_s']:.0f} s")


if __name__ == "__main__":
    main()

"""Benchmark: strokes and virtual buttons on the Panda's link 5, end to end from joint torques.

Simulated Panda in pure kinematics (no simulator, no dynamics: τ_ext = J_pᵀ·f exactly, plus
seeded Gaussian noise of 0.02 N·m per joint), the robot held at a random configuration per
gesture. A finger presses ~10 N into panda_link5's surface (plus a 0.2·|f_n| drag along the
motion) and slides at 5–15 cm/s, sampled at 1 kHz:

* strokes: the letters, digits and lines of ``BUILTIN_TEMPLATES`` drawn 3–5 cm tall (±10°,
  ±10 % per axis) on a tangent plane of the forearm part of link 5, "up" along the link's z
  axis, snapped onto its mesh (the true path), with 50 ms force ramps at both ends;
* button presses: 4 virtual buttons (2 cm radius) on link 5; each press ramps to 10 N on a
  point within 5 mm of a centre, holds 0.3 s and lets go.

Pipeline: :meth:`ContactTracker.update` per sample (candidate links 5–7, 100 particles,
diffusion 1 mm per update: a few times the finger's 0.15 mm per sample) →
:class:`StrokeRecorder` (with the link meshes; a stroke starts at 5 N, half the press
force) → :meth:`Stroke.planar` →
:class:`StrokeClassifier`; the same samples into a :class:`ButtonPanel`. Baseline in the same
run, on the same torques: :meth:`ContactLocalizer.localize` per sample (no tracking; its force
magnitude gates the contact) into the same recorder, classifier and panel.

Figures: stroke reconstruction RMS [cm] (symmetric RMS distance between the reconstructed
path and the true one, link frame), recognition rate, button presses recognized (exactly one
press and one release of the right button), time per sample [ms] and rate [Hz]. Times are
per sample while in contact (the tracker's cold starts at onset included; its no-contact
test alone, far cheaper, is not counted; the baseline localizes every sample).

Targets (issue 7): RMS ≤ 1 cm, recognition ≥ 90 %, buttons ≥ 95 %, tracking update
≤ 0.5 ms (median).

Usage::

    python benchmarks/bench_touch.py [--quick] [--seed N] [--json] [--png FILE] [--rrd FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from forcesense.robot import load_robot
from forcesense.sensorless.contact.localization import ContactLocalizer, SurfaceSampling
from forcesense.sensorless.contact.tracking import ContactTracker
from forcesense.sensorless.touch import (
    BUILTIN_TEMPLATES,
    ButtonPanel,
    Stroke,
    StrokeClassifier,
    StrokeRecorder,
    VirtualButton,
    closest_points_on_mesh,
)

LINK = "panda_link5"
LINKS = ("panda_link5", "panda_link6", "panda_link7")
FORCE = 10.0  # [N]
DRAG = 0.2  # tangential drag / normal force [-]
TORQUE_NOISE = 0.02  # [N·m]
RATE = 1000.0  # [Hz]
RAMP = 0.05  # [s]
BUTTON_SPOTS = [[0.0, 0.1, -0.12], [0.0, 0.12, -0.03], [0.05, 0.05, -0.2], [-0.05, 0.05, -0.2]]
BUTTON_RADIUS = 0.02  # [m]
ON_FORCE = 5.0  # [N] a stroke starts at half the press force
DIFFUSION = 0.001  # [m] per update: ~7× the finger's 0.15 mm per sample at 15 cm/s, 1 kHz


def tangent_frame(mesh: Any, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """A random point on the forearm part of link 5, e_u, e_v (up: link z) and the normal."""
    c = mesh.vertices[mesh.faces].mean(axis=1)
    n = mesh.normals
    sel = np.flatnonzero((np.abs(n[:, 2]) < 0.3) & (c[:, 2] > -0.2) & (c[:, 2] < -0.1))
    j = rng.choice(sel, p=mesh.areas[sel] / mesh.areas[sel].sum())
    a, b, cc = mesh.vertices[mesh.faces[j]]
    u, v = rng.random(2)
    if u + v > 1:
        u, v = 1 - u, 1 - v
    p0 = a + u * (b - a) + v * (cc - a)
    nrm = mesh.normals[j]
    ev = np.array([0.0, 0.0, 1.0]) - nrm[2] * nrm
    ev /= np.linalg.norm(ev)
    return p0, np.cross(ev, nrm), ev, nrm


def dense_polyline(poly: np.ndarray, n: int = 300) -> np.ndarray:
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(poly, axis=0), axis=1))])
    si = np.linspace(0, s[-1], n)
    return np.stack([np.interp(si, s, poly[:, k]) for k in range(poly.shape[1])], axis=1)


def letter_path(mesh: Any, label: str, rng: np.random.Generator) -> np.ndarray:
    """The true path of a letter on link 5 (link frame, dense, on the mesh)."""
    p0, eu, ev, _ = tangent_frame(mesh, rng)
    T = np.asarray(BUILTIN_TEMPLATES[label], dtype=float)
    T = T - (T.min(0) + T.max(0)) / 2
    T = T / np.ptp(T, axis=0).max() * rng.uniform(0.03, 0.05)
    a = np.radians(rng.uniform(-10, 10))
    T = T @ np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]).T
    T = T * rng.uniform(0.9, 1.1, 2)
    d2 = dense_polyline(T)
    return closest_points_on_mesh(mesh, p0 + d2[:, :1] * eu + d2[:, 1:] * ev)[0]


def finger(dense: np.ndarray, mesh: Any, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Samples at 1 kHz along ``dense``: point, outward normal, drag direction, force scale."""
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    speed = rng.uniform(0.05, 0.15)
    dur = s[-1] / speed
    t = np.arange(0.0, dur, 1.0 / RATE)
    ph = t / dur
    warp = ph + 0.2 * np.sin(2 * np.pi * ph * rng.uniform(1, 3)) * (1 - ph) * ph
    si = np.clip(warp, 0, 1) * s[-1]
    P = np.stack([np.interp(si, s, dense[:, k]) for k in range(3)], axis=1)
    nr = int(RAMP * RATE)
    P = np.vstack([np.repeat(P[:1], nr, 0), P, np.repeat(P[-1:], nr, 0)])
    scale = np.concatenate([np.linspace(0.1, 1.0, nr), np.ones(len(t)), np.linspace(1, 0.1, nr)])
    V = np.gradient(P, axis=0)
    vn = np.linalg.norm(V, axis=1, keepdims=True)
    V = np.where(vn > 1e-9, V / np.maximum(vn, 1e-12), 0.0)
    face = closest_points_on_mesh(mesh, P)[1]
    return {"p": P, "n": mesh.normals[face], "v": V, "scale": scale}


def touchable_q(robot: Any, pts: np.ndarray, rng: np.random.Generator) -> np.ndarray | None:
    for _ in range(60):
        q = robot.random_configuration(rng)
        if bool(np.all(robot.touchable(q, LINK, pts[:: max(1, len(pts) // 25)], 3e-3))):
            return q
    return None


def torque_stream(robot: Any, q: np.ndarray, fs: dict[str, np.ndarray],
                  rng: np.random.Generator, idle: tuple[float, float],
                  ) -> tuple[np.ndarray, list[np.ndarray | None]]:  # fmt: skip
    """τ_ext per sample (idle noise before and after the touch) and the true points (or None)."""
    T = robot.frame_pose(q, LINK)
    R = T[:3, :3]
    taus: list[np.ndarray] = []
    truth: list[np.ndarray | None] = []
    for _ in range(int(idle[0] * RATE)):
        taus.append(rng.normal(0.0, TORQUE_NOISE, robot.nv))
        truth.append(None)
    for p, n, v, sc in zip(fs["p"], fs["n"], fs["v"], fs["scale"], strict=True):
        f = FORCE * sc * (R @ (-n + DRAG * v))
        tau = robot.point_jacobian(q, LINK, p)[:3].T @ f
        taus.append(tau + rng.normal(0.0, TORQUE_NOISE, robot.nv))
        truth.append(p)
    for _ in range(int(idle[1] * RATE)):
        taus.append(rng.normal(0.0, TORQUE_NOISE, robot.nv))
        truth.append(None)
    return np.asarray(taus), truth


def path_rms(path: np.ndarray, dense: np.ndarray) -> float:
    """Symmetric RMS distance [m] between a reconstructed path and the true dense path."""
    d1 = np.linalg.norm(path[:, None] - dense[None], axis=2).min(axis=1)
    d2 = np.linalg.norm(dense[:, None] - path[None], axis=2).min(axis=1)
    return float(np.sqrt(np.mean(np.concatenate([d1, d2]) ** 2)))


class Pipeline:
    """One contact source (tracker or per-sample localizer) → recorder, classifier, panel."""

    def __init__(self, robot: Any, source: Any, tracking: bool, buttons: list[VirtualButton]):
        self.robot, self.source, self.tracking = robot, source, tracking
        self.recorder = StrokeRecorder(on_force=ON_FORCE, meshes={LINK: robot.link_meshes[LINK]})
        self.panel = ButtonPanel(buttons)
        self.classifier = StrokeClassifier()
        self.times: list[float] = []
        self.points: list[np.ndarray] = []

    def sample(self, t: float, q: np.ndarray, tau: np.ndarray) -> tuple[Any, ...]:
        """One (t, link, point, force, contact) sample from the source, timed in contact."""
        t0 = time.perf_counter()
        if self.tracking:
            st = self.source.update(q, tau)
            if st.contact:
                out = (t, st.link, st.point_in_link, float(np.linalg.norm(st.force_in_world)), True)
            else:
                out = (t, None, None, 0.0, False)
        else:
            r = self.source.localize(q, tau)
            out = (t, r.link, r.point_in_link, float(np.linalg.norm(r.force_in_world)), r.valid)
        if out[4]:  # the tracker's no-contact test alone is cheaper: not counted
            self.times.append(time.perf_counter() - t0)
        if out[1] == LINK and out[3] >= ON_FORCE:
            self.points.append(np.asarray(out[2]))
        return out

    def stroke(self, t: np.ndarray, q: np.ndarray, taus: np.ndarray) -> list[Stroke]:
        """Feed one gesture's samples to the recorder; the strokes it ends."""
        strokes = []
        self.points = []
        for ti, tau in zip(t, taus, strict=True):
            st = self.recorder.update(*self.sample(float(ti), q, tau))
            if st is not None:
                strokes.append(st)
        last = self.recorder.finish()
        return strokes + ([last] if last is not None else [])

    def press(self, t: np.ndarray, q: np.ndarray, taus: np.ndarray) -> list[tuple[str, str]]:
        """Feed one press's samples to the panel; its (button, kind) events."""
        events = []
        for ti, tau in zip(t, taus, strict=True):
            events += self.panel.update(*self.sample(float(ti), q, tau))
        return [(e.button, e.kind) for e in events]


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="2 strokes, 2 presses")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", action="store_true")
    p.add_argument("--png", default=None, help="draw the first stroke into this PNG")
    p.add_argument("--rrd", default=None,
                   help="write the first stroke and the buttons into this Rerun file")  # fmt: skip
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    rng = np.random.default_rng(args.seed)
    robot = load_robot("panda")
    mesh = robot.link_meshes[LINK]
    sampling = SurfaceSampling.from_robot(robot, LINKS, spacing=0.01)
    tracker = ContactTracker(robot, sampling, torque_noise=TORQUE_NOISE, n_particles=100,
                             diffusion=DIFFUSION, seed=args.seed)  # fmt: skip
    localizer = ContactLocalizer(robot, sampling, torque_noise=TORQUE_NOISE)
    centers = closest_points_on_mesh(mesh, BUTTON_SPOTS)[0]
    buttons = [VirtualButton(f"b{i}", LINK, c, radius=BUTTON_RADIUS, min_force=4.0)
               for i, c in enumerate(centers)]  # fmt: skip
    pipes = {"tracking": Pipeline(robot, tracker, True, buttons),
             "baseline": Pipeline(robot, localizer, False, buttons)}  # fmt: skip
    labels = list(BUILTIN_TEMPLATES)
    if args.quick:
        labels = ["Z", "up"]
    else:
        labels = labels * 6
    n_press = 2 if args.quick else 48
    warm = robot.random_configuration(rng)
    localizer.localize(warm, np.full(robot.nv, 0.1))
    clock = 0.0
    rows: dict[str, dict[str, list[Any]]] = {
        k: {"rms": [], "hit": [], "n": [], "misread": []} for k in pipes
    }
    first: dict[str, Any] | None = None
    for label in labels:
        for _ in range(20):
            dense = letter_path(mesh, label, rng)
            q = touchable_q(robot, dense, rng)
            if q is not None:
                break
        else:  # pragma: no cover - the forearm is touchable at most configurations
            raise RuntimeError("no configuration touches the stroke")
        fs = finger(dense, mesh, rng)
        taus, _ = torque_stream(robot, q, fs, rng, (0.05, 0.1))
        t = clock + (np.arange(len(taus)) + 1) / RATE
        clock = float(t[-1]) + 0.01
        for key, pipe in pipes.items():
            if key == "tracking":
                tracker.reset()
            strokes = pipe.stroke(t, q, taus)
            rows[key]["n"].append(len(strokes))
            if strokes:
                st = max(strokes, key=lambda s: s.duration)
                rows[key]["rms"].append(path_rms(st.path, dense))
                m = pipe.classifier.classify(st.planar())
                rows[key]["hit"].append(float(m.label == label))
                if m.label != label:
                    rows[key]["misread"].append(
                        [label, m.label, round(100 * rows[key]["rms"][-1], 2)]
                    )
                if first is None and key == "tracking":
                    first = {"label": label, "dense": dense, "stroke": st,
                             "points": np.array(pipe.points)}  # fmt: skip
            else:
                rows[key]["rms"].append(np.nan)
                rows[key]["hit"].append(0.0)
                rows[key]["misread"].append([label, "no stroke", 99.0])
    presses: dict[str, list[float]] = {k: [] for k in pipes}
    spurious = dict.fromkeys(pipes, 0)
    for k in range(n_press):
        b = buttons[k % len(buttons)]
        for _ in range(60):
            c = b.center_in_link + rng.normal(0.0, 0.003, 3)
            c = closest_points_on_mesh(mesh, c)[0]
            if np.linalg.norm(c - b.center_in_link) > 0.005:
                continue
            q = touchable_q(robot, c[None], rng)
            if q is not None:
                break
        else:  # pragma: no cover - the buttons are touchable at most configurations
            raise RuntimeError("no configuration touches the button")
        hold = np.repeat(c[None], int(0.3 * RATE), 0)
        face = closest_points_on_mesh(mesh, c[None])[1]
        nr = int(RAMP * RATE)
        scale = np.concatenate([np.linspace(0.1, 1, nr), np.ones(len(hold) - 2 * nr),
                                np.linspace(1, 0.1, nr)])  # fmt: skip
        fs = {"p": hold, "n": np.repeat(mesh.normals[face], len(hold), 0),
              "v": np.zeros_like(hold), "scale": scale}  # fmt: skip
        taus, _ = torque_stream(robot, q, fs, rng, (0.05, 0.15))
        t = clock + (np.arange(len(taus)) + 1) / RATE
        clock = float(t[-1]) + 0.01
        for key, pipe in pipes.items():
            if key == "tracking":
                tracker.reset()
            ev = pipe.press(t, q, taus)
            presses[key].append(float(ev == [(b.name, "press"), (b.name, "release")]))
            spurious[key] += sum(name != b.name for name, _ in ev)
    out: dict[str, Any] = {
        "strokes": len(labels), "presses": n_press, "force_N": FORCE,
        "torque_noise_Nm": TORQUE_NOISE, "rate_Hz": RATE, "link": LINK,
        "candidate_links": list(LINKS),
    }  # fmt: skip
    for key, pipe in pipes.items():
        r = rows[key]
        rms = np.array(r["rms"], dtype=float)
        ok = rms[np.isfinite(rms)]
        med = float(np.median(pipe.times))
        out[key] = {
            "rms_cm": {"median": 100 * float(np.median(ok)) if len(ok) else 99.0,
                       "max": 100 * float(np.max(ok)) if len(ok) else 99.0},
            "strokes_found": float(np.mean([n >= 1 for n in r["n"]])),
            "recognition": float(np.mean(r["hit"])),
            "buttons": float(np.mean(presses[key])),
            "spurious_button_events": spurious[key],
            "ms_per_sample": {"median": 1e3 * med,
                              "p90": 1e3 * float(np.percentile(pipe.times, 90))},
            "rate_Hz": 1.0 / med,
            "misread": r["misread"],
        }  # fmt: skip
    tr = out["tracking"]
    out["pass"] = {"rms": tr["rms_cm"]["median"] <= 1.0, "recognition": tr["recognition"] >= 0.9,
                   "buttons": tr["buttons"] >= 0.95,
                   "update": tr["ms_per_sample"]["median"] <= 0.5}  # fmt: skip
    if args.png and first is not None:
        from forcesense.viz.touch import write_touch_png

        write_touch_png(args.png, robot, LINK, true_points=first["dense"],
                        estimated_points=first["points"] if len(first["points"]) else None,
                        stroke=first["stroke"],
                        title=f"{LINK}: '{first['label']}' (tracker)")  # fmt: skip
        out["png"] = args.png
    if args.rrd and first is not None:
        from forcesense.viz.touch_rrd import write_touch_rrd

        write_touch_rrd(args.rrd, robot, LINK, true_points=first["dense"],
                        estimated_points=first["points"] if len(first["points"]) else None,
                        stroke=first["stroke"], buttons=buttons,
                        title=f"{LINK}: '{first['label']}' (tracker)")  # fmt: skip
        out["rrd"] = args.rrd
    out["seconds"] = time.perf_counter() - t_start
    if args.json:
        print(json.dumps(out, indent=1))
        return out
    okw = {True: "PASS", False: "FAIL"}
    print(f"Touch on {LINK}, Panda in pure kinematics (τ = J_pᵀ·f + noise {TORQUE_NOISE} N·m), "
          f"{FORCE:g} N finger at 5-15 cm/s, {RATE:g} Hz")  # fmt: skip
    print(
        f"{len(labels)} strokes (letters/digits/lines 3-5 cm), {n_press} button presses; "
        "baseline: ContactLocalizer.localize per sample, no tracking\n"
    )
    print(f"  {'':<28}{'tracker':>12}{'baseline':>12}   target")
    b = out["baseline"]
    lines = [
        ("stroke RMS median [cm]", tr["rms_cm"]["median"], b["rms_cm"]["median"], "≤ 1", "rms"),
        ("stroke RMS max [cm]", tr["rms_cm"]["max"], b["rms_cm"]["max"], "", None),
        ("strokes found [%]", 100 * tr["strokes_found"], 100 * b["strokes_found"], "", None),
        ("recognized [%]", 100 * tr["recognition"], 100 * b["recognition"], "≥ 90",
         "recognition"),
        ("button presses [%]", 100 * tr["buttons"], 100 * b["buttons"], "≥ 95", "buttons"),
        ("spurious button events", tr["spurious_button_events"],
         b["spurious_button_events"], "", None),
        ("time per sample, median [ms]", tr["ms_per_sample"]["median"],
         b["ms_per_sample"]["median"], "≤ 0.5", "update"),
        ("time per sample, p90 [ms]", tr["ms_per_sample"]["p90"], b["ms_per_sample"]["p90"],
         "", None),
        ("rate [Hz]", tr["rate_Hz"], b["rate_Hz"], "", None),
    ]  # fmt: skip
    for name, a, c, target, pk in lines:
        verdict = f"{target} {okw[out['pass'][pk]]}" if pk else ""
        print(f"  {name:<28}{a:>12.3f}{c:>12.3f}   {verdict}")
    for key in pipes:
        miss = ", ".join(f"{a}→{b} ({c:.1f} cm)" for a, b, c in out[key]["misread"]) or "none"
        print(f"  misread by the {key} pipeline (label→answer, stroke RMS): {miss}")
    for key in ("png", "rrd"):
        if key in out:
            print(f"\n  {key.upper()}: {out[key]}")
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

"""Benchmark: the UR5's TCP force from its motor currents against an external F/T sensor.

Data: the UR5 (CB2, 2013) logs of K. Kufieta (``../shared/data/ur5_kkufieta``), read with
:mod:`forcesense.io.logs.load` and the bundled ``ur5_kkufieta`` mapping. The drive model (current
to joint torque, friction) is identified on the free-space movements No1 and No4; the test is
``Movement_No10_Standstill_ForceSensor_Fx``: the arm stands still while a hand pushes on the
tool, and a 6-axis F/T sensor at the tool logs on its own clock (about 208 Hz).

forcesense's estimate (model-based, sensorless): τ_ext = RNEA(q, q̇, q̈) − (k·i − τ_f(q̇)), the
momentum observer's convention (``docs/conventions.md``: the torque of the wrench the
environment applies to the robot), with the identified drive and the bundled URDF (signals
through the identification's 10 Hz zero-phase filter, so an offline estimate; the unfiltered
variant is reported too), then the
three TCP force components (the force the environment applies) by weighted least squares
τ_ext ≈ J_vᵀ·f over all six joints, the
contact moment at the flange (``tool0``) taken as zero: a push on the tool along the sensor's
axis (with up to 66 N of force the sensor's own moments stay below 0.25 N·m, so the force's
line passes within 4 mm of its origin). Each joint is weighted by the inverse of its torque
uncertainty: at standstill the static friction can hold any torque within its band, so that
band (the Coulomb level identified in free space) is the uncertainty; while moving, the
identification's fit residual.

The wrists: their gains are undetermined in free space (the URDF puts the wrist centres of mass
on the joint axes, so their model torque, 0.1–0.5 N·m, is lost in friction and ripple). Rather
than drop them (forces from the three big joints alone are exactly determined and inherit each
joint's stiction error undamped: reported as an ablation), the joints whose gain the
identification refuses take the controller's own current-to-torque ratio, ``log_m_target /
log_i_target`` at standstill in the training movements (a datasheet-like prior that comes with
the robot's logs), and their friction is identified at that gain
(``identify_drive(..., nominal_gains=prior, refused="fix_gain")``).

The identified model: the same training movements identified again with ``inertial=True``
(gains, friction and the 36 base inertial parameters together, so the tool and the F/T sensor
that the URDF lacks enter the base parameters), and the estimate uses
:func:`forcesense.robot.identified_model`, the URDF model whose inertials give the identified
torques Y_B·β̂ (its RNEA is checked against ``DriveIdentification.model_torque``). In the
inertial fit the shoulder pan's gain joins the wrists' as undetermined: its torque is inertial
only, so its gain and its own inertia trade off (relative uncertainty 0.16). Refused gains take the
gains of the fit above as priors (shoulder pan 6.63 N·m/A, identified there against the nominal
model; the wrists the controller's ratios), and the torque scale is the shoulder lift's gain of
the fit above (11.58 N·m/A, ``identify_drive``'s default scale reference). Ablation (full runs
only): the controller's ratios as the priors and the scale (shoulder pan and wrist 3, with too
few standstill samples, then take the other joints' median, 10.69 N·m/A).

Ground truth: the F/T sensor, put into forcesense's convention and tool0's axes by the mount
of the ``ur5_kkufieta`` mapping (``[mounts.ft]``: its axes along the flange's, sign +1, from
the geometry, nothing fitted on the test movement). Its clock is put on the controller's by
the two start-time files and checked/refined by cross-correlating the force magnitudes (the
refinement is used when it stays within the start files' resolution plus half a controller
sample; beyond that it would measure the estimator's own dynamics, not the clocks). Its bias
is removed on the no-contact interval before the first push (found from the sensor itself).
As a diagnostic only, its frame is also fitted on the test movement by ``estimate_alignment``
against the UR controller's own estimate ``log_tcp_force`` (and against forcesense); pushes
along one direction leave the rotation about it unobservable, and then the rotation is the
smallest one that takes the nominal mounting (sensor axes along the flange's, up to a 180°
turn) onto the data. The anchor: ``log_tcp_force`` on the same samples, negated by the
mapping's ``[mounts.tcp_wrench]`` (UR logs the robot's wrench on the environment). RMSE per
force axis (axes of the URDF's ``base_link``) and of the error vector's length, with both
estimates tared on the same no-contact interval (as the sensor is) and as they come.

Measured (full data, all 2754 samples, |e| = RMS length of the error vector; truth: the F/T
sensor through the mapping's mount, UR's estimate negated into the environment's wrench):
forcesense tared 7.12 N against the UR's 9.01 N (contact samples: 7.42 against 11.35 N, 0.65×);
as they come, forcesense 10.54 N against the UR's 9.01 N, because the nominal model leaves a
static offset at this pose (the elbow's identified gain and the URDF's gravity torques, the tool
and sensor missing from the URDF) that the UR's own model does not have. At standstill the
static friction holds an unknown share of any torque (the shoulder runs a stick-slip limit
cycle of ±8 N·m with no external force): neither estimate can see through it. (Before issue 16
the benchmark computed τ_ext = k·i − τ_f − RNEA, the negative of the library's convention, and
scored against UR's estimate as logged with a frame fitted to it on the test movement, whose
fallback mirrored an axis: 6.8 / 8.7 N tared, contact 6.8 / 10.7 N, as estimated 11.2 / 8.9 N.
With the frame fitted on the test movement, a diagnostic now, forcesense is 6.80 N and UR
10.73 N on the contact samples.)

With the identified model: 7.43 N tared (contact samples 7.78 N) and 9.17 N as estimated (contact
9.10 N): the static offset falls, not below the UR's. What is left lies inside the static
friction: before the push the identified model's τ_ext is +0.09 / −2.51 / −0.47 / −1.03 / +0.16 /
−0.41 N·m per joint (nominal model +0.09 / +0.10 / +1.93 / −1.29 / +0.21 / −0.03), each within
its joint's Coulomb level (4.9 / 8.8 / 4.7 / 2.5 / 2.0 / 1.8 N·m), where friction can hold any
torque and no free-space fit says which. The fit itself is weak where it matters: 20 of the 36
base parameters are poorly determined, the elbow's gain moves from 8.7 to 6.3 ± 0.4 N·m/A (its
gain and the forearm's gravity trade off, only the shoulder's fixed scale separates them), and
every rebuilt body is physically inconsistent (``inertial_consistency``: M(q) indefinite at
random configurations, min eigenvalue −0.69 kg·m², positive on the test movement; fine for this
estimate, which never inverts M, not for simulation). The ablation with the controller's ratios
is worse (10.20 N tared, 10.49 N as estimated): its shoulder pan gain, 10.69 instead of
6.63 N·m/A, scales that joint's torque of the push.

``--quick`` runs on the subsets in ``tests/data`` (identification on the Movement_No9 subset,
the wrist prior from the Movement_No10 subset, the identified model without its ablation): its
figures exercise the code, they mean nothing.

Usage::

    python benchmarks/bench_real_ur5_force.py [--data DIR] [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from forcesense.errors import ObservabilityError
from forcesense.ftsensor import check_axis_signs, estimate_alignment
from forcesense.io.logs import (
    AlignedLog,
    LogMapping,
    LogStream,
    align_streams,
    bundled_mapping,
    estimate_clock_offset,
    load_log,
)
from forcesense.recording import Recording
from forcesense.robot.excitation import inverse_dynamics_series
from forcesense.robot.filtering import filter_recording
from forcesense.robot.identified_model import identified_model, inertial_consistency
from forcesense.robot.identify import DriveIdentification, identify_drive
from forcesense.robot.model import RobotModel, load_robot

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ("Movement_No1", "Movement_No4_Acc")
TEST = "Movement_No10_Standstill_ForceSensor_Fx"
SUBSET = ROOT / "tests" / "data" / "ur5_kkufieta"
SUBSET_TRAIN = "Movement_No9_Singularity_Free_NoDist"
POINT = "tool0"
MAX_GAIN_REL_STD = 0.1
AXES = ("Fx", "Fy", "Fz")
# The four proper rotations that keep the sensor's axes along the flange's (up to sign).
_FLIPS = {
    "axes as the flange's": np.eye(3),
    "turned 180° about x": np.diag([1.0, -1.0, -1.0]),
    "turned 180° about y": np.diag([-1.0, 1.0, -1.0]),
    "turned 180° about z": np.diag([-1.0, -1.0, 1.0]),
}


# ------------------------------------------------------------------------------ data
def load_movement(
    folder: Path, mapping: LogMapping
) -> tuple[dict[str, LogStream], AlignedLog, Recording]:
    """Streams, the robot-side streams on q's time base, and the Recording of the joints."""
    streams = load_log(folder, mapping)
    aligned = align_streams(streams, reference=mapping.reference)
    rec = aligned.to_recording(
        mapping.joint_names, robot=mapping.robot, streams=["q", "dq", "current", "tau_cmd"]
    )
    return streams, aligned, rec


def controller_gains(logs: list[AlignedLog], nv: int) -> tuple[np.ndarray, list[int]]:
    """The controller's own current-to-torque ratio m_target / i_target at standstill.

    Samples where the target velocity is exactly zero (no friction feed-forward) and the
    target current is clearly non-zero; the median per joint, NaN with fewer than 20 samples.
    """
    ratios: list[list[float]] = [[] for _ in range(nv)]
    for log in logs:
        if not {"current_target", "dq_target", "tau_cmd"} <= set(log.values):
            continue
        ok = log.all_valid(["current_target", "dq_target", "tau_cmd"])
        i, m = log.values["current_target"][ok], log.values["tau_cmd"][ok]
        still = log.values["dq_target"][ok] == 0
        for j in range(nv):
            use = still[:, j] & (np.abs(i[:, j]) > 0.02)
            ratios[j] += list(m[use, j] / i[use, j])
    counts = [len(r) for r in ratios]
    gains = np.array([np.median(r) if len(r) >= 20 else np.nan for r in ratios])
    return gains, counts


def identify(
    train: list[Recording],
    robot: RobotModel,
    prior: np.ndarray,
    quick: bool,
    prior_note: dict[str, str] | None = None,
    *,
    inertial: bool = False,
    prior_name: str = "controller prior",
) -> tuple[DriveIdentification, dict[str, str]]:
    """Identify every joint; refused gains take the controller's prior (friction still fitted).

    ``prior_note`` adds a remark to a joint's prior (e.g. where it came from). With
    ``inertial`` the base inertial parameters are identified too, the torque scale fixed by
    ``prior`` on the joint of largest model torque (see :func:`identify_drive`).
    """
    notes = prior_note or {}
    kw: dict[str, Any] = {"min_reversals": 1} if quick else {}
    if np.all(np.isfinite(prior)):  # without a prior for every joint, a refusal raises
        kw.update(nominal_gains=prior, refused="fix_gain")
    ident = identify_drive(train, robot, max_gain_rel_std=MAX_GAIN_REL_STD, inertial=inertial, **kw)
    source: dict[str, str] = {}
    for fit in ident.joints:
        if fit.name not in ident.refused:
            source[fit.name] = "identified"
            continue
        what = prior_name + (f" ({notes[fit.name]})" if fit.name in notes else "")
        then = "friction identified at this gain" if fit.identified else "no friction model"
        source[fit.name] = f"{what}: {ident.refused[fit.name]}; {then}"
    return ident, source


# ------------------------------------------------------------------------------ estimate
def joint_sigma(rec: Recording, ident: DriveIdentification) -> np.ndarray:
    """(N, nv) torque uncertainty [N·m]: the friction band at standstill, else the fit residual."""
    band = np.abs(np.asarray(ident.drive.coulomb, float))
    resid = np.asarray(ident.residual_rms, float)
    fitted = np.array([j.identified and "f_c" in j.parameter_names for j in ident.joints])
    fitted &= band > 0
    band = np.where(fitted, band, band[fitted].max() if fitted.any() else 1.0)
    resid = np.where(fitted & (resid > 0), resid, band)
    still = np.abs(np.asarray(rec.dq)) < ident.min_speed
    return np.where(still, band, resid)


def tcp_force(
    rec: Recording,
    robot: RobotModel,
    ident: DriveIdentification,
    *,
    filtered: bool = True,
    joints: list[int] | None = None,
    weighted: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) TCP force [N] (world = base_link axes) from the currents, and the valid mask.

    The model torque is the RNEA of ``robot`` (the nominal model, or the identified one of an
    inertial identification) on the identification's filtered signals.
    """
    tau_ext = model_torque(rec, robot, ident, filtered=filtered) - ident.predict_torque(
        rec, filtered=filtered
    )  # the observer's convention: the torque of the environment's wrench
    valid = (
        filter_recording(rec, signal=None, cutoff=ident.cutoff).valid
        if filtered
        else np.ones(len(rec), bool)
    )
    use = list(range(robot.nv)) if joints is None else joints
    sigma = joint_sigma(rec, ident)[:, use] if weighted else np.ones((len(rec), len(use)))
    out = np.empty((len(rec), 3))
    for k in range(len(rec)):
        Jv = robot.point_jacobian(rec.q[k], POINT, np.zeros(3))[:3, use]
        A = Jv.T / sigma[k][:, None]
        out[k] = np.linalg.lstsq(A, tau_ext[k, use] / sigma[k], rcond=None)[0]
    return out, valid


def model_torque(
    rec: Recording, robot: RobotModel, ident: DriveIdentification, *, filtered: bool = True
) -> np.ndarray:
    """(N, nv) RNEA of ``robot`` [N·m] on q, q̇, q̈ through the identification's filter.

    For an identification without inertials this is exactly ``ident.model_torque``.
    """
    f = filter_recording(
        rec.reordered(robot.joint_names),
        signal=None,
        cutoff=ident.cutoff if filtered else None,
        edge_samples=0,
    )
    return inverse_dynamics_series(robot, f.q, f.dq, f.ddq)


def flange_rotations(rec: Recording, robot: RobotModel) -> np.ndarray:
    """(N, 3, 3) R_world_flange at every sample."""
    return np.array([robot.frame_pose(q, POINT)[:3, :3] for q in rec.q])


# ------------------------------------------------------------------------------ ground truth
def quiet_interval(
    t: np.ndarray, force: np.ndarray, *, settle: float = 0.5, k: float = 8.0
) -> tuple[float, float, float]:
    """(start, end, threshold [N]) of the no-contact interval before the first contact.

    The first ``settle`` seconds set the rest level and noise; contact starts where the force
    leaves the rest level by more than ``k`` noise levels (at least 1 N); the interval ends
    0.25 s before that.
    """
    head = t < t[0] + settle
    rest = np.median(force[head], axis=0)
    noise = float(np.linalg.norm(force[head] - rest, axis=1).std())
    thr = max(1.0, k * noise)
    out = np.flatnonzero(np.linalg.norm(force - rest, axis=1) > thr)
    if len(out) == 0:
        raise SystemExit("the F/T sensor never leaves its rest level: no contact to compare")
    end = float(t[out[0]]) - 0.25
    if end - t[0] < settle:
        raise SystemExit(f"no no-contact interval before the first contact (at {t[out[0]]:.2f} s)")
    return float(t[0]), end, thr


def _principal(x: np.ndarray) -> np.ndarray:
    d = np.linalg.svd(x, full_matrices=False)[2][0]
    return d if d @ x.sum(axis=0) >= 0 else -d


def _swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction a onto direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    v = np.cross(a, b)
    s = float(np.linalg.norm(v))
    if s < 1e-12:
        return np.eye(3)
    return np.asarray(Rotation.from_rotvec(v / s * np.arctan2(s, float(a @ b))).as_matrix())


def align_frame(ft_sensor: np.ndarray, ref_flange: np.ndarray) -> dict[str, Any]:
    """R_flange_sensor from forces seen by the sensor and by a reference (flange axes)."""
    out: dict[str, Any] = {}
    try:
        res = estimate_alignment(ft_sensor, ref_flange, nominal_R=np.eye(3))
        R = np.asarray(res.R_ref_sensor)
        out.update(method="estimate_alignment", residual_rms=res.residual_rms.tolist())
        out["rotation_std_deg"] = np.degrees(res.rotation_std).tolist()
    except ObservabilityError as exc:
        out["estimate_alignment"] = str(exc)
        out["unobservable"] = list(exc.unobservable)
        ds, dr = _principal(ft_sensor), _principal(ref_flange)
        fits = {name: _swing(D @ ds, dr) @ D for name, D in _FLIPS.items()}
        tilt = {name: float(np.degrees(Rotation.from_matrix(R @ _FLIPS[name].T).magnitude()))
                for name, R in fits.items()}  # fmt: skip
        best = min(tilt, key=lambda n: tilt[n])
        R = fits[best]
        out.update(
            method="principal axis + nominal mounting (rotation about the push unobservable)",
            nominal=best,
            tilt_from_nominal_deg=tilt[best],
            push_in_sensor=ds.tolist(),
            push_in_flange=dr.tolist(),
        )
    out["R_flange_sensor"] = R.tolist()
    out["rpy_deg"] = np.degrees(Rotation.from_matrix(R).as_euler("xyz")).tolist()
    out["angle_deg"] = float(np.degrees(Rotation.from_matrix(R).magnitude()))
    signs = check_axis_signs(ft_sensor, ref_flange, nominal_R=np.eye(3))
    out["sign_report"] = {
        "ok": signs.ok,
        "correlation": [None if not np.isfinite(c) else float(c) for c in signs.correlation],
        "flipped_axes": list(signs.flipped_axes),
        "reflection_testable": signs.reflection_testable,
        "message": signs.message,
    }
    return out


def rmse(est: np.ndarray, truth: np.ndarray) -> dict[str, Any]:
    """Per-axis RMSE, RMS length of the error vector and RMSE of the magnitude [N]."""
    e = est - truth
    return {
        "axes": np.sqrt(np.mean(e**2, axis=0)).tolist(),
        "vector": float(np.sqrt(np.mean(np.sum(e**2, axis=1)))),
        "magnitude": float(
            np.sqrt(np.mean((np.linalg.norm(est, axis=1) - np.linalg.norm(truth, axis=1)) ** 2))
        ),
    }


# ------------------------------------------------------------------------------ benchmark
def align_ft(streams: dict[str, Any], rec: Recording, robot: RobotModel,
             ident: DriveIdentification) -> dict[str, Any]:  # fmt: skip
    """The F/T sensor on the controller's clock, with its bias and the model-based TCP force.

    The no-contact interval before the first push (``t0``, ``t1``, threshold ``thr``), the
    sensor's bias over it, forcesense's TCP force ``est`` (``valid``) and its tare over the
    same interval (``quiet``), the clock offset of the F/T start files refined by
    cross-correlation against ``est`` (``clock``, trusted within the files' resolution plus
    half a controller sample: beyond it the estimator's own dynamics, not the clocks, would
    be what it found; ``use_xcorr``, ``ft_offset``), and the ``ft`` and ``tcp_wrench`` streams
    resampled at the recording's time stamps (``on_robot``).
    """
    ft = streams["ft"]
    t0, t1, thr = quiet_interval(ft.t, ft.values[:, :3])
    quiet_ft = (ft.t >= t0) & (ft.t <= t1)
    bias = ft.values[quiet_ft].mean(axis=0)
    est, valid = tcp_force(rec, robot, ident)
    quiet = valid & (rec.t >= t0) & (rec.t <= t1)
    tare = est[quiet].mean(axis=0)
    clock = estimate_clock_offset(
        rec.t[valid],
        np.linalg.norm(est[valid] - tare, axis=1),
        ft.t_file,
        np.linalg.norm(ft.values[:, :3] - bias[:3], axis=1),
        initial=ft.offset,
        max_lag=0.25,
    )
    files_resolution = float(ft.report.get("start_time_resolution", np.nan))
    tolerance = files_resolution + 0.5 * float(np.median(np.diff(rec.t)))
    use_xcorr = not np.isfinite(files_resolution) or abs(clock.refinement) <= tolerance
    ft_offset = clock.offset if use_xcorr else ft.offset
    on_robot = align_streams(
        streams, reference=rec.t, names=["ft", "tcp_wrench"], offsets={"ft": ft_offset}
    )
    return {"t0": t0, "t1": t1, "thr": thr, "bias": bias, "est": est, "valid": valid,
            "quiet": quiet, "tare": tare, "clock": clock, "files_resolution": files_resolution,
            "use_xcorr": use_xcorr, "ft_offset": ft_offset, "on_robot": on_robot}  # fmt: skip


def run(data: Path, quick: bool) -> dict[str, Any]:
    mapping = bundled_mapping("ur5_kkufieta")
    robot = load_robot(mapping.robot, load_meshes=False)
    if quick:
        train_dirs = [SUBSET / SUBSET_TRAIN]
        test_dir = SUBSET / TEST
    else:
        train_dirs = [data / "ur5_kkufieta" / m for m in TRAIN]
        test_dir = data / "ur5_kkufieta" / TEST
    train_logs = [load_movement(d, mapping) for d in train_dirs]
    streams, test_log, rec = load_movement(test_dir, mapping)
    if "ft" not in streams or "tcp_wrench" not in streams:
        raise SystemExit(f"{test_dir} lacks log_force_sensor.csv or log_tcp_force.csv")
    prior_logs = [log for _, log, _ in train_logs]
    prior, prior_n = controller_gains(prior_logs, robot.nv)
    prior_from = "training movements"
    if quick and not np.any(np.isfinite(prior)):
        prior, prior_n = controller_gains([test_log], robot.nv)
        prior_from = "test subset (quick mode)"
    no_prior = [n for n, g in zip(robot.joint_names, prior, strict=True) if not np.isfinite(g)]
    if no_prior and len(no_prior) < robot.nv:
        prior = np.where(np.isfinite(prior), prior, np.nanmedian(prior))
    notes = dict.fromkeys(no_prior, "the other joints' median: too few standstill samples")
    ident, gain_source = identify([r for _, _, r in train_logs], robot, prior, quick, notes)

    # -- the F/T sensor: no-contact interval, bias, clock
    ft = streams["ft"]
    a = align_ft(streams, rec, robot, ident)
    t0, t1, thr, bias, est, valid = a["t0"], a["t1"], a["thr"], a["bias"], a["est"], a["valid"]
    quiet, tare, clock, on_robot = a["quiet"], a["tare"], a["clock"], a["on_robot"]
    files_resolution, use_xcorr, ft_offset = a["files_resolution"], a["use_xcorr"], a["ft_offset"]
    on_robot_files = align_streams(streams, reference=rec.t, names=["ft"])
    ok = valid & on_robot.all_valid()
    ft_s = on_robot.values["ft"][:, :3] - bias[:3]
    ft_s_files = on_robot_files.values["ft"][:, :3] - bias[:3]

    # -- the UR anchor in world (base_link) axes, our sign (its mount), and the flange rotations
    ur_mount = mapping.mounts["tcp_wrench"]
    R_wb = robot.frame_pose(rec.q[0], ur_mount.parent)[:3, :3]
    ur = ur_mount.apply(on_robot.values["tcp_wrench"][:, :3]) @ R_wb.T
    ur_tare = ur[quiet].mean(axis=0)
    R_wf = flange_rotations(rec, robot)

    def in_flange(f_world: np.ndarray) -> np.ndarray:
        return np.einsum("nji,nj->ni", R_wf, f_world)

    contact = ok & (np.linalg.norm(ft_s, axis=1) > thr)
    frames = {
        "vs log_tcp_force": align_frame(ft_s[contact], in_flange(ur - ur_tare)[contact]),
        "vs forcesense": align_frame(ft_s[contact], in_flange(est - tare)[contact]),
    }

    def ft_world(R_fs: list[list[float]], f_sensor: np.ndarray = ft_s) -> np.ndarray:
        return np.einsum("nij,jk,nk->ni", R_wf, np.asarray(R_fs), f_sensor)

    ft_mount = mapping.mounts["ft"]
    if ft_mount.parent != POINT:
        raise SystemExit(f"the mapping mounts the F/T sensor on {ft_mount.parent}, not {POINT}")
    truth = ft_world(ft_mount.matrix.tolist())  # the mapping's mount: nothing fitted here
    # -- forcesense variants and the UR's lag
    est_raw, _ = tcp_force(rec, robot, ident, filtered=False)
    raw_tare = est_raw[quiet].mean(axis=0)
    identified = [j for j, n in enumerate(robot.joint_names) if gain_source[n] == "identified"]
    est3 = None
    if len(identified) >= 3:
        est3, _ = tcp_force(rec, robot, ident, joints=identified, weighted=False)
    # -- the identified model: the drive and the base inertials identified together on the
    # same training movements; the refused joints' gains and the torque scale at the gains of
    # the fit above (its shoulder-lift gain: the library's default scale reference), and, as an
    # ablation (full runs only), at the controller's ratios.
    train = [r for _, _, r in train_logs]
    fit_notes = {
        n: "identified there against the nominal model" if s == "identified" else
        "the controller's ratio there"
        for n, s in gain_source.items()
    }  # fmt: skip
    variants = {"identified model": (ident.drive.gains, "prior from the fit above", fit_notes)}
    if not quick:
        variants["identified model, controller prior"] = (prior, "controller prior", notes)
    inertial: dict[str, dict[str, Any]] = {}
    inertial_est: dict[str, np.ndarray] = {}
    for label, (p_gains, p_name, p_notes) in variants.items():
        report, est_i = inertial_variant(
            train, robot, p_gains, p_notes, p_name, quick, rec, valid, quiet
        )
        inertial[label] = report
        if est_i is not None:
            inertial_est[label] = est_i
    ur_lag = estimate_clock_offset(
        rec.t[ok],
        np.linalg.norm(truth[ok], axis=1),
        rec.t[ok],
        np.linalg.norm((ur - ur_tare)[ok], axis=1),
        max_lag=0.3,
    )
    lag = -ur_lag.offset
    ur_shift = np.column_stack(
        [np.interp(rec.t + lag, rec.t, (ur - ur_tare)[:, j]) for j in range(3)]
    )
    shift_ok = ok & (rec.t + lag >= rec.t[0]) & (rec.t + lag <= rec.t[-1])

    rows: dict[str, dict[str, Any]] = {}
    for sel_name, sel in (("all", ok), ("contact", contact)):
        r: dict[str, Any] = {
            "forcesense (tared)": rmse((est - tare)[sel], truth[sel]),
            "UR log_tcp_force (tared)": rmse((ur - ur_tare)[sel], truth[sel]),
            "forcesense (as estimated)": rmse(est[sel], truth[sel]),
            "UR log_tcp_force (as logged)": rmse(ur[sel], truth[sel]),
        }
        for label, est_i in inertial_est.items():
            tare_i = np.asarray(inertial[label]["tare_N"])
            r[f"forcesense, {label} (tared)"] = rmse((est_i - tare_i)[sel], truth[sel])
            r[f"forcesense, {label} (as estimated)"] = rmse(est_i[sel], truth[sel])
        r["forcesense unfiltered (tared)"] = rmse((est_raw - raw_tare)[sel], truth[sel])
        if est3 is not None:
            r["forcesense 3 identified joints, exact (tared)"] = rmse(
                (est3 - est3[quiet].mean(axis=0))[sel], truth[sel]
            )
        s2 = sel & shift_ok
        r["UR log_tcp_force, its lag removed (tared)"] = rmse(ur_shift[s2], truth[s2])
        fit_ur = ft_world(frames["vs log_tcp_force"]["R_flange_sensor"])
        r["forcesense (tared), frame fitted to log_tcp_force"] = rmse(
            (est - tare)[sel], fit_ur[sel]
        )
        r["UR (tared), frame fitted to log_tcp_force"] = rmse((ur - ur_tare)[sel], fit_ur[sel])
        alt = ft_world(frames["vs forcesense"]["R_flange_sensor"])
        r["forcesense (tared), frame fitted to forcesense"] = rmse((est - tare)[sel], alt[sel])
        r["UR (tared), frame fitted to forcesense"] = rmse((ur - ur_tare)[sel], alt[sel])
        files_truth = ft_world(ft_mount.matrix.tolist(), ft_s_files)
        r["forcesense (tared), clock from start files only"] = rmse(
            (est - tare)[sel], files_truth[sel]
        )
        r["UR (tared), clock from start files only"] = rmse((ur - ur_tare)[sel], files_truth[sel])
        rows[sel_name] = r
    sigma = joint_sigma(rec, ident)
    return {
        "train": [d.name for d in train_dirs],
        "test": test_dir.name,
        "samples": int(ok.sum()),
        "contact_samples": int(contact.sum()),
        "gains": ident.drive.gains.tolist(),
        "gains_std": ident.gains_std.tolist(),
        "gain_source": gain_source,
        "controller_gains": [None if not np.isfinite(g) else float(g) for g in prior],
        "controller_gain_samples": prior_n,
        "controller_gains_from": prior_from,
        "coulomb": ident.drive.coulomb.tolist(),
        "joint_sigma_standstill": np.median(sigma, axis=0).tolist(),
        "no_contact_interval_s": [t0, t1],
        "contact_threshold_N": thr,
        "ft_bias": bias.tolist(),
        "forcesense_tare_N": tare.tolist(),
        "tau_ext_standstill_Nm": standstill_torque(rec, robot, ident, quiet).tolist(),
        "ur_tare_N": ur_tare.tolist(),
        "ft_repeated_rows": ft.report["repeated_rows"],
        "ft_rows": ft.report["rows"],
        "clock": {
            "offset_from_start_files_s": ft.offset,
            "start_files_resolution_s": files_resolution,
            "offset_cross_correlation_s": clock.offset,
            "refinement_s": clock.refinement,
            "offset_used_s": ft_offset,
            "used": "cross-correlation" if use_xcorr else "start files (refinement too large)",
            "correlation": clock.correlation,
            "ur_estimate_lag_s": lag,
            "ur_lag_correlation": ur_lag.correlation,
        },
        "frames": frames,
        "ft_mount": ft_mount.to_dict(),
        "inertial": inertial,
        "rmse": rows,
    }


def inertial_variant(
    train: list[Recording],
    robot: RobotModel,
    prior: np.ndarray,
    notes: dict[str, str],
    prior_name: str,
    quick: bool,
    rec: Recording,
    valid: np.ndarray,
    quiet: np.ndarray,
) -> tuple[dict[str, Any], np.ndarray | None]:
    """Identify with ``inertial=True``, build the identified model, estimate the TCP force.

    ``valid`` are the samples of the nominal estimate, ``quiet`` the no-contact interval (the
    tare). Returns the report and the (N, 3) force, or a report with the reason and None when
    the identification refuses (an ``ObservabilityError``).
    """
    t0 = time.perf_counter()
    try:
        ident, source = identify(
            train, robot, prior, quick, notes, inertial=True, prior_name=prior_name
        )
    except ObservabilityError as exc:
        return {"error": str(exc), "unobservable": list(exc.unobservable)}, None
    seconds = time.perf_counter() - t0
    base = ident.base_parameters
    if base is None:
        raise RuntimeError("the inertial identification returned no base parameters")
    for j, fit in enumerate(ident.joints):  # the scale joint: not refused, but its gain fixed
        if source[fit.name] == "identified" and ident.gains_std[j] == 0:
            source[fit.name] = f"scale reference: {base.scale_reference}"
    robot_id = identified_model(robot, ident)
    est, valid_id = tcp_force(rec, robot_id, ident)
    if not np.array_equal(valid_id, valid):
        raise RuntimeError("the identified model's estimate has other valid samples")
    head = rec.slice(0, min(len(rec), 500))
    check = np.max(np.abs(model_torque(head, robot_id, ident) - ident.model_torque(head, robot)))
    cons, nominal = inertial_consistency(robot_id), inertial_consistency(robot)
    test_eig = min(float(np.linalg.eigvalsh(robot_id.mass_matrix(q))[0]) for q in rec.q[::25])
    return {
        "identification_s": seconds,
        "gains": ident.drive.gains.tolist(),
        "gains_std": ident.gains_std.tolist(),
        "gain_source": source,
        "scale_reference": base.scale_reference,
        "coulomb": ident.drive.coulomb.tolist(),
        "fit_residual_rms": ident.residual_rms.tolist(),
        "base_parameters": len(base.names),
        "poorly_determined": len(base.poorly_determined),
        "condition_number": base.condition_number,
        "model_check_max_abs_Nm": float(check),
        "body_mass_kg": cons.mass.tolist(),
        "nominal_body_mass_kg": nominal.mass.tolist(),
        "pseudo_inertia_min_eig": cons.pseudo_inertia_min_eig.tolist(),
        "inconsistent_bodies": list(cons.inconsistent_bodies),
        "min_mass_eigenvalue_random": cons.mass_matrix_min_eig,
        "min_mass_eigenvalue_test": test_eig,
        "min_mass_eigenvalue_nominal": nominal.mass_matrix_min_eig,
        "tau_ext_standstill_Nm": standstill_torque(rec, robot_id, ident, quiet).tolist(),
        "tare_N": est[quiet].mean(axis=0).tolist(),
    }, est


def standstill_torque(
    rec: Recording, robot: RobotModel, ident: DriveIdentification, quiet: np.ndarray
) -> np.ndarray:
    """(nv,) mean τ_ext = RNEA − (k·i − τ_f) [N·m] on the no-contact interval (at standstill)."""
    tau_ext = model_torque(rec, robot, ident) - ident.predict_torque(rec)
    return np.asarray(tau_ext[quiet].mean(axis=0))


def _nm(x: list[float]) -> str:
    return " ".join(f"{v:+.2f}" for v in x)


def _print_inertial(label: str, it: dict[str, Any], coulomb: list[float]) -> None:
    """The identification behind one identified-model row (or why it failed)."""
    print(f"  {label}: identify_drive(..., inertial=True) on the same movements")
    if "error" in it:
        print(f"    refused: {it['error']}")
        return
    for (name, src), g in zip(it["gain_source"].items(), it["gains"], strict=True):
        print(f"    {name:<20} k = {g:6.2f} N·m/A  ({src.split(': gain undetermined')[0]})")
    print(
        f"    {it['base_parameters']} base parameters ({it['poorly_determined']} poorly "
        f"determined), condition number {it['condition_number']:.3g}; identified_model's "
        f"RNEA vs Y_B·β̂: {it['model_check_max_abs_Nm']:.1e} N·m"
    )
    print(
        f"    physically inconsistent bodies: {', '.join(it['inconsistent_bodies']) or 'none'}; "
        f"min eig M(q): {it['min_mass_eigenvalue_random']:.3g} kg·m² at random configurations, "
        f"{it['min_mass_eigenvalue_test']:.3g} on the test movement (nominal "
        f"{it['min_mass_eigenvalue_nominal']:.3g})"
    )
    print(f"    τ_ext at standstill before the push [N·m]: {_nm(it['tau_ext_standstill_Nm'])}")
    print(f"    its Coulomb levels [N·m]: {_nm(it['coulomb'])} (fit above: {_nm(coulomb)})")
    print(f"    tare (static offset) [N]: {_nm(it['tare_N'])}")


def _fmt(r: dict[str, Any]) -> str:
    return "".join(f"{x:>8.2f}" for x in [*r["axes"], r["vector"], r["magnitude"]])


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--data",
        type=Path,
        default=ROOT.parent / "shared" / "data",
        help="folder holding ur5_kkufieta/",
    )
    p.add_argument("--quick", action="store_true", help="use the small subsets in tests/data")
    p.add_argument("--seed", type=int, default=0, help="unused (the data are fixed)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    t_start = time.perf_counter()
    out: dict[str, Any] = {"benchmark": "real_ur5_force", "quick": args.quick}
    out.update(run(args.data, args.quick))
    out["seconds"] = time.perf_counter() - t_start
    if args.json:
        print(json.dumps(out, indent=1, default=lambda x: None))
        return out
    c, fr = out["clock"], out["frames"]["vs log_tcp_force"]
    print(f"UR5 TCP force from motor currents vs F/T sensor: {out['test']}")
    print(f"  drive identified on {', '.join(out['train'])}")
    for name, g, src in zip(out["gain_source"], out["gains"], out["gain_source"].values(),
                            strict=True):  # fmt: skip
        print(f"    {name:<20} k = {g:6.2f} N·m/A  ({src})")
    print(f"    τ_ext at standstill before the push [N·m]: {_nm(out['tau_ext_standstill_Nm'])}")
    for label, it in out["inertial"].items():
        _print_inertial(label, it, out["coulomb"])
    print(
        f"  F/T clock: start files {c['offset_from_start_files_s'] * 1e3:+.2f} ms "
        f"(resolution {c['start_files_resolution_s'] * 1e3:g} ms), cross-correlation "
        f"{c['offset_cross_correlation_s'] * 1e3:+.2f} ms (refinement "
        f"{c['refinement_s'] * 1e3:+.2f} ms, r = {c['correlation']:.3f}); used: {c['used']}; "
        f"UR estimate lags {c['ur_estimate_lag_s'] * 1e3:.0f} ms"
    )
    print(
        f"  no-contact interval {out['no_contact_interval_s'][0]:.2f}–"
        f"{out['no_contact_interval_s'][1]:.2f} s (F/T bias removed there, both estimates "
        f"tared there); F/T rows {out['ft_rows']}, repeated rows kept {out['ft_repeated_rows']}"
    )
    mnt = out["ft_mount"]
    print(
        f"  F/T mount (the mapping's, used as the truth): parent {mnt['parent']}, sign "
        f"{mnt['sign']:+d}, R_parent_sensor {mnt['rotation']}"
    )
    print(f"  F/T frame fitted on the test movement (diagnostic only, {fr['method']}):")
    if "estimate_alignment" in fr:
        print(f"    estimate_alignment: {fr['estimate_alignment']}")
        print(f"    nominal mounting: {fr['nominal']}, tilt {fr['tilt_from_nominal_deg']:.1f}°")
    print(
        f"    R_flange_sensor: rpy {np.round(fr['rpy_deg'], 1).tolist()}°, "
        f"angle {fr['angle_deg']:.1f}°"
    )
    print(f"    sign report: {fr['sign_report']['message']}")
    head = "".join(f"{h:>8}" for h in [*AXES, "|e|", "||F||"])
    width = max(52, *(len(k) for k in out["rmse"]["all"]))
    for sel in ("all", "contact"):
        n = out["samples"] if sel == "all" else out["contact_samples"]
        print(
            f"\n  RMSE vs F/T [N], {sel} samples ({n}), base_link axes {' ' * (width - 52)}{head}"
        )
        for label, r in out["rmse"][sel].items():
            print(f"    {label:<{width}}{_fmt(r)}")
    print(f"\n({out['seconds']:.1f} s)")
    return out


if __name__ == "__main__":
    main()

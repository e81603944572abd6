"""What the robot felt, in one Rerun file: :func:`write_rrd`.

The ``.rrd`` file holds (entity paths in :data:`ENTITY_PATHS`; the 3-D scene is in world
coordinates, z up, metres):

* ``world/robot/<link>``: each link's collision mesh (``Mesh3D``, static, in the link frame)
  and its pose T_world_link (``Transform3D``: translation, quaternion) at ``transform_rate``
  [Hz] on the ``time`` timeline, so the meshes move with q;
* ``world/contacts/true/<k>_<link>``: the true force of each simulated contact
  (:class:`~forcesense.recording.ContactTruth`) as an arrow (``Arrows3D``) from its point,
  ``force_scale`` [m/N] long per newton, while the contact is active;
* ``world/contacts/estimated``: the monitor's contact force (``MonitorLog.wrench``) as an arrow
  at its point (``wrench_point``) while a collision is detected (without a detector: while the
  estimate is valid);
* ``world/contacts/localized/event<i>``: each detected event's localized contact (the
  detector's :class:`~forcesense.sensorless.contact.localization.ContactLocalization`): the point
  (``Points3D``, moving with its link) and the force (``Arrows3D``) from onset to release;
* ``timeseries/...``: every signal as ``Scalars``, one entity per signal with one scalar per
  joint or axis and row, named by ``SeriesLines``: joint positions, measured torques, τ_ext
  estimated and true, the estimate's std, the monitor's wrench, the reference wrench, the F/T
  sensor, the true contact forces, the detection level and flag;
* ``events``: a ``TextLog`` line at each detection and release.

Times are the recording's time stamps t [s] as durations on the ``time`` timeline. Series
are sent column-wise (``send_columns``), so 60 s at 1 kHz writes in about a second. The file
is written to a temporary name beside ``path`` and renamed when complete: a failure leaves no
partial file (and any previous file intact). No viewer is needed; open the file with
``rerun FILE.rrd``, or read it back with ``rerun.chunk.RrdReader(FILE).stream()``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.recording import Recording
from forcesense.robot.model import RobotModel
from forcesense.sensorless.events.monitor import MonitorLog
from forcesense.viz.report import WRENCH_AXES, check_log, reference_series
from forcesense.viz.rerun_io import TIMELINE, RrdWriter, load_rerun, rrd_stream, vertex_normals

__all__ = ["ENTITY_PATHS", "TIMELINE", "write_rrd"]

ENTITY_PATHS: Mapping[str, str] = MappingProxyType(
    {
        "links": "world/robot",
        "true_contacts": "world/contacts/true",
        "estimated_contact": "world/contacts/estimated",
        "localized": "world/contacts/localized",
        "q": "timeseries/q",
        "tau": "timeseries/tau",
        "tau_ext_estimated": "timeseries/tau_ext/estimated",
        "tau_ext_std": "timeseries/tau_ext/std",
        "tau_ext_true": "timeseries/tau_ext/true",
        "wrench_estimated": "timeseries/wrench/estimated",
        "wrench_reference": "timeseries/wrench/reference",
        "ft_sensor": "timeseries/ft_sensor",
        "contact_force_true": "timeseries/contacts/true",
        "level": "timeseries/detection/level",
        "detected": "timeseries/detection/detected",
        "events": "events",
    }
)
_MESH_COLOR = (205, 208, 215, 255)
_TRUE_COLOR = (40, 170, 60, 255)
_EST_COLOR = (230, 90, 20, 255)
_LOC_COLOR = (30, 110, 230, 255)


def _positive(value: float, name: str, unit: str) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    if not (ok and math.isfinite(value) and value > 0):
        raise InputError(f"{name} must be a positive number [{unit}], got {value!r}", field=name)
    return float(value)


def _decimate(t: FloatArray, rate: float) -> np.ndarray:
    """Indices of the first sample in each 1/rate bin of t (all samples when slower)."""
    bins = np.floor((t - t[0]) * rate).astype(np.int64)
    return np.flatnonzero(np.diff(bins, prepend=bins[0] - 1) > 0)


class _Poses:
    """World poses of the links needed, at the decimated samples."""

    def __init__(self, robot: RobotModel, q: FloatArray, links: Iterable[str]) -> None:
        self.links = list(dict.fromkeys(links))
        ids = [robot.frame_id(link) for link in self.links]
        data = robot.model.createData()
        k, m = len(q), len(ids)
        self.R = np.empty((m, k, 3, 3))
        self.p = np.empty((m, k, 3))
        for i, qi in enumerate(q):
            pin.framesForwardKinematics(robot.model, data, qi)
            for j, fid in enumerate(ids):
                placement = data.oMf[fid]
                self.R[j, i] = placement.rotation
                self.p[j, i] = placement.translation
        self._index = {link: j for j, link in enumerate(self.links)}

    def point(self, link: str, point_in_link: FloatArray) -> FloatArray:
        """(K, 3) world position of a point given per sample (K, 3) or fixed (3,) [m]."""
        j = self._index[link]
        if point_in_link.ndim == 1:
            return self.p[j] + self.R[j] @ point_in_link
        return self.p[j] + np.einsum("kab,kb->ka", self.R[j], point_in_link)

    def quaternions(self, link: str) -> FloatArray:
        """(K, 4) [x, y, z, w] of the link's rotation (Rerun's order too), w ≥ 0."""
        from scipy.spatial.transform import Rotation

        q = Rotation.from_matrix(self.R[self._index[link]]).as_quat()
        q[q[:, 3] < 0] *= -1.0
        return np.asarray(q)


def _wrench_point(
    robot: RobotModel, value: tuple[str, ArrayLike] | None
) -> tuple[str, FloatArray] | None:
    if value is None:
        return None
    try:
        link, point = value
    except (TypeError, ValueError):
        raise InputError(
            "wrench_point must be (link, point_in_link [m]), e.g. (est.link, est.point_in_link) "
            "of the ContactWrenchEstimator",
            field="wrench_point",
        ) from None
    robot.frame_id(str(link))
    return str(link), as_float_array(point, "wrench_point", shape=(3,))


def write_rrd(
    path: str | os.PathLike[str],
    robot: RobotModel,
    recording: Recording,
    *,
    log: MonitorLog | None = None,
    reference_wrench: ArrayLike | None = None,
    wrench_point: tuple[str, ArrayLike] | None = None,
    transform_rate: float = 50.0,
    force_scale: float = 0.01,
    meshes: bool = True,
    application_id: str = "forcesense",
    recording_name: str | None = None,
) -> Path:
    """Write the recording (and the monitor's estimates) as a Rerun ``.rrd`` file, atomically.

    See the module docstring for what the file holds and where.

    Args:
        path: the ``.rrd`` file (folders are created).
        robot: the robot model (with its meshes) the recording is of.
        recording: the samples; its joints are matched to the robot's by name.
        log: ``ContactMonitor.run(recording)``, or None (then only the recording is written).
        reference_wrench: (N, 6) or (N, 3) reference for the log's wrench (same point, world
            axes) [N, N·m], NaN where missing.
        wrench_point: (link, point_in_link [m]) where the log's wrench acts (the
            ContactWrenchEstimator's ``link`` and ``point_in_link``); None: no arrow for it
            (its series are still written).
        transform_rate: rate of the link poses and arrows [Hz] (the series keep every sample).
        force_scale: arrow length per force [m/N].
        meshes: log the link meshes (False: poses only, for a model without meshes).
        application_id: Rerun's application id.
        recording_name: a name shown in the viewer (default: the robot and the duration).

    Returns:
        The path written.

    Raises:
        InputError / ShapeError: a log of another recording (other length, time stamps or
            joints), joints missing from the recording, a reference of the wrong shape, an
            unknown link, non-positive rates or scales; MissingDependencyError: rerun-sdk is
            not installed; ForcesenseError: Rerun is disabled (``RERUN=off``).
    """
    rr = load_rerun()
    if not isinstance(robot, RobotModel):
        raise InputError(f"robot must be a RobotModel, got {type(robot).__name__}", field="robot")
    check_log(recording, log)
    rate = _positive(transform_rate, "transform_rate", "Hz")
    scale = _positive(force_scale, "force_scale", "m/N")
    rec = recording if recording.joint_names == robot.joint_names else recording.reordered(
        robot.joint_names)  # fmt: skip
    n = len(rec)
    ref = reference_series(reference_wrench, "reference_wrench", n, (3, 6))
    at = _wrench_point(robot, wrench_point)
    link_meshes = robot.link_meshes if meshes else {}
    target = Path(path)
    with rrd_stream(rr, target, application_id) as stream:
        w = RrdWriter(rr, stream, rec.t)
        name = recording_name or f"{rec.robot or robot.name}, {rec.duration:.3g} s"
        stream.send_recording_name(name)
        _write_scene(w, robot, rec, log, at, link_meshes, rate, scale)
        _write_series(w, rec, log, ref)
    return target


def _write_scene(
    w: RrdWriter,
    robot: RobotModel,
    rec: Recording,
    log: MonitorLog | None,
    at: tuple[str, FloatArray] | None,
    link_meshes: dict[str, Any],
    rate: float,
    scale: float,
) -> None:
    rr = w.rr
    idx = _decimate(rec.t, rate)
    t_dec = rec.t[idx]
    events = () if log is None else log.events
    located = [e for e in events if e.isolation.localization is not None]
    links = [*link_meshes, *(c.link for c in rec.contacts)]
    links += [at[0]] if at is not None else []
    links += [e.isolation.localization.link for e in located]  # type: ignore[union-attr]
    if not link_meshes:
        links += list(robot.link_names)
    poses = _Poses(robot, rec.q[idx], links)
    w.static("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    root = ENTITY_PATHS["links"]
    for link in link_meshes or robot.link_names:
        entity = f"{root}/{link}"
        mesh = link_meshes.get(link)
        if mesh is not None:
            v = np.asarray(mesh.vertices, dtype=np.float32)
            w.static(entity, rr.Mesh3D(
                vertex_positions=v, triangle_indices=np.asarray(mesh.faces, dtype=np.uint32),
                vertex_normals=vertex_normals(np.asarray(mesh.vertices), np.asarray(mesh.faces))
                .astype(np.float32), albedo_factor=_MESH_COLOR,
            ))  # fmt: skip
        j = poses._index[link]
        w.columns(entity, idx, rr.Transform3D.columns(
            translation=poses.p[j].astype(np.float32), quaternion=poses.quaternions(link)
            .astype(np.float32)))  # fmt: skip
    for k, c in enumerate(rec.contacts):
        on = np.asarray(c.active, dtype=bool)[idx]
        pil = np.nan_to_num(np.asarray(c.point_in_link)[idx])
        f = np.asarray(c.force_in_world)[idx]
        on &= np.all(np.isfinite(f), axis=1) & np.all(
            np.isfinite(np.asarray(c.point_in_link)[idx]), axis=1
        )
        w.arrows(f"{ENTITY_PATHS['true_contacts']}/{k}_{c.link}", idx, on,
                 poses.point(c.link, pil), np.nan_to_num(f) * scale, _TRUE_COLOR,
                 label=f"true {c.link}")  # fmt: skip
    if log is not None and log.wrench is not None and at is not None:
        f = np.asarray(log.wrench)[idx, :3]
        active = log.detected if log.detected is not None else log.wrench_valid
        on = np.all(np.isfinite(f), axis=1)
        if active is not None:
            on &= np.asarray(active, dtype=bool)[idx]
        w.arrows(ENTITY_PATHS["estimated_contact"], idx, on, poses.point(at[0], at[1]),
                 np.nan_to_num(f) * scale, _EST_COLOR, label=f"estimated {at[0]}")  # fmt: skip
    t_end = float(rec.t[-1])
    for e in located:
        loc = e.isolation.localization
        if loc is None:
            continue
        stop = t_end if e.released_at is None else float(e.released_at)
        on = (t_dec >= e.onset) & (t_dec <= stop)
        p = poses.point(loc.link, np.asarray(loc.point_in_link, dtype=np.float64))
        entity = f"{ENTITY_PATHS['localized']}/event{e.index}"
        force = np.broadcast_to(np.asarray(loc.force_in_world) * scale, p.shape)
        w.points(entity, idx, on, p, _LOC_COLOR, radius=0.01)
        w.arrows(entity, idx, on, p, np.ascontiguousarray(force), _LOC_COLOR,
                 label=f"#{e.index} {loc.link}")  # fmt: skip


def _write_series(w: RrdWriter, rec: Recording, log: MonitorLog | None,
                  ref: FloatArray | None) -> None:  # fmt: skip
    joints = list(rec.joint_names)
    w.scalars(ENTITY_PATHS["q"], rec.q, joints)
    if rec.tau is not None:
        w.scalars(ENTITY_PATHS["tau"], rec.tau, joints)
    if rec.tau_ext is not None:
        w.scalars(ENTITY_PATHS["tau_ext_true"], rec.tau_ext, joints)
    if rec.wrench is not None:
        w.scalars(ENTITY_PATHS["ft_sensor"], rec.wrench, WRENCH_AXES)
    for k, c in enumerate(rec.contacts):
        f = np.where(np.asarray(c.active, dtype=bool)[:, None], c.force_in_world, 0.0)
        w.scalars(f"{ENTITY_PATHS['contact_force_true']}/{k}_{c.link}", f, WRENCH_AXES[:3])
    if log is not None:
        est = log.estimates
        order = [est.joint_names.index(j) for j in joints]
        w.scalars(ENTITY_PATHS["tau_ext_estimated"], np.asarray(est.tau_ext)[:, order], joints)
        if est.std is not None:
            w.scalars(ENTITY_PATHS["tau_ext_std"], np.asarray(est.std)[:, order], joints)
        if log.wrench is not None:
            w.scalars(ENTITY_PATHS["wrench_estimated"], log.wrench, WRENCH_AXES)
        if log.level is not None:
            w.scalars(ENTITY_PATHS["level"], log.level, ["max |τ̂|/θ"])
        if log.detected is not None:
            w.scalars(ENTITY_PATHS["detected"], np.asarray(log.detected, dtype=np.float64),
                      ["detected"])  # fmt: skip
        for e in log.events:
            iso = e.isolation
            cand = ", ".join(iso.candidates)
            w.text(ENTITY_PATHS["events"], float(e.detected_at),
                   f"collision #{e.index} detected on {iso.link} (candidates {cand}); onset "
                   f"{e.onset:.3f} s, latency {e.latency * 1e3:.1f} ms", "WARN")  # fmt: skip
            if e.released_at is not None:
                w.text(ENTITY_PATHS["events"], float(e.released_at),
                       f"collision #{e.index} released", "INFO")  # fmt: skip
    if ref is not None:
        w.scalars(ENTITY_PATHS["wrench_reference"], ref, WRENCH_AXES[: ref.shape[1]])

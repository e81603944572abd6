"""``forcesense estimate``'s references: the F/T mount, the controller's estimate, the error table.

A recording's F/T reading is compared, never skipped: its frame must be a frame of the robot's
URDF (a mapping's ``[mounts.<stream>]`` or ``--ft-mount`` puts it there), else the command stops
naming the fix, unless ``--no-reference``. The scoring is
:func:`forcesense.sensorless.reference.force_error_table` (bias from the reference's own quiet
interval), with the log's ``tcp_wrench`` (the controller's own estimate) beside forcesense.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.errors import InputError
from forcesense.recording import Recording

__all__ = ["add_reference_options", "checked_reference", "reference_lines", "reference_table"]


def add_reference_options(p: Any) -> None:
    """``--ft-mount`` and ``--no-reference``."""
    p.add_argument(
        "--ft-mount",
        metavar="MOUNT",
        help="where the F/T reference sits: 'parent=tool0 [rotation=r11,...,r33] "
        "[translation=x,y,z] [sign=-1]' (R_parent_sensor, det ±1; sign -1: it reads the "
        "reaction); instead of a mapping's [mounts.<stream>]",
    )
    p.add_argument("--no-reference", action="store_true",
                   help="do not compare with the recording's F/T reading")  # fmt: skip


def checked_reference(args: argparse.Namespace, rec: Recording, robot: Any) -> Recording:
    """``rec`` with ``--ft-mount`` applied; refuses a reference that cannot be compared."""
    from forcesense.io.logs.mount import mount_recording, parse_mount

    if args.ft_mount is not None:
        if rec.wrench is None:
            raise InputError("--ft-mount: the recording has no F/T reading", field="--ft-mount")
        if "ft_mount" in rec.metadata:
            raise InputError("--ft-mount: the mapping already mounts the F/T stream "
                             f"({rec.metadata['ft_mount']}); drop one of the two",
                             field="--ft-mount")  # fmt: skip
        rec = mount_recording(rec, parse_mount(args.ft_mount))
    if rec.wrench is None or args.no_reference or set(robot.joint_names) - set(rec.joint_names):
        return rec  # (another robot's recording: replay names the joints)
    if not rec.ft_frame or not robot.model.existFrame(rec.ft_frame):
        raise InputError(
            f"the F/T reading is in frame {rec.ft_frame!r}, which is no frame of {robot.name}'s "
            "URDF, so it cannot be compared: give its mount (parent frame, rotation, sign) "
            "with --ft-mount 'parent=tool0 ...' or a [mounts.<stream>] table in the mapping, "
            "or pass --no-reference",
            field="ft_frame",
        )
    return rec


def _rotations(robot: Any, q: np.ndarray, frame: str) -> np.ndarray:
    return np.stack([robot.frame_pose(qk, frame)[:3, :3] for qk in q])


def reference_table(args: argparse.Namespace, path: Path, rec: Recording, robot: Any,
                    log: Any) -> tuple[dict[str, Any] | None, dict[str, Any]]:  # fmt: skip
    """The error table (or None) and the report's series (``reference``, ``controller``)."""
    from forcesense.sensorless.reference import force_error_table

    if rec.wrench is None or args.no_reference or log.wrench is None:
        return None, {}
    ctrl_world = None
    if args.mapping is not None and not path.suffix == ".npz":
        try:
            from forcesense.io.logs.controller import controller_wrench

            got = controller_wrench(path, args.mapping, rec.t)
        except InputError:
            got = None  # not a CSV log mapping (a bag, a dataset reader)
        if got is not None:
            w, frame = got
            if not robot.model.existFrame(frame):
                raise InputError(f"the controller's wrench is in frame {frame!r}, no frame of "
                                 f"{robot.name}'s URDF: fix its [mounts.<stream>] parent",
                                 field="mounts")  # fmt: skip
            R = _rotations(robot, rec.q, frame)
            ctrl_world = np.einsum("nij,nj->ni", R, w[:, :3])
    R_ref = _rotations(robot, rec.q, str(rec.ft_frame))
    est = np.asarray(log.wrench)[:, :3]
    valid = np.asarray(log.estimates.valid)
    table = force_error_table(rec.t, est, valid, np.asarray(rec.wrench)[:, :3], R_ref,
                              controller_world=ctrl_world)  # fmt: skip
    bias = np.asarray(table["bias_N"])
    tare = np.asarray(table["errors"]["forcesense"]["tare_N"])
    truth = np.einsum("nij,nj->ni", R_ref, np.asarray(rec.wrench)[:, :3] - bias)
    series: dict[str, Any] = {"reference": np.where(valid[:, None], truth + tare, np.nan)}
    if ctrl_world is not None:
        ctare = np.asarray(table["errors"]["controller"]["tare_N"])
        series["controller"] = ctrl_world - ctare + tare
    return table, series


def reference_lines(table: dict[str, Any]) -> list[str]:
    """The printed error table."""
    q0, q1 = table["quiet_interval_s"]
    n = table["samples"]
    lines = [f"  force vs F/T [N], world axes; F/T bias from {q0:.2f}–{q1:.2f} s (no contact), "
             f"contact |F| > {table['contact_threshold_N']:.2f} N: {n['contact']} of {n['all']} "
             "samples"]  # fmt: skip
    lines.append(f"  {'':<34}{'Fx':>8}{'Fy':>8}{'Fz':>8}{'|e|':>8}")
    for name, rows in table["errors"].items():
        for kind in ("tared", "as_estimated"):
            for sel in ("contact", "all"):
                r = rows[kind][sel]
                label = f"{name} ({kind.replace('_', ' ')}, {sel})"
                lines.append(f"  {label:<34}" + "".join(f"{v:>8.3f}" for v in r["axes"])
                             + f"{r['norm']:>8.3f}")  # fmt: skip
    if table.get("reference_constant"):
        lines.append("  (the F/T reading never changes: the sensor is absent or unloaded; the "
                     "errors are the estimates' phantom force)")  # fmt: skip
    if "ratio" in table:
        r = table["ratio"]
        lines.append(
            f"  forcesense / controller |e|: tared {r['tared']['contact']:.2f} (contact)"
            f", {r['tared']['all']:.2f} (all); as estimated "
            f"{r['as_estimated']['contact']:.2f}, {r['as_estimated']['all']:.2f}"
        )
    return lines

"""Loaders for two public free-space robot datasets, as :class:`~forcesense.recording.Recording`.

* :func:`load_ur5_kkufieta`: a Universal Robots UR5 (CB2, 2013) logged at 125 Hz by
  K. Kufieta (github.com/kkufieta/ur5_modeling_force_estimate, Apache-2.0). One folder per
  movement holds headerless CSVs, column 0 time [s] then one value per joint: ``log_q_actual``
  [rad], ``log_qd_actual`` [rad/s], ``log_i_actual`` motor currents [A], ``log_m_target``
  target joint torques [N·m]. Real-data care: a file may end in a line cut off mid-way (a
  last line without a newline is dropped even when it parses, since its last number may be
  cut), and the logs of one movement have different row counts and, in some movements,
  time stamps a few µs apart: they are joined on time (nearest stamp within a quarter of
  the sample interval).
* :func:`load_panda_cognetti`: a Franka Emika Panda on an exciting trajectory at about 1 kHz
  by C. Gaz, M. Cognetti et al. (github.com/marcocognetti/FrankaEmikaPandaDynModel, GPL-3.0).
  Text files with one value per line: ``exciting_traj_positions.txt`` [rad],
  ``exciting_traj_velocity.txt`` [rad/s], ``exciting_traj_torques.txt`` measured joint
  torques [N·m] (7 values per sample, joint order) and ``exciting_traj_time.txt`` [s] (one
  value per sample; 7 identical values per sample are accepted too).

* :func:`load_panda_pad`: a 12 × 14 cm pad on a Franka Emika Panda's flange over an ATI Gamma
  F/T sensor, logged at 80 Hz by GitHub user rayangdn (github.com/rayangdn/virtual_tactile_pad,
  Apache-2.0), into a :class:`PandaPadRecording` (τ_ext, Jacobian, ATI wrench, contact points).

The first two return joint columns named as the bundled robots (``load_robot("ur5")``,
``load_robot("panda")``), and record their sources, row counts and dropped lines in
``Recording.metadata``. Units are SI already; nothing is converted.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.recording import Recording, RecordingError, check_timestamps

__all__ = [
    "PANDA_JOINTS",
    "UR5_JOINTS",
    "PandaPadRecording",
    "load_panda_cognetti",
    "load_panda_pad",
    "load_ur5_kkufieta",
]

UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
PANDA_JOINTS = tuple(f"panda_joint{k}" for k in range(1, 8))
_UR5_LOGS = {
    "q": "log_q_actual",
    "dq": "log_qd_actual",
    "current": "log_i_actual",
    "tau_cmd": "log_m_target",
}
_MAX_BAD_FRACTION = 0.01


def _read_lines(path: Path) -> tuple[list[str], bool]:
    """Lines of a text file and whether its last line was cut off (no final newline)."""
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(f"cannot read {path}: {exc}", field=str(path)) from None
    lines = text.split("\n")
    truncated = not text.endswith("\n") and bool(lines[-1].strip())
    if truncated or not lines[-1].strip():
        lines = lines[:-1]
    return [ln for ln in lines if ln.strip()], truncated


def read_ur_log(
    path: str | os.PathLike[str], n_values: int = 6
) -> tuple[FloatArray, dict[str, Any]]:
    """Read one headerless UR log CSV: (rows, 1 + n_values) array and a report.

    A cut-off last line is dropped; other malformed lines are dropped and counted, and more
    than 1 % of them is an error.

    Raises:
        RecordingError: unreadable file, too many malformed lines, bad time stamps.
    """
    p = Path(path)
    lines, truncated = _read_lines(p)
    rows, bad = [], []
    for k, line in enumerate(lines):
        parts = line.split(",")
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            vals = []
        if len(vals) != n_values + 1 or not np.all(np.isfinite(vals)):
            bad.append(k + 1)
            continue
        rows.append(vals)
    if not rows:
        raise RecordingError(f"{p} holds no rows of 1 + {n_values} numbers", field=str(p))
    if len(bad) > _MAX_BAD_FRACTION * len(lines):
        raise RecordingError(
            f"{p}: {len(bad)} of {len(lines)} lines are malformed (first at "
            f"line {bad[0]}); is this a UR log with time + {n_values} "
            "values per line?",
            field=str(p),
        )
    arr = np.array(rows)
    check_timestamps(arr[:, 0], name=f"time column of {p.name}")
    return arr, {
        "file": p.name,
        "rows": len(arr),
        "truncated_last_line": truncated,
        "malformed_lines": bad,
    }


def _join_on_time(t_ref: FloatArray, t: FloatArray, tol: float) -> np.ndarray:
    """Index into t of the stamp nearest each t_ref, −1 where none lies within tol."""
    idx = np.clip(np.searchsorted(t, t_ref), 1, len(t) - 1)
    left, right = t[idx - 1], t[idx]
    pick = np.where(np.abs(t_ref - left) <= np.abs(right - t_ref), idx - 1, idx)
    return np.where(np.abs(t[pick] - t_ref) <= tol, pick, -1)


def load_ur5_kkufieta(
    folder: str | os.PathLike[str], *, current: bool = True, target_torque: bool = True
) -> Recording:
    """Load one movement folder of the kkufieta UR5 dataset (see the module docstring).

    Args:
        folder: e.g. ``.../ur5_kkufieta/Movement_No1``.
        current: read ``log_i_actual.csv`` into ``Recording.current`` [A].
        target_torque: read ``log_m_target.csv`` into ``Recording.tau_cmd`` [N·m].

    Returns:
        The samples whose time stamp appears in every log read (q_actual's stamps), robot
        ``"ur5"``.

    Raises:
        RecordingError: missing folder or file, malformed logs, logs that share no time span.
    """
    base = Path(folder)
    if not base.is_dir():
        raise RecordingError(
            f"{base} is not a folder (give one Movement_* folder of the UR5 dataset)",
            field="folder",
        )
    wanted = ["q", "dq"] + (["current"] if current else []) + (["tau_cmd"] if target_torque else [])
    logs: dict[str, FloatArray] = {}
    reports = []
    for key in wanted:
        path = base / f"{_UR5_LOGS[key]}.csv"
        if not path.is_file():
            raise RecordingError(
                f"{path} is missing; a UR5 movement folder needs "
                f"{', '.join(_UR5_LOGS[k] + '.csv' for k in wanted)}",
                field=str(path),
            )
        logs[key], rep = read_ur_log(path)
        reports.append(rep)
    t_ref = logs["q"][:, 0]
    tol = 0.25 * float(np.median(np.diff(t_ref)))
    keep = np.ones(len(t_ref), bool)
    picks = {}
    for key in wanted:
        picks[key] = _join_on_time(t_ref, logs[key][:, 0], tol)
        keep &= picks[key] >= 0
    if keep.sum() < 2:
        raise RecordingError(f"the logs in {base} share no common time stamps", field="t")
    fields = {key: logs[key][picks[key][keep], 1:] for key in wanted}
    meta = {
        "source": "kkufieta/ur5_modeling_force_estimate",
        "license": "Apache-2.0",
        "movement": base.name,
        "logs": reports,
        "joined_rows": int(keep.sum()),
        "join_tolerance_s": tol,
    }
    return Recording(
        t_ref[keep],
        UR5_JOINTS,
        fields["q"],
        fields["dq"],
        current=fields.get("current"),
        tau_cmd=fields.get("tau_cmd"),
        robot="ur5",
        metadata=meta,
    )


def _read_column(path: Path) -> tuple[FloatArray, dict[str, Any]]:
    if not path.is_file():
        raise RecordingError(
            f"{path} is missing (the Panda dataset needs "
            "exciting_traj_{positions,velocity,torques,time}.txt)",
            field=str(path),
        )
    lines, truncated = _read_lines(path)
    try:
        vals = np.array([float(x) for x in lines])
    except ValueError as exc:
        raise RecordingError(f"{path}: not one number per line ({exc})", field=str(path)) from None
    if not np.all(np.isfinite(vals)):
        raise RecordingError(f"{path} holds NaN/Inf", field=str(path))
    return vals, {"file": path.name, "values": len(vals), "truncated_last_line": truncated}


def load_panda_cognetti(folder: str | os.PathLike[str]) -> Recording:
    """Load the Panda exciting-trajectory dataset (see the module docstring).

    Returns:
        t, q, dq and the measured torques in ``tau``, robot ``"panda"``. An incomplete last
        sample (a value count not a multiple of 7) is dropped, and the files are cut to the
        shortest.

    Raises:
        RecordingError: missing files, non-numeric lines, bad time stamps.
    """
    base = Path(folder)
    arrays, reports = {}, []
    for key in ("positions", "velocity", "torques"):
        vals, rep = _read_column(base / f"exciting_traj_{key}.txt")
        n = len(vals) // 7
        rep["dropped_values"] = len(vals) - 7 * n
        arrays[key] = vals[: 7 * n].reshape(n, 7)
        reports.append(rep)
    t, rep = _read_column(base / "exciting_traj_time.txt")
    reports.append(rep)
    n = min(len(a) for a in arrays.values())
    if len(t) >= 7 * n and n > 1 and np.all(t[: 7 * n].reshape(n, 7) == t[: 7 * n : 7, None]):
        t = t[::7]  # seven copies of each stamp
    n = min(n, len(t))
    if n < 2:
        raise RecordingError(f"{base}: fewer than 2 complete samples", field=str(base))
    t = t[:n]
    check_timestamps(t, name="exciting_traj_time.txt")
    meta = {
        "source": "marcocognetti/FrankaEmikaPandaDynModel",
        "license": "GPL-3.0",
        "files": reports,
        "samples": n,
    }
    return Recording(
        t,
        PANDA_JOINTS,
        arrays["positions"][:n],
        arrays["velocity"][:n],
        tau=arrays["torques"][:n],
        robot="panda",
        metadata=meta,
    )


# ------------------------------------------------------------------------------ Panda pad
def _xyz(prefix: str) -> list[str]:
    return [f"{prefix}_{a}" for a in "xyz"]


_PAD_ATI_POINT = _xyz("ft")
_PAD_ATI_WRENCH = _xyz("ft_wrench_force") + _xyz("ft_wrench_torque")
_PAD_PANDA_POINT = _xyz("panda")
_PAD_PANDA_WRENCH = _xyz("panda_wrench_force") + _xyz("panda_wrench_torque")
_PAD_RAW_POINT = _xyz("raw_contact")
_PAD_TAU = [f"tau_ext_{i}" for i in range(7)]
_PAD_JAC = [f"jacobian_{i}_{j}" for i in range(6) for j in range(7)]
_PAD_REQUIRED = ["timestamp", *_PAD_ATI_POINT, *_PAD_ATI_WRENCH, *_PAD_TAU, *_PAD_JAC]


@dataclass(frozen=True)
class PandaPadRecording:
    """One CSV of the rayangdn tactile-pad dataset (see :func:`load_panda_pad`).

    ``N`` samples at about 80 Hz (the logger writes the latest message of each topic every
    12.5 ms, so columns from different topics may be one or two messages apart). Frames: the
    *sensor frame* is pinocchio's frame ``ati_net_gamma`` (the ATI sensor on the flange); the
    *pad frame* has its origin at the pad's front-left corner, z = 0 on the pad's surface, the
    pad covering 0 ≤ x ≤ 0.12 m, 0 ≤ y ≤ 0.14 m. The original software maps sensor-frame
    vectors to "pad axes" by ``T`` = (x, y, z) → (x, z, −y) (for forces and torques alike),
    puts the sensor at (0.06, 0.142, −0.008) m in those axes and mirrors x (x → 0.12 − x)
    to get pad coordinates (``config.yaml``, ``ft_process_node.py``, ``panda_process_node.py``).

    Attributes:
        t: time stamps [s] (ROS time, Unix epoch), (N,).
        tau_ext: libfranka's ``tau_ext_hat_filtered`` [N·m], (N, 7), joint order 1…7
            (the pad's 0.7 kg is the configured end-effector load, so it is compensated).
        jacobian: pinocchio frame Jacobian of ``ati_net_gamma`` in its LOCAL frame, (N, 6, 7),
            rows linear [m/rad] then angular [rad/rad]; so W = pinv(Jᵀ)·τ_ext is the wrench at
            the sensor's origin in the sensor frame.
        ati_wrench: the ATI wrench after the original software's static tare, in pad axes at
            the sensor's origin, (N, 6): force [N], torque [N·m].
        ati_contact: the contact point the original software computed from the ATI wrench
            (plane ∩ line of action), pad frame [m], (N, 3); (0, 0, 0) where |f| < 0.5 N.
        panda_wrench: the original software's τ_ext wrench, T·pinv(Jᵀ)·τ_ext, then corrected
            by a learned residual network (in some versions), pad axes [N, N·m], (N, 6), or
            None where the file has no Panda columns.
        panda_contact: the contact point from ``panda_wrench`` [m], (N, 3), or None.
        raw_contact: the contact point from the uncorrected T·pinv(Jᵀ)·τ_ext [m], (N, 3), or
            None.
        metadata: source file, row count, license.
    """

    t: FloatArray
    tau_ext: FloatArray
    jacobian: FloatArray
    ati_wrench: FloatArray
    ati_contact: FloatArray
    panda_wrench: FloatArray | None = None
    panda_contact: FloatArray | None = None
    raw_contact: FloatArray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)


def load_panda_pad(path: str | os.PathLike[str]) -> PandaPadRecording:
    """Load one CSV (``data_pos_*.csv``) of the rayangdn tactile-pad dataset.

    The file has a header row; the columns read are ``timestamp``, ``ft_x…z``,
    ``ft_wrench_force_*``, ``ft_wrench_torque_*``, ``tau_ext_0…6``, ``jacobian_i_j``
    (row-major 6 × 7) and, when present, ``panda_*``, ``panda_wrench_*``, ``raw_contact_*``.
    Units are SI already; nothing is converted. See :class:`PandaPadRecording`.

    Raises:
        RecordingError: unreadable file, a required column missing (its name in ``field``),
            non-numeric or non-finite values, ragged rows, bad time stamps.
    """
    p = Path(path)
    lines, truncated = _read_lines(p)
    if not lines:
        raise RecordingError(f"{p} is empty", field=str(p))
    header = [h.strip() for h in lines[0].split(",")]
    missing = [c for c in _PAD_REQUIRED if c not in header]
    if missing:
        raise RecordingError(
            f"{p.name} lacks the column(s) {', '.join(missing[:6])}"
            + (f" and {len(missing) - 6} more" if len(missing) > 6 else "")
            + " (a tactile-pad file with ATI and Panda columns, such as data_pos_1.csv, "
            "is needed)",
            field=missing[0],
        )
    body = lines[1:-1] if truncated else lines[1:]
    try:
        rows = [[float(x) for x in ln.split(",")] for ln in body]
    except ValueError as exc:
        raise RecordingError(f"{p}: a non-numeric value ({exc})", field=str(p)) from None
    if not rows:
        raise RecordingError(f"{p} holds no data rows", field=str(p))
    bad = [k + 2 for k, r in enumerate(rows) if len(r) != len(header)]
    if bad:
        raise RecordingError(
            f"{p}: line {bad[0]} has not {len(header)} values ({len(bad)} such lines)",
            field=str(p),
        )
    arr = np.array(rows)
    col = {name: k for k, name in enumerate(header)}

    def take(names: list[str]) -> FloatArray:
        out = arr[:, [col[n] for n in names]]
        if not np.all(np.isfinite(out)):
            k = int(np.flatnonzero(~np.all(np.isfinite(out), axis=1))[0])
            raise RecordingError(f"{p}: NaN/Inf in line {k + 2}", field=names[0])
        return out

    def optional(names: list[str]) -> FloatArray | None:
        return arr[:, [col[n] for n in names]] if all(n in col for n in names) else None

    t = arr[:, col["timestamp"]]
    check_timestamps(t, name=f"timestamp column of {p.name}")
    tau, jac = take(_PAD_TAU), take(_PAD_JAC)
    ati_w, ati_c = take(_PAD_ATI_WRENCH), take(_PAD_ATI_POINT)
    return PandaPadRecording(
        t=t,
        tau_ext=tau,
        jacobian=jac.reshape(-1, 6, 7),
        ati_wrench=ati_w,
        ati_contact=ati_c,
        panda_wrench=optional(_PAD_PANDA_WRENCH),
        panda_contact=optional(_PAD_PANDA_POINT),
        raw_contact=optional(_PAD_RAW_POINT),
        metadata={
            "source": "rayangdn/virtual_tactile_pad",
            "license": "Apache-2.0",
            "file": p.name,
            "rows": len(t),
            "truncated_last_line": truncated,
        },
    )

"""The time-series type every estimator consumes, simulated or real: :class:`Recording`.

A recording holds N samples of a robot's joint signals on one time base, what the robot's
sensors reported (joint torques, motor currents, an F/T sensor) and, for simulated runs, the
ground truth (the true external joint torques and every contact's link, point and force).
Arrays have the sample axis first; joint columns follow :attr:`Recording.joint_names`.
Units: t [s], q [rad or m], dq [rad/s], tau [N·m], current [A], wrench [N, N·m].

Saved as a compressed NumPy archive (``.npz``) with a format version; see :meth:`Recording.save`
for the layout.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from forcesense._atomic import atomic_write_bytes
from forcesense._filecheck import field_str, field_strings, npz_array, parse_json, read_npz
from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, NonFiniteError, ShapeError

__all__ = [
    "ContactTruth",
    "Recording",
    "RecordingError",
    "check_timestamps",
]

FORMAT = "forcesense-recording"
VERSION = 1
_JOINT_FIELDS = ("q", "dq", "ddq", "tau", "tau_cmd", "current", "tau_ext")


class RecordingError(InputError):
    """A recording is inconsistent (lengths, time stamps, NaN) or its file is unreadable."""


def check_timestamps(t: FloatArray, name: str = "t") -> None:
    """Raise :class:`RecordingError` unless ``t`` is finite and strictly increasing."""
    if t.ndim != 1 or len(t) < 1:
        raise RecordingError(f"{name} must be a non-empty 1-D array of times [s]", field=name)
    d = np.diff(t)
    if np.any(d == 0):
        i = int(np.flatnonzero(d == 0)[0])
        raise RecordingError(
            f"{name} has duplicated time stamps at samples {i} and {i + 1} (t = {t[i]!r}); "
            "drop or merge duplicates before building a recording",
            field=name,
        )
    if np.any(d < 0):
        i = int(np.flatnonzero(d < 0)[0])
        raise RecordingError(
            f"{name} is not increasing: sample {i + 1} (t = {t[i + 1]!r}) comes before sample "
            f"{i} (t = {t[i]!r}); sort the samples by time (or check for a clock reset)",
            field=name,
        )


@dataclass(frozen=True)
class ContactTruth:
    """Ground truth of one contact over a recording (simulated runs).

    Attributes:
        link: the link touched.
        point_in_link: (N, 3) contact point in the link frame [m] (NaN while inactive).
        force_in_world: (N, 3) force the environment applies to the link, world axes [N].
        torque_in_world: (N, 3) pure torque applied besides the force (usually 0) [N·m].
        active: (N,) whether the contact exists at each sample.
        kind: ``"scripted"`` (an applied force) or ``"physical"`` (a simulated collision).
    """

    link: str
    point_in_link: FloatArray
    force_in_world: FloatArray
    torque_in_world: FloatArray
    active: np.ndarray
    kind: str = "scripted"


@dataclass(frozen=True)
class Recording:
    """N samples of a robot's signals on one time base (see the module docstring).

    Attributes:
        t: (N,) time stamps, strictly increasing [s].
        joint_names: names of the nv joint columns.
        q: (N, nv) joint positions.
        dq: (N, nv) joint velocities (measured or differentiated).
        ddq: (N, nv) joint accelerations, or None.
        tau: (N, nv) measured joint torques, or None.
        tau_cmd: (N, nv) commanded motor torques, or None.
        current: (N, nv) motor currents [A], or None.
        wrench: (N, 6) F/T sensor readings [N, N·m], or None.
        ft_frame: the frame the F/T readings are expressed in (about its origin).
        tau_ext: (N, nv) true external joint torques τ_ext = Σ J_cᵀ·W_c (simulation), or None.
        contacts: ground truth of each contact (simulation).
        robot: the robot's name.
        metadata: free-form provenance (scenario, noise levels, source files, ...).
    """

    t: FloatArray
    joint_names: tuple[str, ...]
    q: FloatArray
    dq: FloatArray
    ddq: FloatArray | None = None
    tau: FloatArray | None = None
    tau_cmd: FloatArray | None = None
    current: FloatArray | None = None
    wrench: FloatArray | None = None
    ft_frame: str | None = None
    tau_ext: FloatArray | None = None
    contacts: tuple[ContactTruth, ...] = ()
    robot: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        t = as_float_array(self.t, "t", ndim=1, readonly=True)
        check_timestamps(t)
        n, nv = len(t), len(self.joint_names)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "joint_names", tuple(self.joint_names))
        for name in _JOINT_FIELDS:
            val = getattr(self, name)
            if val is None:
                continue
            arr = as_float_array(val, name, ndim=2, readonly=True)
            if arr.shape != (n, nv):
                raise ShapeError(
                    f"{name} must have shape ({n}, {nv}) (one row per time stamp, one column "
                    f"per joint), got {arr.shape}",
                    field=name,
                )
            object.__setattr__(self, name, arr)
        if self.wrench is not None:
            w = as_float_array(self.wrench, "wrench", shape=(n, 6), readonly=True)
            object.__setattr__(self, "wrench", w)
        object.__setattr__(self, "contacts", tuple(self.contacts))
        for c in self.contacts:
            for name in ("point_in_link", "force_in_world", "torque_in_world"):
                if np.shape(getattr(c, name)) != (n, 3):
                    raise ShapeError(f"contact {c.link}: {name} must be ({n}, 3)", field=name)
            if np.shape(c.active) != (n,):
                raise ShapeError(f"contact {c.link}: active must be ({n},)", field="active")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def duration(self) -> float:
        """t[-1] − t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def rate(self) -> float:
        """Mean sample rate [Hz]."""
        return (len(self.t) - 1) / self.duration if len(self.t) > 1 else float("nan")

    def slice(self, start: int, stop: int | None = None) -> Recording:
        """Return samples ``start:stop`` as a new recording."""
        sl = slice(start, stop)
        kw: dict[str, Any] = {"t": self.t[sl]}
        for name in (*_JOINT_FIELDS, "wrench"):
            val = getattr(self, name)
            kw[name] = None if val is None else val[sl]
        kw["contacts"] = tuple(
            replace(c, point_in_link=c.point_in_link[sl], force_in_world=c.force_in_world[sl],
                    torque_in_world=c.torque_in_world[sl], active=c.active[sl])
            for c in self.contacts
        )  # fmt: skip
        return replace(self, **kw)

    def reordered(self, joint_names: Sequence[str]) -> Recording:
        """Return the recording with joint columns in the order ``joint_names``."""
        if tuple(joint_names) == self.joint_names:  # (frozen: no copy needed)
            return self
        missing = [j for j in joint_names if j not in self.joint_names]
        if missing:
            raise RecordingError(
                f"joints {missing} are not in the recording (it has {list(self.joint_names)})",
                field="joint_names",
            )
        idx = [self.joint_names.index(j) for j in joint_names]
        kw: dict[str, Any] = {"joint_names": tuple(joint_names)}
        for name in _JOINT_FIELDS:
            val = getattr(self, name)
            kw[name] = None if val is None else val[:, idx]
        return replace(self, **kw)

    # ------------------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the recording as a compressed ``.npz`` (atomically).

        Layout (format ``forcesense-recording`` version 1): a JSON header ``header`` (format,
        version, joint_names, robot, ft_frame, metadata, contact links and kinds), arrays ``t``
        and each present signal under its field name, and per contact k the arrays
        ``contact{k}_point_in_link``, ``contact{k}_force_in_world``,
        ``contact{k}_torque_in_world``, ``contact{k}_active``.
        """
        header = {
            "format": FORMAT,
            "version": VERSION,
            "joint_names": list(self.joint_names),
            "robot": self.robot,
            "ft_frame": self.ft_frame,
            "metadata": self.metadata,
            "contacts": [{"link": c.link, "kind": c.kind} for c in self.contacts],
        }
        arrays: dict[str, np.ndarray] = {"t": self.t}
        for name in (*_JOINT_FIELDS, "wrench"):
            val = getattr(self, name)
            if val is not None:
                arrays[name] = val
        for k, c in enumerate(self.contacts):
            for name in ("point_in_link", "force_in_world", "torque_in_world", "active"):
                arrays[f"contact{k}_{name}"] = np.asarray(getattr(c, name))
        buf = io.BytesIO()
        arrays["header"] = np.array(json.dumps(header))
        np.savez_compressed(buf, allow_pickle=False, **arrays)  # type: ignore[arg-type]
        return atomic_write_bytes(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Recording:
        """Read a recording written by :meth:`save`.

        Every array is checked (numeric, one row per time stamp, finite where the field
        needs it, time stamps strictly increasing) and the header's every field typed.

        Raises:
            RecordingError: missing, truncated or corrupt file, a file of another kind (CSV,
                JSON), wrong format or version, a malformed header or array.
        """
        p = Path(path)

        def error(msg: str) -> RecordingError:
            return RecordingError(f"recording {p}: {msg}", field=str(p))

        arrays = read_npz(p, error)
        header_arr = npz_array(arrays, "header", error, kinds="U", ndim=0)
        header = parse_json(str(header_arr), error)
        if not isinstance(header, dict):
            raise error("its header is not a JSON object; write the file with Recording.save")
        if header.get("format") != FORMAT or header.get("version") != VERSION:
            raise RecordingError(
                f"{p} is not a forcesense recording of version {VERSION} "
                f"(format {header.get('format')!r}, version {header.get('version')!r})",
                field=str(p),
            )
        joint_names = field_strings(header, "joint_names", error, where="header.")
        robot = field_str(header, "robot", error, default="", where="header.")
        ft_frame = field_str(header, "ft_frame", error, default=None, where="header.")
        metadata = header.get("metadata", {})
        if not isinstance(metadata, dict):
            raise error(f"header.metadata must be an object, got {type(metadata).__name__}")
        specs = header.get("contacts", [])
        if not isinstance(specs, list):
            raise error("header.contacts must be a list of {link, kind}")
        known = {"header", "t", *_JOINT_FIELDS, "wrench"}
        contacts = []
        for k, c in enumerate(specs):
            link = field_str(c, "link", error, where=f"header.contacts[{k}].")
            kind = field_str(c, "kind", error, default="scripted", where=f"header.contacts[{k}].")
            kw_c: dict[str, Any] = {}
            for n in ("point_in_link", "force_in_world", "torque_in_world", "active"):
                key = f"contact{k}_{n}"
                known.add(key)
                kw_c[n] = npz_array(arrays, key, error, ndim=1 if n == "active" else 2,
                                    finite=n != "point_in_link")  # fmt: skip
            contacts.append(ContactTruth(link=link, kind=kind, **kw_c))
        extra = sorted(set(arrays) - known)
        if extra:
            raise error(f"unknown arrays {extra[:5]}; is it a forcesense recording?")
        kw: dict[str, Any] = {name: npz_array(arrays, name, error, ndim=1 if name == "t" else 2,
                              required=name in ("t", "q", "dq"), finite=False)
              for name in ("t", *_JOINT_FIELDS, "wrench")}  # fmt: skip
        try:
            return cls(joint_names=joint_names, robot=robot, ft_frame=ft_frame,
                       metadata=metadata, contacts=tuple(contacts), **kw)  # fmt: skip
        except (ShapeError, NonFiniteError, RecordingError) as exc:  # the same kind, with the file
            raise type(exc)(f"recording {p}: {exc}", field=exc.field) from None

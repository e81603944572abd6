"""How a logged wrench sits on the robot: :class:`WrenchMount` (parent frame, sign × rotation).

A wrench stream of a log (an external F/T sensor, a controller's own TCP wrench estimate) is
expressed in its own axes, about its own origin, with its maker's sign. A mount converts it,
at the edge, into forcesense's convention (``docs/conventions.md``): the wrench **the
environment applies to the robot**, in the axes of a frame of the robot's URDF (``parent``),
about that frame's origin::

    M = sign · rotation                      (R_parent_sensor, orthonormal, det ±1)
    f_parent = M · f_sensor
    m_parent = M · m_sensor + p × f_parent   (p = translation: the sensor's origin in parent [m])

``sign = -1`` (or a rotation of det −1, which is ``−R`` for a proper ``R``) is for a wrench
that is logged as the reaction: the robot's wrench on the environment (UR's ``log_tcp_force``)
or a wrist sensor that reads what the flange applies to the tool. The map acts on force and
moment alike (a sign × rotation, not a mirror of space).

In a log mapping (TOML), one table per wrench stream::

    [mounts.ft]
    parent = "tool0"                                # a frame of the robot's URDF
    rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]    # R_parent_sensor, rows (default I)
    translation = [0.0, 0.0, 0.0]                   # [m] (default 0)
    sign = 1                                        # +1 or -1 (default +1)

:func:`~forcesense.io.logs.read.read_log` applies the mount of the recording's F/T stream
(:func:`mount_recording`): the recording's ``wrench`` is then in ``parent`` axes and our sign,
``ft_frame`` is ``parent``. :func:`parse_mount` reads the CLI form of ``--ft-mount``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import InputError
from forcesense.recording import Recording

__all__ = ["MOUNT_KEYS", "WrenchMount", "mount_recording", "mounts_from_dict", "parse_mount"]

#: The keys of a mount table.
MOUNT_KEYS = ("parent", "rotation", "translation", "sign")
_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class WrenchMount:
    """A logged wrench's place on the robot (module docstring).

    Attributes:
        parent: the URDF frame the converted wrench is expressed in (and about).
        rotation: (3, 3) R_parent_sensor, orthonormal with det ±1 [-].
        translation: (3,) the sensor's origin in ``parent`` [m].
        sign: +1 (the log holds the wrench the environment applies) or −1 (its reaction).
        where: what the mount is called in messages (``"[mounts.ft]"``, ``"--ft-mount"``).

    Raises:
        InputError: an empty parent, a rotation that is no (signed) rotation, a sign other
            than ±1, a non-finite translation; the message names the field and the fix.
    """

    parent: str
    rotation: FloatArray = field(default_factory=lambda: np.eye(3))
    translation: FloatArray = field(default_factory=lambda: np.zeros(3))
    sign: float = 1.0
    where: str = "mount"

    def __post_init__(self) -> None:
        w = self.where
        if not isinstance(self.parent, str) or not self.parent:
            raise InputError(f"{w}: parent must name a frame of the robot's URDF (e.g. "
                             f"'tool0')", field=f"{w}.parent")  # fmt: skip
        try:
            R = np.array(self.rotation, dtype=float)
            p = np.array(self.translation, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{w}: rotation must be 3 rows of 3 numbers and translation 3 "
                             f"numbers [m] ({exc})", field=f"{w}.rotation") from None  # fmt: skip
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise InputError(f"{w}: rotation must be 3 rows of 3 finite numbers "
                             f"(R_parent_sensor), got shape {R.shape}",
                             field=f"{w}.rotation")  # fmt: skip
        off = float(np.max(np.abs(R @ R.T - np.eye(3))))
        if off > _TOL:
            raise InputError(
                f"{w}: rotation is not a rotation (max |R·Rᵀ − I| = {off:.3g}); give an "
                "orthonormal 3×3 matrix R_parent_sensor (det +1, or det −1 = −R for a sensor "
                "that reads the reaction; or keep R proper and set sign = -1)",
                field=f"{w}.rotation",
            )
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise InputError(f"{w}: translation must be 3 finite numbers [m], got {p.tolist()}",
                             field=f"{w}.translation")  # fmt: skip
        if self.sign not in (1, -1, 1.0, -1.0):
            raise InputError(f"{w}: sign must be +1 (the wrench the environment applies) or "
                             f"-1 (its reaction), got {self.sign!r}",
                             field=f"{w}.sign")  # fmt: skip
        R.setflags(write=False)
        p.setflags(write=False)
        object.__setattr__(self, "rotation", R)
        object.__setattr__(self, "translation", p)
        object.__setattr__(self, "sign", float(self.sign))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WrenchMount) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))

    @property
    def matrix(self) -> FloatArray:
        """(3, 3) sign · rotation: the map of force and moment axes [-]."""
        return self.sign * np.asarray(self.rotation)

    def apply(self, wrench_in_sensor: FloatArray) -> FloatArray:
        """(N, 6) or (N, 3) logged wrenches → the same in ``parent`` axes, our sign [N, N·m]."""
        w = np.asarray(wrench_in_sensor, dtype=float)
        M = self.matrix
        f = w[..., :3] @ M.T
        if w.shape[-1] == 3:
            return f
        m = w[..., 3:6] @ M.T + np.cross(self.translation, f)
        return np.concatenate([f, m], axis=-1)

    def to_dict(self) -> dict[str, Any]:
        """The mount as a table (JSON / TOML)."""
        return {"parent": self.parent, "rotation": np.asarray(self.rotation).tolist(),
                "translation": np.asarray(self.translation).tolist(),
                "sign": int(self.sign)}  # fmt: skip

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str = "mount") -> WrenchMount:
        """From a mount table (module docstring); unknown keys are refused."""
        if not isinstance(d, Mapping):
            raise InputError(f"{where} must be a table with {', '.join(MOUNT_KEYS)}",
                             field=where)  # fmt: skip
        bad = sorted(set(d) - set(MOUNT_KEYS))
        if bad:
            raise InputError(f"{where}: unknown keys {bad}; a mount has {list(MOUNT_KEYS)}",
                             field=where)  # fmt: skip
        if "parent" not in d:
            raise InputError(f"{where}: give parent = a frame of the robot's URDF (e.g. "
                             f"'tool0')", field=f"{where}.parent")  # fmt: skip
        kw: dict[str, Any] = {k: d[k] for k in ("rotation", "translation", "sign") if k in d}
        return cls(str(d["parent"]), where=where, **kw)


def mounts_from_dict(mounts: Any, source: str, what: str) -> dict[str, WrenchMount]:
    """The ``[mounts.<name>]`` tables of a mapping file, one :class:`WrenchMount` each.

    Args:
        mounts: the mapping's ``mounts`` value (a table of tables).
        source: the file, for error messages.
        what: what a mount's name refers to ("stream", "topic").

    Raises:
        InputError: ``mounts`` is not a table, or a mount is invalid (names the key).
    """
    if not isinstance(mounts, Mapping):
        raise InputError(f"{source}: give a [mounts.<{what}>] table per mounted wrench {what}",
                         field="mounts")  # fmt: skip
    return {str(k): WrenchMount.from_dict(v, f"{source}: [mounts.{k}]") for k, v in mounts.items()}


def parse_mount(text: str, where: str = "--ft-mount") -> WrenchMount:
    """The CLI form: ``"parent=tool0 sign=-1 rotation=1,0,0,0,1,0,0,0,1 translation=0,0,0.05"``.

    Space-separated ``key=value``; ``rotation`` 9 numbers row by row, ``translation`` 3 [m].
    A bare word is the parent (``"tool0"``).
    """
    d: dict[str, Any] = {}
    for token in text.split():
        key, eq, value = token.partition("=")
        if not eq:
            key, value = "parent", token
        if key in ("rotation", "translation"):
            try:
                nums = [float(x) for x in value.split(",") if x]
            except ValueError:
                raise InputError(f"{where}: {key}={value} is not a list of numbers",
                                 field=f"{where}.{key}") from None  # fmt: skip
            d[key] = np.reshape(nums, (3, 3)) if key == "rotation" and len(nums) == 9 else nums
        elif key == "sign":
            try:
                d[key] = float(value)
            except ValueError:
                raise InputError(f"{where}: sign={value}: give +1 or -1",
                                 field=f"{where}.sign") from None  # fmt: skip
        else:
            d[key] = value
    return WrenchMount.from_dict(d, where)


def mount_recording(recording: Recording, mount: WrenchMount) -> Recording:
    """``recording`` with its F/T reading put through ``mount`` (``ft_frame`` = its parent).

    The mount is recorded in ``metadata["ft_mount"]`` (with the sensor's own frame name).

    Raises:
        InputError: the recording has no F/T reading.
    """
    if recording.wrench is None:
        raise InputError(f"{mount.where}: the recording has no F/T reading to mount",
                         field=mount.where)  # fmt: skip
    meta = {**recording.metadata,
            "ft_mount": {**mount.to_dict(), "sensor_frame": recording.ft_frame}}  # fmt: skip
    return dataclasses.replace(recording, wrench=mount.apply(recording.wrench),
                               ft_frame=mount.parent, metadata=meta)  # fmt: skip

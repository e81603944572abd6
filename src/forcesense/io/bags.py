"""ROS 1 and ROS 2 bags (``.bag``, ``.db3``, ``.mcap``) into forcesense recordings.

Reads with the pure-Python ``rosbags`` library (no ROS install; ``pip install
'forcesense[ros]'``): ROS 1 bags (``.bag``), ROS 2 bags as a folder with ``metadata.yaml`` or
as one storage file (``.db3`` for sqlite3, ``.mcap``). A :class:`BagMapping` says which topic
is what:

* ``sensor_msgs/JointState``: ``position`` → q, ``velocity`` → dq, ``effort`` → tau (joint
  torques) or current (motor currents), as the mapping's ``effort`` says: the message defines
  ``effort`` as torque [N·m], but drivers disagree (UR's ROS 2 driver reports motor currents
  [A] in it by default). Columns are matched **by joint name** and reordered into the model's
  joint order (``joint_names``, or the robot model's); a ``[joint_map]`` renames the bag's
  joints first. Messages naming none of the model's joints (a gripper published on the same
  topic) are skipped and counted; a message with some of them but not all is an error
  (:class:`JointNameError`, which lists both). A JointState without velocities gets dq by
  differentiating q (reported).
* ``geometry_msgs/WrenchStamped`` (and ``geometry_msgs/Wrench``): the F/T stream
  ``[force; torque]``, in the frame ``header.frame_id`` (or the mapping's ``frame``).
* ``franka_msgs/FrankaState`` (franka_ros): q, dq and tau_J by default; its definition is
  built in (:data:`FRANKA_STATE_MSG`, from frankaemika/franka_ros) for bags that do not embed
  one, otherwise the bag's own definition is used (fields differ between franka_ros versions).
* any other type with numeric fields, named by the topic's ``fields`` table
  (``fields = {q = "q", tau = "tau_J", other_name = "-O_F_ext_hat_K"}``; a leading ``-``
  negates). Keys that are signal kinds of :mod:`forcesense.io.logs` (q, dq, ddq, tau,
  tau_cmd, current, wrench, tcp_wrench) become those streams, other keys ``other`` streams.

**Time.** Each message has two times: the stamp in its header (when the driver sampled the
data) and the time the recorder received it. forcesense uses the **header stamps** by default
(``time = "header"``): they do not carry the transport and scheduling jitter of the recording
machine (0.1-4.5 ms in the UR3 bag of the tests). ``time = "receive"`` (per topic or for the
whole mapping, or ``time=`` when reading) uses the receive times instead; a topic whose header
stamps are all zero, or a type without header, falls back to receive time (reported).
Messages are sorted by the chosen time and repeated stamps dropped (both counted). Times are
seconds relative to ``t0_ns``, by default the first stamp of the reference stream
(``time_origin="start"``; ``"absolute"`` keeps Unix time, an integer [ns] picks the origin),
and ``t0_ns`` goes into ``Recording.metadata["bag"]`` so that estimates can be written back
on the bag's clock (:mod:`forcesense.io.bag_write`).

**Several clocks.** Every signal becomes a :class:`~forcesense.io.logs.LogStream` (named
``<topic key>.<kind>``, with the topic as its ``spec.file``) and the streams are aligned onto
the reference stream's stamps with :func:`~forcesense.io.logs.align_streams`: per-topic
``clock_offset`` [s], offsets given or estimated by cross-correlation, gaps reported.

**Damaged bags** (a recorder killed mid-write, a cut download): when ``rosbags`` cannot open
or finish a bag, forcesense scans the file itself record by record (ROS 1 records and chunks,
MCAP records and chunks, sqlite3 rows), keeps every message it can read and stops or skips
where the file breaks. Each break is a :class:`BagDamage` (file, byte offset, what was wrong,
how many messages came before it); by default they are reported in
``Recording.metadata["bag"]["damage"]`` and as a :class:`BagDamageWarning`, with
``strict=True`` they raise :class:`BagCorruptError`. A bag with nothing readable raises.

**Speed.** Messages are decoded in blocks with numpy, not one Python object per message: a
message's layout (offsets of its numbers, given its strings and sequence lengths) is worked
out once from the bag's own definition, and every message with the same length and the same
strings and sequence lengths is decoded by slicing one byte array. Messages that differ fall
back to their own layout. One hour of 1 kHz joint states reads in seconds
(``benchmarks/bench_bag_read.py``).

Mapping format (TOML, ``format = "forcesense-bag-mapping"``, ``version = 1``)::

    format = "forcesense-bag-mapping"
    version = 1
    name = "ur3_lab"
    robot = "ur3"                                  # optional
    joint_names = ["shoulder_pan_joint", ...]      # model order; default: the robot's or the bag's
    reference = "arm"                              # the topic key whose stamps lead
    time = "header"                                # header | receive (default for every topic)

    [joint_map]                                    # optional: bag joint name = model joint name
    Base = "shoulder_pan_joint"
    "Wrist 1" = "wrist_1_joint"

    [topics.arm]
    topic = "/joint_states"
    type = "sensor_msgs/msg/JointState"            # optional; checked against the bag
    effort = "torque"                              # torque | current | none
    effort_unit = "N-m"                            # a torque unit, or A / mA for current
    position_unit = "rad"                          # rad | deg (velocities per s)

    [topics.ft]
    topic = "/ft_sensor/wrench"
    kind = "wrench"                                # wrench | tcp_wrench
    frame = "ft_sensor"                            # default: header.frame_id
    force_unit = "N"
    torque_unit = "N-m"
    scale = -1.0                                   # e.g. a driver reporting the opposite sign
    time = "receive"                               # per-topic override
    clock_offset = 0.0                             # [s], added to this topic's times
    required = false                               # a missing topic is skipped, not an error

Other topic keys: ``interpolation`` (``linear``, ``nearest``, ``previous``), ``fields`` (a
table, see above). Unknown keys are errors.
"""

from __future__ import annotations

import bz2
import math
import mmap
import os
import sqlite3
import struct
import tomllib
import warnings
import zlib
from collections.abc import Iterator, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from forcesense.errors import InputError, MissingDependencyError
from forcesense.io.logs import (
    SIGNAL_KINDS,
    AlignedLog,
    LogStream,
    StreamSpec,
    _choice,
    _toml_key,
    _toml_value,
    align_streams,
)
from forcesense.recording import Recording, RecordingError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = [
    "FORMAT",
    "FRANKA_ERRORS_MSG",
    "FRANKA_STATE_MSG",
    "PANDA_JOINTS",
    "VERSION",
    "BagCorruptError",
    "BagDamage",
    "BagDamageWarning",
    "BagError",
    "BagLog",
    "BagMapping",
    "BagTopicError",
    "BagTypeError",
    "EmptyTopicError",
    "JointNameError",
    "TopicSpec",
    "bag_mapping_from_dict",
    "bag_topics",
    "load_bag",
    "read_bag",
    "read_bag_mapping_toml",
    "typestore",
]

FORMAT = "forcesense-bag-mapping"
VERSION = 1
JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
WRENCH = "geometry_msgs/msg/Wrench"
FRANKA_STATE = "franka_msgs/msg/FrankaState"
FRANKA_ERRORS = "franka_msgs/msg/Errors"

#: ``franka_msgs/msg/FrankaState.msg`` of frankaemika/franka_ros (commit 5cf7c14, with the
#: ``Errors.msg`` of the same commit): used for ROS 1 bags and writers that lack a definition.
FRANKA_STATE_MSG = """\
std_msgs/Header header
float64[6] cartesian_collision
float64[6] cartesian_contact
float64[7] q
float64[7] q_d
float64[7] dq
float64[7] dq_d
float64[7] theta
float64[7] dtheta
float64[7] tau_J
float64[7] dtau_J
float64[7] tau_J_d
float64[6] K_F_ext_hat_K
float64[2] elbow
float64[2] elbow_d
float64[7] joint_collision
float64[7] joint_contact
float64[6] O_F_ext_hat_K
float64[7] tau_ext_hat_filtered
float64 m_ee
float64[3] F_x_Cee
float64[9] I_ee
float64 m_load
float64[3] F_x_Cload
float64[9] I_load
float64 m_total
float64[3] F_x_Ctotal
float64[9] I_total
float64[16] O_T_EE
float64[16] O_T_EE_d
float64[16] F_T_EE
float64[16] EE_T_K
float64 time
franka_msgs/Errors current_errors
franka_msgs/Errors last_motion_errors
"""
#: ``franka_msgs/msg/Errors.msg`` of frankaemika/franka_ros (commit 5cf7c14).
FRANKA_ERRORS_MSG = "".join(
    f"bool {name}\n"
    for name in (
        "joint_position_limits_violation cartesian_position_limits_violation "
        "self_collision_avoidance_violation joint_velocity_violation "
        "cartesian_velocity_violation force_control_safety_violation joint_reflex "
        "cartesian_reflex max_goal_pose_deviation_violation max_path_pose_deviation_violation "
        "cartesian_velocity_profile_safety_violation "
        "joint_position_motion_generator_start_pose_invalid "
        "joint_motion_generator_position_limits_violation "
        "joint_motion_generator_velocity_limits_violation "
        "joint_motion_generator_velocity_discontinuity "
        "joint_motion_generator_acceleration_discontinuity "
        "cartesian_position_motion_generator_start_pose_invalid "
        "cartesian_motion_generator_elbow_limit_violation "
        "cartesian_motion_generator_velocity_limits_violation "
        "cartesian_motion_generator_velocity_discontinuity "
        "cartesian_motion_generator_acceleration_discontinuity "
        "cartesian_motion_generator_elbow_sign_inconsistent "
        "cartesian_motion_generator_start_elbow_invalid "
        "cartesian_motion_generator_joint_position_limits_violation "
        "cartesian_motion_generator_joint_velocity_limits_violation "
        "cartesian_motion_generator_joint_velocity_discontinuity "
        "cartesian_motion_generator_joint_acceleration_discontinuity "
        "cartesian_position_motion_generator_invalid_frame "
        "force_controller_desired_force_tolerance_violation controller_torque_discontinuity "
        "start_elbow_sign_inconsistent communication_constraints_violation "
        "power_limit_violation joint_p2p_insufficient_torque_for_planning "
        "tau_j_range_violation instability_detected"
    ).split()
)
_FRANKA_DEFAULT_FIELDS = {"q": "q", "dq": "dq", "tau": "tau_J"}
PANDA_JOINTS = tuple(f"panda_joint{k}" for k in range(1, 8))
_TIMES = ("header", "receive")
_EFFORTS = ("torque", "current", "none")
_WRENCH_KINDS = ("wrench", "tcp_wrench")
_JOINT_KINDS = ("q", "dq", "ddq", "current", "tau", "tau_cmd")
_BLOCK = 1 << 16


# ------------------------------------------------------------------------------ errors
class BagError(RecordingError):
    """A bag cannot be read as asked.

    Attributes:
        path: the bag, when known.
    """

    def __init__(self, message: str, *, path: str | None = None, field: str | None = None):
        super().__init__(message, field=field)
        self.path = path


class BagTopicError(BagError):
    """A topic the mapping needs is not in the bag (the message lists the topics present).

    Attributes:
        topic: the missing topic. available: ``{topic: type}`` of the bag.
    """

    def __init__(self, message: str, *, topic: str, available: Mapping[str, str], path: str):
        super().__init__(message, path=path, field=topic)
        self.topic = topic
        self.available = dict(available)


class EmptyTopicError(BagError):
    """A topic the mapping needs is in the bag but holds no (readable) messages."""


class BagTypeError(BagError):
    """A topic has a message type forcesense cannot read as asked, or no known definition.

    Attributes:
        msgtype: the type.
    """

    def __init__(self, message: str, *, msgtype: str, path: str, field: str | None = None):
        super().__init__(message, path=path, field=field)
        self.msgtype = msgtype


class JointNameError(BagError):
    """The joint names in a bag do not match the model's (the message lists both).

    Attributes:
        bag_names: the names in the bag (after ``joint_map``). model_names: the model's.
    """

    def __init__(
        self, message: str, *, bag_names: Sequence[str], model_names: Sequence[str], path: str
    ):
        super().__init__(message, path=path, field="joint_names")
        self.bag_names = tuple(bag_names)
        self.model_names = tuple(model_names)


@dataclass(frozen=True)
class BagDamage:
    """Where a bag file breaks.

    Attributes:
        file: the file (a ROS 2 bag folder may hold several).
        offset: byte offset of the record that could not be read, or None (sqlite3).
        error: what was wrong.
        messages_read: messages read from the file before the break.
        last_time_ns: receive time of the last message read before it [ns], or None.
        resumed: whether reading went on after the damaged part (a corrupt chunk is skipped;
            a file cut short ends there).
    """

    file: str
    offset: int | None
    error: str
    messages_read: int
    last_time_ns: int | None = None
    resumed: bool = False

    def describe(self) -> str:
        """One line for people."""
        where = f" at byte {self.offset}" if self.offset is not None else ""
        after = "; reading went on after it" if self.resumed else "; the rest is lost"
        return (
            f"{self.file}{where}: {self.error} (after {self.messages_read} readable "
            f"message(s){after})"
        )

    def to_dict(self) -> dict[str, Any]:
        """The damage as a JSON-able dict."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


class BagCorruptError(BagError):
    """A bag is damaged (``strict=True``) or holds nothing readable.

    Attributes:
        damage: where it breaks. messages_read: messages read in all.
    """

    def __init__(self, message: str, *, damage: Sequence[BagDamage], messages_read: int, path: str):
        super().__init__(message, path=path)
        self.damage = tuple(damage)
        self.messages_read = messages_read


class BagDamageWarning(UserWarning):
    """A bag was damaged; what was readable was read (see ``metadata["bag"]["damage"]``)."""


# ------------------------------------------------------------------------------ rosbags
def _rosbags() -> Any:
    """The rosbags modules this module uses, imported on first use."""
    try:
        import rosbags.highlevel as highlevel
        import rosbags.typesys as typesys
    except ImportError:  # pragma: no cover - exercised without the extra only
        raise MissingDependencyError("rosbags", "ros") from None
    return typesys, highlevel


def typestore(ros: int = 2, extra_types: Mapping[str, str] | None = None) -> Any:
    """A rosbags typestore with the standard types, Franka's state (ROS 1) and ``extra_types``.

    Args:
        ros: 1 (ROS 1 Noetic types, for ``.bag``) or 2 (ROS 2 Humble types).
        extra_types: more definitions, ``{"pkg/msg/Type": ".msg text"}``.

    Raises:
        MissingDependencyError: rosbags is not installed.
        BagTypeError: a definition in ``extra_types`` does not parse.
    """
    typesys, _ = _rosbags()
    store = typesys.get_typestore(
        typesys.Stores.ROS1_NOETIC if ros == 1 else typesys.Stores.ROS2_HUMBLE
    )
    defs: dict[str, str] = {}
    if ros == 1:
        defs = {FRANKA_ERRORS: FRANKA_ERRORS_MSG, FRANKA_STATE: FRANKA_STATE_MSG}
    defs.update({_normalize_type(k): v for k, v in (extra_types or {}).items()})
    typs: dict[str, Any] = {}
    for name, text in defs.items():
        try:
            typs.update(typesys.get_types_from_msg(text, name))
        except Exception as exc:  # rosbags raises its own parser errors
            raise BagTypeError(
                f"cannot parse the definition of {name}: {exc}", msgtype=name, path=""
            ) from None
    store.register(typs)
    return store


def _normalize_type(name: str) -> str:
    """``pkg/Type`` (ROS 1) → ``pkg/msg/Type``."""
    parts = name.strip().split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name.strip()


# ------------------------------------------------------------------------------ the mapping
@dataclass(frozen=True)
class TopicSpec:
    """One topic of a bag and how to read it (see the module docstring).

    Attributes:
        name: the topic's key in the mapping (``"arm"``, ``"ft"``), unique; its streams are
            named ``<name>.<kind>``.
        topic: the topic in the bag (``"/joint_states"``).
        type: the expected message type, or None for whatever the bag has.
        time: ``"header"`` or ``"receive"``; None for the mapping's default.
        clock_offset: added to this topic's times [s] to put them on the reference clock.
        interpolation: ``linear``, ``nearest`` or ``previous`` when aligned.
        required: a missing or empty topic is an error (True) or skipped (False).
        effort: JointState only: what ``effort`` holds, ``torque``, ``current`` or ``none``.
        position_unit: JointState: ``rad`` or ``deg`` (velocities per s); None for rad.
        effort_unit: JointState: a torque unit (``N-m``) or ``A``/``mA``; None for SI.
        kind: wrench messages: ``wrench`` (an F/T sensor, ``Recording.wrench``) or
            ``tcp_wrench`` (a controller's estimate, kept as a stream only).
        frame: wrench messages: the frame, instead of ``header.frame_id``.
        force_unit, torque_unit: wrench messages: units of force and torque; None for SI.
        scale: wrench messages: a factor (or six) applied after the units, e.g. -1.
        fields: ``{stream: field path}``, a leading ``-`` negates: the numeric fields to
            read, as they are (no joint-name matching, no units); required for types other
            than JointState, WrenchStamped and FrankaState (whose default is
            ``{q: q, dq: dq, tau: tau_J}``), and it replaces the JointState and wrench
            readings when given (e.g. ``{tau_ext = "effort"}`` for an estimate bag).
    """

    name: str
    topic: str
    type: str | None = None
    time: str | None = None
    clock_offset: float = 0.0
    interpolation: str = "linear"
    required: bool = True
    effort: str = "torque"
    position_unit: str | None = None
    effort_unit: str | None = None
    kind: str = "wrench"
    frame: str | None = None
    force_unit: str | None = None
    torque_unit: str | None = None
    scale: float | tuple[float, ...] = 1.0
    fields: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        where = f"topic {self.name!r}"
        if not isinstance(self.name, str) or not self.name:
            raise InputError("a topic spec needs a non-empty name", field="name")
        if not isinstance(self.topic, str) or not self.topic:
            raise InputError(f"{where} needs the topic's name in the bag", field="topic")
        if self.type is not None:
            object.__setattr__(self, "type", _normalize_type(self.type))
        if self.time is not None:
            _choice(self.time, _TIMES, f"{where}: time")
        _choice(self.effort, _EFFORTS, f"{where}: effort")
        _choice(self.kind, _WRENCH_KINDS, f"{where}: kind")
        if not math.isfinite(float(self.clock_offset)):
            raise InputError(f"{where}: clock_offset must be finite [s]", field="clock_offset")
        if not isinstance(self.scale, int | float):
            object.__setattr__(self, "scale", tuple(float(s) for s in self.scale))
        flds = dict(self.fields)
        for key, path in flds.items():
            if not (isinstance(key, str) and key and isinstance(path, str) and path.strip("-")):
                raise InputError(
                    f"{where}: fields maps stream names to message field paths (strings)",
                    field="fields",
                )
        object.__setattr__(self, "fields", flds)
        # unknown units and bad values fail here, with the accepted names
        self.joint_spec("q", "x")
        self.joint_spec("dq", "x")
        if self.effort != "none":
            self.joint_spec("tau" if self.effort == "torque" else "current", "x")
        self.wrench_spec("x").unit_factors(6)

    def joint_spec(self, kind: str, topic: str) -> StreamSpec:
        """The :class:`StreamSpec` of one JointState signal (``kind`` q, dq, tau, current)."""
        unit = self.position_unit if kind in ("q", "dq") else self.effort_unit
        return StreamSpec(
            f"{self.name}.{kind}",
            topic,
            kind,
            unit=unit,
            clock_offset=float(self.clock_offset),
            interpolation=self.interpolation,
            required=self.required,
        )

    def wrench_spec(self, topic: str, frame: str | None = None) -> StreamSpec:
        """The :class:`StreamSpec` of a wrench topic's stream."""
        return StreamSpec(
            f"{self.name}.{self.kind}",
            topic,
            self.kind,
            force_unit=self.force_unit,
            torque_unit=self.torque_unit,
            scale=self.scale,
            clock_offset=float(self.clock_offset),
            interpolation=self.interpolation,
            required=self.required,
            frame=self.frame or frame,
        )


@dataclass(frozen=True)
class BagMapping:
    """Which topic of a bag is what (see the module docstring).

    Attributes:
        topics: the topics, unique names and unique bag topics.
        reference: the topic key whose stamps are the time base; None for the first topic
            with joint positions (or the first topic).
        joint_names: the model's joints, in column order; empty for the robot's (when one
            is given) or the order of the bag's first JointState.
        joint_map: renames the bag's joint names to the model's (``{bag: model}``).
        robot: the robot's name. time: default time source of the topics.
        name, description: free text. metadata: free-form provenance.
    """

    topics: tuple[TopicSpec, ...]
    reference: str | None = None
    joint_names: tuple[str, ...] = ()
    joint_map: dict[str, str] = field(default_factory=dict)
    robot: str = ""
    time: str = "header"
    name: str = ""
    description: str = ""
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "topics", tuple(self.topics))
        object.__setattr__(self, "joint_names", tuple(str(j) for j in self.joint_names))
        object.__setattr__(self, "joint_map", {str(k): str(v) for k, v in self.joint_map.items()})
        object.__setattr__(self, "metadata", dict(self.metadata))
        _choice(self.time, _TIMES, "time")
        names = [t.name for t in self.topics]
        if not names:
            raise InputError("a bag mapping needs at least one topic", field="topics")
        for what, vals in (("names", names), ("bag topics", [t.topic for t in self.topics])):
            dup = sorted({n for n in vals if vals.count(n) > 1})
            if dup:
                raise InputError(f"topic {what} must be unique; repeated: {dup}", field="topics")
        if self.reference is not None and self.reference not in names:
            raise InputError(
                f"reference {self.reference!r} is not a topic key (keys: {names})",
                field="reference",
            )
        if len(set(self.joint_names)) != len(self.joint_names):
            raise InputError(f"joint_names repeat a name: {self.joint_names}", field="joint_names")

    @property
    def names(self) -> tuple[str, ...]:
        """The topic keys, in mapping order."""
        return tuple(t.name for t in self.topics)

    def topic(self, name: str) -> TopicSpec:
        """The spec of topic key ``name``."""
        for t in self.topics:
            if t.name == name:
                return t
        raise InputError(f"no topic {name!r} in the mapping (it has {list(self.names)})")

    def to_dict(self) -> dict[str, Any]:
        """The mapping as the dict :func:`bag_mapping_from_dict` reads (defaults left out)."""
        defaults = TopicSpec("x", "x")
        topics: dict[str, Any] = {}
        for t in self.topics:
            d: dict[str, Any] = {}
            for f in fields(TopicSpec):
                if f.name == "name":
                    continue
                val = getattr(t, f.name)
                if f.name == "topic" or val != getattr(defaults, f.name):
                    d[f.name] = list(val) if isinstance(val, tuple) else val
            topics[t.name] = d
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION}
        for key in ("name", "description", "robot"):
            if getattr(self, key):
                out[key] = getattr(self, key)
        if self.joint_names:
            out["joint_names"] = list(self.joint_names)
        if self.reference is not None:
            out["reference"] = self.reference
        out["time"] = self.time
        for key in ("joint_map", "metadata"):
            if getattr(self, key):
                out[key] = dict(getattr(self, key))
        out["topics"] = topics
        return out

    def to_toml(self) -> str:
        """The mapping as TOML text (round-trips through :func:`read_bag_mapping_toml`)."""
        d = self.to_dict()
        tables = ("topics", "joint_map", "metadata")
        lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if k not in tables]
        for key in ("joint_map", "metadata"):
            if key in d:
                lines += ["", f"[{key}]"]
                lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in d[key].items()]
        for name, t in d["topics"].items():
            lines += ["", f"[topics.{_toml_key(name)}]"]
            for k, v in t.items():
                if k == "fields":
                    inner = ", ".join(f"{_toml_key(a)} = {_toml_value(b)}" for a, b in v.items())
                    lines.append(f"fields = {{{inner}}}")
                else:
                    lines.append(f"{k} = {_toml_value(v)}")
        return "\n".join(lines) + "\n"


_TOP_KEYS = {
    "format", "version", "name", "description", "robot", "joint_names", "reference", "time",
    "joint_map", "topics", "metadata",
}  # fmt: skip
_TOPIC_KEYS = {f.name for f in fields(TopicSpec)} - {"name"}
_TOPIC_STR = ("topic", "type", "time", "interpolation", "effort", "position_unit",
              "effort_unit", "kind", "frame", "force_unit", "torque_unit")  # fmt: skip


def bag_mapping_from_dict(d: Mapping[str, Any], *, source: str = "mapping") -> BagMapping:
    """Build a :class:`BagMapping` from the dict form of the TOML format.

    Raises:
        InputError: wrong format or version, unknown keys, wrong types, bad values.
    """
    if not isinstance(d, Mapping):
        raise InputError(f"{source}: a bag mapping is a table of keys", field=source)
    unknown = sorted(set(d) - _TOP_KEYS)
    if unknown:
        raise InputError(
            f"{source}: unknown keys {unknown}; a bag mapping has {sorted(_TOP_KEYS)}",
            field=source,
        )
    if d.get("format", FORMAT) != FORMAT:
        raise InputError(
            f"{source}: format is {d.get('format')!r}, expected {FORMAT!r}", field="format"
        )
    if d.get("version", VERSION) != VERSION:
        raise InputError(
            f"{source}: version {d.get('version')!r} is not supported (this forcesense reads "
            f"version {VERSION})",
            field="version",
        )
    topics = d.get("topics")
    if not isinstance(topics, Mapping) or not topics:
        raise InputError(f"{source}: give a [topics.<name>] table per topic", field="topics")
    specs = []
    for name, raw in topics.items():
        if not isinstance(raw, Mapping):
            raise InputError(f"{source}: topics.{name} must be a table", field=str(name))
        bad = sorted(set(raw) - _TOPIC_KEYS)
        if bad:
            raise InputError(
                f"{source}: unknown keys in [topics.{name}]: {bad}; a topic has "
                f"{sorted(_TOPIC_KEYS)}",
                field=str(name),
            )
        if "topic" not in raw:
            raise InputError(f"{source}: [topics.{name}] needs 'topic'", field=str(name))
        kw = dict(raw)
        where = f"{source}: [topics.{name}]"
        for key in _TOPIC_STR:
            if key in kw and not isinstance(kw[key], str):
                raise _bad(where, key, "a string", kw[key])
        if "required" in kw and not isinstance(kw["required"], bool):
            raise _bad(where, "required", "true or false", kw["required"])
        if "clock_offset" in kw:
            if not _is_number(kw["clock_offset"]):
                raise _bad(where, "clock_offset", "a number [s]", kw["clock_offset"])
            kw["clock_offset"] = float(kw["clock_offset"])
        if "scale" in kw:
            sc = kw["scale"]
            if _is_number(sc):
                kw["scale"] = float(sc)
            elif isinstance(sc, list) and len(sc) == 6 and all(_is_number(x) for x in sc):
                kw["scale"] = tuple(float(x) for x in sc)
            else:
                raise _bad(where, "scale", "a number or a list of six numbers", sc)
        if "fields" in kw and not (
            isinstance(kw["fields"], Mapping)
            and all(isinstance(v, str) for v in kw["fields"].values())
        ):
            raise _bad(where, "fields", "a table of stream = field path strings", kw["fields"])
        specs.append(TopicSpec(name=str(name), **kw))
    jm = d.get("joint_map", {})
    if not isinstance(jm, Mapping) or not all(isinstance(v, str) for v in jm.values()):
        raise InputError(
            f"{source}: [joint_map] is a table of bag name = model name strings",
            field="joint_map",
        )
    jn = d.get("joint_names", ())
    if not isinstance(jn, list | tuple) or not all(isinstance(j, str) for j in jn):
        raise InputError(f"{source}: joint_names must be a list of strings", field="joint_names")
    for key in ("reference", "time", "robot", "name", "description"):
        if key in d and not isinstance(d[key], str):
            raise InputError(f"{source}: {key} must be a string", field=key)
    return BagMapping(
        tuple(specs),
        reference=d.get("reference"),
        joint_names=tuple(jn),
        joint_map=dict(jm),
        robot=str(d.get("robot", "")),
        time=str(d.get("time", "header")),
        name=str(d.get("name", "")),
        description=str(d.get("description", "")),
        metadata=dict(d.get("metadata", {})),
    )


def _bad(where: str, key: str, want: str, got: Any) -> InputError:
    return InputError(f"{where} {key} must be {want}, got {got!r}", field=key)


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def read_bag_mapping_toml(path: str | os.PathLike[str]) -> BagMapping:
    """Read a bag mapping from a TOML file (format: see the module docstring).

    Raises:
        InputError: unreadable file, invalid TOML, or an invalid mapping (names the key).
    """
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{p}: cannot read the mapping: {exc.strerror}", field=str(p)) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: not valid TOML: {exc}", field=str(p)) from None
    return bag_mapping_from_dict(data, source=str(p))


# ------------------------------------------------------------------------------ layouts
class _LayoutError(Exception):
    """A message does not fit its definition (too short, unsupported type)."""


_SIZES = {
    "bool": 1, "byte": 1, "char": 1, "int8": 1, "uint8": 1, "int16": 2, "uint16": 2,
    "int32": 4, "uint32": 4, "float32": 4, "int64": 8, "uint64": 8, "float64": 8,
}  # fmt: skip
_KINDS = {
    "bool": "u", "byte": "u", "char": "u", "int8": "i", "uint8": "u", "int16": "i",
    "uint16": "u", "int32": "i", "uint32": "u", "float32": "f", "int64": "i", "uint64": "u",
    "float64": "f",
}  # fmt: skip
_NODE_BASE, _NODE_NAME, _NODE_ARRAY, _NODE_SEQUENCE = 1, 2, 3, 4


@dataclass(frozen=True)
class _Layout:
    """Where the numbers of one serialized message are.

    Attributes:
        size: the message's length [bytes].
        leaves: numeric field path → (numpy dtype string, byte offset, element count).
        strings: string field path → its value (a tuple for string arrays/sequences).
        keys: byte ranges (start, end) that must be equal for another message of the same
            size to share this layout: encapsulation header, string lengths and contents,
            sequence lengths.
    """

    size: int
    leaves: dict[str, tuple[str, int, int]]
    strings: dict[str, Any]
    keys: tuple[tuple[int, int], ...]


def _layout(fielddefs: Mapping[str, Any], msgtype: str, buf: bytes, fmt: str) -> _Layout:
    """Walk one serialized message (``fmt`` ``cdr`` or ``ros1``) along its definition."""
    leaves: dict[str, tuple[str, int, int]] = {}
    strings: dict[str, Any] = {}
    keys: list[tuple[int, int]] = []
    n = len(buf)
    if fmt == "cdr":
        if n < 4 or buf[0] != 0 or buf[1] not in (0, 1):
            raise _LayoutError("not a CDR message (bad encapsulation header)")
        order, base = ("<" if buf[1] == 1 else ">"), 4
        keys.append((0, 4))
    else:
        order, base = "<", 0
    u32 = struct.Struct(order + "I")

    def align(pos: int, a: int) -> int:
        return pos + (-(pos - base)) % a if fmt == "cdr" else pos

    def length(pos: int) -> tuple[int, int]:
        pos = align(pos, 4)
        if pos + 4 > n:
            raise _LayoutError(f"message ends at byte {n}, a length is due at byte {pos}")
        keys.append((pos, pos + 4))
        return u32.unpack_from(buf, pos)[0], pos + 4

    def string(pos: int) -> tuple[str, int]:
        start = align(pos, 4)
        size, pos = length(pos)
        end = pos + size
        if end > n:
            raise _LayoutError(f"a string of {size} bytes at byte {pos} overruns the message")
        keys[-1] = (start, end)
        raw = buf[pos : end - 1] if fmt == "cdr" and size else buf[pos:end]
        return raw.decode("utf-8", "replace"), end

    def numbers(tname: str, pos: int, path: str, count: int) -> int:
        if tname not in _SIZES:
            raise _LayoutError(f"type {tname!r} is not supported by the bulk decoder")
        size = _SIZES[tname]
        if count:
            pos = align(pos, size)
        end = pos + size * count
        if end > n:
            raise _LayoutError(f"{path}: {count} × {tname} at byte {pos} overrun the message")
        dtype = ("|" if size == 1 else order) + _KINDS[tname] + str(size)
        leaves[path] = (dtype, pos, count)
        return end

    def walk(typename: str, pos: int, prefix: str) -> int:
        if typename not in fielddefs:
            raise _LayoutError(f"no definition of {typename}")
        for fname, desc in fielddefs[typename][1]:
            pos = node(desc, pos, prefix + fname)
        return pos

    def node(desc: Any, pos: int, path: str) -> int:
        kind, detail = int(desc[0]), desc[1]
        if kind == _NODE_BASE:
            if detail[0] == "string":
                strings[path], pos = string(pos)
                return pos
            return numbers(detail[0], pos, path, 1)
        if kind == _NODE_NAME:
            return walk(detail, pos, path + ".")
        sub, count = detail
        if kind == _NODE_SEQUENCE:
            count, pos = length(pos)
        sub_kind, sub_detail = int(sub[0]), sub[1]
        if sub_kind == _NODE_BASE and sub_detail[0] != "string":
            return numbers(sub_detail[0], pos, path, count)
        if count > n:
            raise _LayoutError(f"{path}: {count} elements cannot fit in {n} bytes")
        if sub_kind == _NODE_BASE:
            vals = []
            for _ in range(count):
                val, pos = string(pos)
                vals.append(val)
            strings[path] = tuple(vals)
            return pos
        for i in range(count):
            pos = node(sub, pos, f"{path}[{i}]")
        return pos

    end = walk(msgtype, base, "")
    if end > n or (fmt == "ros1" and end != n) or n - end >= 8:
        raise _LayoutError(f"the definition covers {end} bytes, the message has {n}")
    merged: list[tuple[int, int]] = []
    for a, b in sorted(keys):
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
        else:
            merged.append((a, b))
    return _Layout(n, leaves, strings, tuple(merged))


@dataclass
class _Group:
    """Messages of one block that share a layout: their rows and their decoded numbers."""

    rows: np.ndarray
    layout: _Layout
    leaves: dict[str, np.ndarray]


def _decode_block(
    raws: Sequence[bytes | memoryview] | np.ndarray,
    msgtype: str,
    fmt: str,
    fielddefs: Mapping[str, Any],
    *,
    max_layouts: int = 64,
) -> tuple[list[_Group], list[tuple[int, str]]]:
    """Decode messages in bulk: groups of equal layout, and (row, error) of undecodable ones.

    ``raws`` is a list of messages or a (k, L) uint8 array of k messages of L bytes each.
    Numbers come back as (k, count) arrays of their own dtype (the byte order fixed).
    """
    groups: list[_Group] = []
    bad: list[tuple[int, str]] = []
    if isinstance(raws, np.ndarray):
        lengths = np.full(len(raws), raws.shape[1], np.int64)
    else:
        lengths = np.fromiter((len(r) for r in raws), dtype=np.int64, count=len(raws))
    sizes = np.unique(lengths)
    for size in sizes:
        if isinstance(raws, np.ndarray):
            idx = np.arange(len(raws))
            arr = raws
        elif len(sizes) == 1:
            idx = np.arange(len(raws))
            joined = b"".join(raws)
        else:
            idx = np.flatnonzero(lengths == size)
            joined = b"".join([raws[int(i)] for i in idx])
        if not isinstance(raws, np.ndarray):
            arr = np.frombuffer(joined, np.uint8).reshape(len(idx), int(size))
        remaining = np.arange(len(idx))
        layouts = 0
        while len(remaining):
            first = int(remaining[0])
            try:
                lay = _layout(fielddefs, msgtype, arr[first].tobytes(), fmt)
            except _LayoutError as exc:
                bad.append((int(idx[first]), str(exc)))
                remaining = remaining[1:]
                continue
            full = len(remaining) == len(idx)
            if layouts >= max_layouts:
                ok = np.zeros(len(remaining), bool)
                ok[0] = True
            else:
                cols = np.concatenate([np.arange(a, b) for a, b in lay.keys] or [np.arange(0)])
                part = arr.take(cols, axis=1) if full else arr[np.ix_(remaining, cols)]
                ok = np.all(part == arr[first, cols], axis=1)
            sel = remaining[ok]
            every = full and bool(ok.all())
            leaves = {}
            for path, (dtype, off, count) in lay.leaves.items():
                nbytes = count * np.dtype(dtype).itemsize
                part = arr[:, off : off + nbytes] if every else arr[sel, off : off + nbytes]
                vals = np.ascontiguousarray(part).view(dtype).reshape(len(sel), count)
                leaves[path] = vals.astype(vals.dtype.newbyteorder("="), copy=False)
            groups.append(_Group(idx[sel], lay, leaves))
            remaining = remaining[~ok]
            layouts += 1
    return groups, bad


def _stamp_ns(leaves: Mapping[str, np.ndarray], prefix: str = "header.stamp.") -> Any:
    """(k,) int64 header stamps [ns] of a group, or None."""
    sec, nsec = leaves.get(prefix + "sec"), leaves.get(prefix + "nanosec")
    if sec is None or nsec is None:
        return None
    return sec[:, 0].astype(np.int64) * 1_000_000_000 + nsec[:, 0].astype(np.int64)


# ------------------------------------------------------------------------------ raw sources
class _Midway(Exception):
    """rosbags failed while iterating a bag (the caller rereads it with the scanner)."""


@dataclass
class _Topic:
    """A topic of a bag: its type, serialization and message count."""

    msgtype: str
    fmt: str
    count: int


def _bag_files(path: Path) -> tuple[str, list[Path]]:
    """The bag's format (``ros1``, ``mcap``, ``sqlite3``) and its data files."""
    if not path.exists():
        raise BagError(f"{path}: no such file or folder", path=str(path))
    if path.is_dir():
        files = sorted([*path.glob("*.mcap"), *path.glob("*.db3")])
        packed = sorted([*path.glob("*.mcap.zstd"), *path.glob("*.db3.zstd")])
        if not files and not packed:
            have = ", ".join(sorted(p.name for p in path.iterdir())[:10]) or "nothing"
            raise BagError(
                f"{path}: a ROS 2 bag folder holds .mcap or .db3 files; this one holds {have}",
                path=str(path),
            )
        kinds = {p.suffix for p in files} | {Path(p.stem).suffix for p in packed}
        if len(kinds) > 1:
            raise BagError(f"{path}: mixes .mcap and .db3 files", path=str(path))
        # file-compressed bags (.zstd): rosbags reads them; the scanner cannot (files = [])
        return ("mcap" if ".mcap" in kinds else "sqlite3"), [] if packed else files
    fmt = {".bag": "ros1", ".mcap": "mcap", ".db3": "sqlite3"}.get(path.suffix.lower())
    if fmt is None:
        raise BagError(
            f"{path}: not a bag: expected a .bag (ROS 1), .db3 or .mcap file (ROS 2) or a "
            "ROS 2 bag folder",
            path=str(path),
        )
    return fmt, [path]


class _Source:
    """Messages of a bag: topics, definitions and an iterator over (topic, time, raw)."""

    format: str
    topics: dict[str, _Topic]
    fielddefs: dict[str, Any]
    damage: list[BagDamage]
    reader: str

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:  # pragma: no cover
        raise NotImplementedError

    def batches(self, topics: set[str]) -> Iterator[tuple[str, Any, Any]]:
        """(topic, raws, receive times [ns]) in blocks: lists, or (k, L) arrays and (k,)."""
        bufs: dict[str, tuple[list[Any], list[int]]] = {t: ([], []) for t in topics}
        for topic, t, raw in self.messages(topics):
            raws, ts = bufs[topic]
            raws.append(raw)
            ts.append(t)
            if len(raws) >= _BLOCK:
                yield topic, raws, ts
                bufs[topic] = ([], [])
        for topic, (raws, ts) in bufs.items():
            if raws:
                yield topic, raws, ts


class _RosbagsSource(_Source):
    """The normal path: rosbags' AnyReader."""

    def __init__(self, path: Path, fmt: str, store: Any, stack: ExitStack) -> None:
        _, highlevel = _rosbags()
        self.format, self.damage, self.reader = fmt, [], "rosbags"
        self._reader = highlevel.AnyReader([path], default_typestore=store)
        stack.enter_context(self._reader)
        self.fielddefs = {**store.fielddefs, **self._reader.typestore.fielddefs}
        self.topics = {}
        for c in self._reader.connections:
            ser = "ros1" if fmt == "ros1" else getattr(c.ext, "serialization_format", "cdr")
            t = self.topics.get(c.topic)
            if t is None:
                self.topics[c.topic] = _Topic(_normalize_type(c.msgtype), ser, c.msgcount)
            else:
                if t.msgtype != _normalize_type(c.msgtype):
                    t.msgtype = f"{t.msgtype} and {_normalize_type(c.msgtype)}"
                t.count += c.msgcount

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        conns = [c for c in self._reader.connections if c.topic in topics]
        if not conns:
            return
        it = self._reader.messages(connections=conns)
        while True:
            try:
                c, t, raw = next(it)
            except StopIteration:
                return
            except Exception as exc:  # any failure inside rosbags: reread with the scanner
                raise _Midway(f"{type(exc).__name__}: {exc}") from exc
            yield c.topic, t, raw


class _McapSource(_RosbagsSource):
    """An intact MCAP bag: opened by rosbags, messages read chunk by chunk with numpy.

    Inside a chunk, consecutive message records of one length are read as one (k, L) byte
    array (channel, log time and payload columns) instead of one Python object each.
    """

    def __init__(
        self, path: Path, files: list[Path], store: Any, stack: ExitStack
    ) -> None:  # fmt: skip
        super().__init__(path, "mcap", store, stack)
        self._files, self._stack = files, stack

    def batches(self, topics: set[str]) -> Iterator[tuple[str, Any, Any]]:
        modes = {getattr(r, "compression_mode", None) for r in self._reader.readers}
        if modes - {None, "none", ""}:  # per-message compression: rosbags decompresses
            yield from super().batches(topics)
            return
        for f in self._files:
            try:
                fh = self._stack.enter_context(f.open("rb"))
                buf = self._stack.enter_context(mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ))
                yield from _mcap_fast(buf, topics)
            except (_Cut, ValueError, OSError, struct.error) as exc:
                why = exc.why if isinstance(exc, _Cut) else str(exc)
                raise _Midway(f"{f.name}: {why}") from exc


_MIN_RUN = 16
_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"


def _mcap_fast(buf: Any, wanted: set[str]) -> Iterator[tuple[str, Any, Any]]:
    """(topic, raws, receive times) blocks of an intact MCAP file (see :class:`_McapSource`)."""
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    counter: list[Any] = [0, None]
    arrays: dict[tuple[str, int], tuple[list[np.ndarray], list[np.ndarray], list[int]]] = {}
    lists: dict[str, tuple[list[Any], list[int]]] = {}

    def flush(final: bool) -> Iterator[tuple[str, Any, Any]]:
        for key, (parts, times, rows) in arrays.items():
            if parts and (final or rows[0] >= _BLOCK):
                yield key[0], np.concatenate(parts), np.concatenate(times)
                arrays[key] = ([], [], [0])
        for topic, (raws, ts) in lists.items():
            if raws and (final or len(raws) >= _BLOCK):
                yield topic, raws, ts
                lists[topic] = ([], [])

    def take(events: Iterator[Any]) -> None:
        for ev in events:
            if ev[0] == "run":
                _, cids, times, payload = ev
                for cid in np.unique(cids):
                    topic = channels.get(int(cid))
                    if topic not in wanted:
                        continue
                    sel = cids == cid
                    parts, tt, rows = arrays.setdefault((topic, payload.shape[1]), ([], [], [0]))
                    parts.append(payload[sel] if not sel.all() else payload)
                    tt.append(times[sel])
                    rows[0] += int(sel.sum())
            elif ev[0] == "msg" and ev[1] in wanted:
                raws, ts = lists.setdefault(ev[1], ([], []))
                raws.append(ev[3])
                ts.append(ev[2])

    for ev in _mcap_records(buf, 8, len(buf), schemas, channels, counter):
        if ev[0] == "end":
            break
        if ev[0] == "chunk":
            data, crc, comp = _mcap_chunk(buf, ev[2], ev[3])
            inner = _decompress_partial(data, comp)
            if crc and zlib.crc32(inner) != crc:
                raise ValueError(f"chunk at byte {ev[1]}: checksum mismatch")
            take(_mcap_runs(inner, schemas, channels, counter))
            yield from flush(False)
        else:
            take(iter([ev]))
    yield from flush(True)


def _mcap_runs(
    data: bytes, schemas: dict[int, Any], channels: dict[int, Any], counter: list[Any]
) -> Iterator[Any]:
    """Events of a chunk's records: ``run`` (cids, log times, (k, L) payloads) or ``msg``.

    Consecutive message records of one length make a run; others come one by one.
    """
    a = np.frombuffer(data, np.uint8)
    end, pos = len(data), 0
    while pos < end:
        if pos + 9 > end:
            raise _Cut(pos, "a record header is cut off")
        op = data[pos]
        (size,) = struct.unpack_from("<Q", data, pos + 1)
        stride = 9 + size
        if pos + stride > end:
            raise _Cut(pos, f"a record of {size} bytes is cut off")
        if op != 0x05:
            yield from _mcap_records(data, pos, pos + stride, schemas, channels, counter)
            pos += stride
            continue
        nxt = pos + stride
        k = 1
        if (
            nxt + 9 <= end
            and data[nxt] == 0x05
            and data[nxt + 1 : nxt + 9] == data[pos + 1 : pos + 9]
        ):
            kmax = (end - pos) // stride
            k, win = 1, _MIN_RUN
            while k < kmax:
                m = min(kmax, win)
                rec = a[pos : pos + m * stride].reshape(m, stride)
                seg = rec[k:m]
                ok = (seg[:, 0] == 5) & np.all(seg[:, 1:9] == rec[0, 1:9], axis=1)
                if not ok.all():
                    k += int(np.argmin(ok))
                    break
                k, win = m, win * 4
        if k < _MIN_RUN:
            cid, _, log_time = struct.unpack_from("<HIQ", data, pos + 9)
            counter[0] += 1
            if cid in channels:
                yield ("msg", channels[cid], log_time, data[pos + 31 : nxt])
            pos = nxt
            continue
        block = a[pos : pos + k * stride].reshape(k, stride)
        cids = np.ascontiguousarray(block[:, 9:11]).view("<u2").ravel()
        times = np.ascontiguousarray(block[:, 15:23]).view("<u8").ravel().astype(np.int64)
        counter[0] += k
        yield ("run", cids, times, block[:, 31:])
        pos += k * stride


class _ScanSource(_Source):
    """The fallback for damaged bags: forcesense's own record scanners."""

    def __init__(self, files: list[Path], fmt: str, store: Any, stack: ExitStack, why: str) -> None:
        typesys, _ = _rosbags()
        self.format, self.reader = fmt, f"forcesense scanner (rosbags: {why})"
        self._files = files
        self._stack = stack
        self.damage = []
        self.topics = {}
        defs: dict[str, Any] = {}
        for f in files:
            for ev in self._events(f, self.damage):
                if ev[0] == "conn":
                    _, topic, msgtype, fmt_, msgdef, enc = ev
                    msgtype = _normalize_type(msgtype)
                    t = self.topics.setdefault(topic, _Topic(msgtype, fmt_, 0))
                    if t.msgtype != msgtype:
                        t.msgtype = f"{t.msgtype} and {msgtype}"
                    if msgdef:
                        try:
                            defs.update(_parse_msgdef(typesys, msgtype, msgdef, enc))
                        except (
                            Exception
                        ):  # a definition rosbags cannot parse: the known types serve
                            continue
                elif ev[0] == "msg":
                    self.topics[ev[1]].count += 1
        self.fielddefs = {**store.fielddefs, **defs}

    def _events(self, f: Path, damage: list[BagDamage]) -> Iterator[Any]:
        if self.format == "sqlite3":
            return _scan_sqlite(f, damage)
        try:
            fh = self._stack.enter_context(f.open("rb"))
            buf: Any = (
                self._stack.enter_context(mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ))
                if f.stat().st_size
                else b""
            )
        except OSError as exc:
            damage.append(BagDamage(str(f), 0, f"cannot read the file: {exc}", 0))
            return iter(())
        scan = _scan_ros1 if self.format == "ros1" else _scan_mcap
        return scan(buf, str(f), damage)

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        for f in self._files:
            for ev in self._events(f, []):
                if ev[0] == "msg" and ev[1] in topics:
                    raw = ev[3]
                    if raw[:4] == _ZSTD_MAGIC:  # rosbag2's per-message compression
                        try:
                            raw = _decompress_partial(bytes(raw), "zstd")
                        except Exception:  # not compressed after all: the decoder decides
                            raw = ev[3]
                    yield ev[1], ev[2], raw


def _parse_msgdef(typesys: Any, msgtype: str, text: str, enc: str) -> dict[str, Any]:
    """Type definitions from a message definition text (``msg`` or ``idl``)."""
    if enc == "idl":
        sep = "=" * 80 + "\n"
        typs: dict[str, Any] = {}
        parts = text.split(sep)[1:] if text.startswith(sep + "IDL: ") else [text]
        for part in parts:
            body = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
            typs.update(typesys.get_types_from_idl(body))
        return typs
    return dict(typesys.get_types_from_msg(text, msgtype))


class _Cut(Exception):
    """A record runs past the end of the data (or is malformed) at byte ``offset``.

    ``op`` is the record's opcode (MCAP) or header fields (ROS 1), ``body`` where its body or
    data starts, so that a cut chunk can still give up what it holds.
    """

    def __init__(self, offset: int, why: str, op: Any = None, body: int = 0) -> None:
        super().__init__(why)
        self.offset, self.why, self.op, self.body = offset, why, op, body


def _ros1_fields(buf: Any, pos: int, end: int) -> dict[str, bytes]:
    """The ``name=value`` fields of a ROS 1 record header."""
    out: dict[str, bytes] = {}
    while pos < end:
        if pos + 4 > end:
            raise ValueError("a header field length is cut off")
        (size,) = struct.unpack_from("<I", buf, pos)
        pos += 4
        if pos + size > end:
            raise ValueError("a header field overruns its header")
        name, sep, value = bytes(buf[pos : pos + size]).partition(b"=")
        if not sep:
            raise ValueError("a header field has no '='")
        out[name.decode("ascii", "replace")] = value
        pos += size
    return out


def _ros1_records(
    buf: Any, start: int, end: int
) -> Iterator[tuple[int, dict[str, bytes], int, int]]:
    """(offset, header fields, data start, data end) of the ROS 1 records in buf[start:end].

    Raises _Cut (with the offset in its args) at a record cut off by the end of the data.
    """
    pos = start
    while pos < end:
        if pos + 4 > end:
            raise _Cut(pos, "a record header length is cut off")
        (hlen,) = struct.unpack_from("<I", buf, pos)
        hs, he = pos + 4, pos + 4 + hlen
        if he + 4 > end:
            raise _Cut(pos, f"a record header of {hlen} bytes is cut off")
        try:
            hdr = _ros1_fields(buf, hs, he)
        except ValueError as exc:
            raise _Cut(pos, f"malformed record header: {exc}") from None
        (dlen,) = struct.unpack_from("<I", buf, he)
        ds, de = he + 4, he + 4 + dlen
        if de > end:
            raise _Cut(pos, f"a record of {dlen} data bytes is cut off", hdr, ds)
        yield pos, hdr, ds, de
        pos = de


def _ros1_time(value: bytes) -> int:
    sec, nsec = struct.unpack("<II", value[:8])
    return sec * 1_000_000_000 + nsec


def _ros1_inner(
    data: Any, conns: dict[int, str], file: str, base: int, counter: list[Any]
) -> Iterator[Any]:
    """Events of the records inside a (decompressed) ROS 1 chunk; stops where it is cut."""
    try:
        for _, hdr, ds, de in _ros1_records(data, 0, len(data)):
            op = hdr.get("op", b"")
            if op == b"\x07":
                yield from _ros1_conn(hdr, data[ds:de], conns)
            elif op == b"\x02":
                cid = struct.unpack("<I", hdr["conn"][:4])[0]
                t = _ros1_time(hdr["time"])
                counter[0] += 1
                counter[1] = t
                if cid in conns:
                    yield ("msg", conns[cid], t, bytes(data[ds:de]))
    except _Cut as exc:
        raise _Cut(base, exc.why) from None
    except (KeyError, ValueError, struct.error) as exc:
        raise _Cut(base, f"malformed record ({exc})") from None


def _ros1_conn(hdr: dict[str, bytes], data: Any, conns: dict[int, str]) -> Iterator[Any]:
    cid = struct.unpack("<I", hdr["conn"][:4])[0]
    info = _ros1_fields(data, 0, len(data))
    topic = (info.get("topic") or hdr.get("topic", b"")).decode("utf-8", "replace")
    if cid not in conns:
        conns[cid] = topic
        yield (
            "conn",
            topic,
            info.get("type", b"").decode("utf-8", "replace"),
            "ros1",
            info.get("message_definition", b"").decode("utf-8", "replace"),
            "msg",
        )


def _decompress_partial(data: bytes, compression: str) -> bytes:
    """As much of a (possibly cut) compressed block as decompresses."""
    if compression in ("none", ""):
        return data
    if compression == "bz2":
        return bz2.BZ2Decompressor().decompress(data)
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]  # a dependency of rosbags

        return bytes(lz4.frame.LZ4FrameDecompressor().decompress(data))
    if compression == "zstd":
        try:
            from compression import zstd  # type: ignore[import-not-found]
        except ImportError:
            from backports import zstd  # type: ignore[import-not-found,no-redef]
        return bytes(zstd.ZstdDecompressor().decompress(data))
    raise ValueError(f"unsupported compression {compression!r}")


def _scan_ros1(buf: Any, file: str, damage: list[BagDamage]) -> Iterator[Any]:
    """Events (``conn``, ``msg``) of a ROS 1 bag, record by record, recording damage."""
    if bytes(buf[:13]) != b"#ROSBAG V2.0\n":
        damage.append(
            BagDamage(file, 0, "not a ROS 1 bag (it does not start with '#ROSBAG V2.0')", 0)
        )
        return
    conns: dict[int, str] = {}
    counter: list[Any] = [0, None]
    pos, end = 13, len(buf)
    indexed = False
    try:
        for off, hdr, ds, de in _ros1_records(buf, pos, end):
            pos = off
            op = hdr.get("op", b"")
            if op == b"\x05":
                comp = hdr.get("compression", b"none").decode("ascii", "replace")
                try:
                    data = _decompress_partial(bytes(buf[ds:de]), comp)
                    yield from _ros1_inner(data, conns, file, off, counter)
                except _Cut as exc:
                    damage.append(
                        BagDamage(file, off, f"corrupt chunk: {exc.why}", counter[0], counter[1],
                                  resumed=True)
                    )  # fmt: skip
                except Exception as exc:  # decompressor errors: skip the chunk
                    damage.append(
                        BagDamage(file, off, f"corrupt chunk ({comp}): {exc}", counter[0],
                                  counter[1], resumed=True)
                    )  # fmt: skip
            elif op == b"\x07":
                yield from _ros1_conn(hdr, buf[ds:de], conns)
            elif op == b"\x02":
                yield from _ros1_inner(buf[off:de], conns, file, off, counter)
            elif op == b"\x06":
                indexed = True
            pos = de
    except _Cut as exc:
        off, why = exc.offset, exc.why
        if isinstance(exc.op, dict) and exc.op.get("op") == b"\x05":
            ds = exc.body
            comp = exc.op.get("compression", b"none").decode("ascii", "replace")
            try:
                data = _decompress_partial(bytes(buf[ds:end]), comp)
                yield from _ros1_inner(data, conns, file, off, counter)
            except Exception:  # the cut chunk yields what it can
                pass
            why = f"the file ends inside a chunk ({end - ds} of its bytes are present)"
        damage.append(BagDamage(file, off, why, counter[0], counter[1]))
        return
    except (KeyError, struct.error) as exc:
        damage.append(BagDamage(file, pos, f"malformed record ({exc})", counter[0], counter[1]))
        return
    if not indexed:
        damage.append(
            BagDamage(file, end, "the file ends without the bag's index (cut short, or the "
                      "recorder was stopped before it closed the bag)", counter[0], counter[1])
        )  # fmt: skip


_MCAP_MAGIC = b"\x89MCAP0\r\n"


def _mcap_str(buf: Any, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + n]).decode("utf-8", "replace"), pos + 4 + n


def _mcap_records(
    buf: Any, start: int, end: int, schemas: dict[int, Any], channels: dict[int, Any],
    counter: list[Any],
) -> Iterator[Any]:  # fmt: skip
    """Events of MCAP records in buf[start:end]; raises _Cut(offset, why, op, body)."""
    pos = start
    while pos < end:
        if pos + 9 > end:
            raise _Cut(pos, "a record header is cut off", 0, pos)
        op = buf[pos]
        (size,) = struct.unpack_from("<Q", buf, pos + 1)
        body, rend = pos + 9, pos + 9 + size
        if rend > end:
            raise _Cut(pos, f"a record of {size} bytes (opcode {op:#04x}) is cut off", op, body)
        if op == 0x03:
            (sid,) = struct.unpack_from("<H", buf, body)
            name, p = _mcap_str(buf, body + 2)
            enc, p = _mcap_str(buf, p)
            (n,) = struct.unpack_from("<I", buf, p)
            schemas[sid] = (name, enc, bytes(buf[p + 4 : p + 4 + n]).decode("utf-8", "replace"))
        elif op == 0x04:
            cid, sid = struct.unpack_from("<HH", buf, body)
            topic, p = _mcap_str(buf, body + 4)
            menc, p = _mcap_str(buf, p)
            if cid not in channels:
                name, enc, text = schemas.get(sid, ("", "", ""))
                channels[cid] = topic
                yield ("conn", topic, name, menc, text, "idl" if enc == "ros2idl" else "msg")
        elif op == 0x05:
            cid, _, log_time = struct.unpack_from("<HIQ", buf, body)
            counter[0] += 1
            counter[1] = log_time
            if cid in channels:
                yield ("msg", channels[cid], log_time, bytes(buf[body + 22 : rend]))
        elif op == 0x06:
            yield ("chunk", pos, body, rend)
        elif op in (0x02, 0x0F):
            yield ("end", pos)
            return
        pos = rend


def _mcap_chunk(buf: Any, body: int, end: int) -> tuple[bytes, int, str]:
    """(records, uncompressed crc, compression) of a chunk body (possibly cut)."""
    _, crc = struct.unpack_from("<QI", buf, body + 16)
    comp, p = _mcap_str(buf, body + 28)
    (n,) = struct.unpack_from("<Q", buf, p)
    data = bytes(buf[p + 8 : min(p + 8 + n, end)])
    return data, crc, comp


def _scan_mcap(buf: Any, file: str, damage: list[BagDamage]) -> Iterator[Any]:
    """Events (``conn``, ``msg``) of an MCAP file, record by record, recording damage."""
    if bytes(buf[:8]) != _MCAP_MAGIC:
        damage.append(BagDamage(file, 0, "not an MCAP file (bad magic bytes)", 0))
        return
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    counter: list[Any] = [0, None]
    end = len(buf)
    pos = 8
    try:
        for ev in _mcap_records(buf, 8, end, schemas, channels, counter):
            if ev[0] == "end":
                return
            if ev[0] != "chunk":
                yield ev
                continue
            pos, body, rend = ev[1], ev[2], ev[3]
            try:
                data, crc, comp = _mcap_chunk(buf, body, rend)
                inner = _decompress_partial(data, comp)
                if crc and zlib.crc32(inner) != crc:
                    raise ValueError("chunk checksum mismatch")
                yield from _mcap_records(inner, 0, len(inner), schemas, channels, counter)
            except _Cut as exc:
                damage.append(BagDamage(file, pos, f"corrupt chunk: {exc.why}",
                                        counter[0], counter[1], resumed=True))  # fmt: skip
            except Exception as exc:  # decompression, checksum, malformed records
                damage.append(BagDamage(file, pos, f"corrupt chunk: {exc}", counter[0],
                                        counter[1], resumed=True))  # fmt: skip
        damage.append(BagDamage(file, end, "the file ends without an MCAP footer (cut short?)",
                                counter[0], counter[1]))  # fmt: skip
    except _Cut as exc:
        off, why, op, body = exc.offset, exc.why, exc.op, exc.body
        if op == 0x06:
            try:
                data, _, comp = _mcap_chunk(buf, body, end)
                inner = _decompress_partial(data, comp)
                yield from _mcap_records(inner, 0, len(inner), schemas, channels, counter)
            except Exception:  # the cut chunk yields what it can
                pass
            why = "the file ends inside a chunk"
        damage.append(BagDamage(file, off, why, counter[0], counter[1]))
    except struct.error as exc:
        damage.append(BagDamage(file, pos, f"malformed record ({exc})", counter[0], counter[1]))


def _varint(buf: bytes, pos: int) -> tuple[int, int]:
    """An sqlite varint at ``pos``: (value, next position)."""
    val = 0
    for i in range(9):
        byte = buf[pos + i]
        if i == 8:
            return (val << 8) | byte, pos + 9
        val = (val << 7) | (byte & 0x7F)
        if byte < 0x80:
            return val, pos + i + 1
    raise ValueError("bad varint")  # pragma: no cover - the loop always returns


def _sqlite_leaf_rows(data: bytes, after: int) -> Iterator[tuple[int, int, int, bytes]]:
    """(rowid, topic_id, timestamp, data) of message-shaped rows on intact table-leaf pages.

    The salvage path for an sqlite3 file whose b-tree is cut: every complete page is parsed
    as in the sqlite file format (table leaf pages, type 0x0D; overflow chains followed while
    their pages exist); records of the shape ``(NULL, int, int, blob)`` with a rowid above
    ``after`` are rosbag2 messages.
    """
    if len(data) < 100 or not data.startswith(b"SQLite format 3\x00"):
        return
    (page_size,) = struct.unpack_from(">H", data, 16)
    page_size = 65536 if page_size == 1 else page_size
    usable = page_size - data[20]
    n_pages = len(data) // page_size
    max_local = usable - 35
    min_local = (usable - 12) * 32 // 255 - 23
    ints = {1: 1, 2: 2, 3: 3, 4: 4, 5: 6, 6: 8, 8: 0, 9: 0}  # serial type: bytes (8, 9: 0, 1)
    for page in range(n_pages):
        base = page * page_size
        hdr = base + (100 if page == 0 else 0)
        if data[hdr] != 0x0D:
            continue
        (n_cells,) = struct.unpack_from(">H", data, hdr + 3)
        for c in range(n_cells):
            try:
                (cell,) = struct.unpack_from(">H", data, hdr + 8 + 2 * c)
                size, pos = _varint(data, base + cell)
                rowid, pos = _varint(data, pos)
                if rowid <= after:
                    continue
                if size <= max_local:
                    payload = data[pos : pos + size]
                else:
                    local = min_local + (size - min_local) % (usable - 4)
                    local = local if local <= max_local else min_local
                    parts = [data[pos : pos + local]]
                    (nxt,) = struct.unpack_from(">I", data, pos + local)
                    got = local
                    while got < size and 0 < nxt <= n_pages:
                        o = (nxt - 1) * page_size
                        take = min(usable - 4, size - got)
                        parts.append(data[o + 4 : o + 4 + take])
                        got += take
                        (nxt,) = struct.unpack_from(">I", data, o)
                    if got < size:
                        continue  # an overflow page is lost
                    payload = b"".join(parts)
                hsize, p = _varint(payload, 0)
                types = []
                while p < hsize:
                    st, p = _varint(payload, p)
                    types.append(st)
                if len(types) != 4 or types[0] != 0 or types[1] not in ints:
                    continue
                if types[2] not in ints or types[3] < 12 or types[3] % 2:
                    continue
                o = hsize
                vals = []
                for st in types[1:3]:
                    n = ints[st]
                    vals.append(
                        st - 8
                        if st >= 8
                        else int.from_bytes(payload[o : o + n], "big", signed=True)
                    )
                    o += n
                blob = payload[o : o + (types[3] - 12) // 2]
                yield rowid, vals[0], vals[1], blob
            except (IndexError, ValueError, struct.error):
                continue


def _scan_sqlite(path: Path, damage: list[BagDamage]) -> Iterator[Any]:
    """Events of a rosbag2 sqlite3 file: rows in id order, then what leaf pages still hold."""
    n, last, last_id = 0, None, 0
    with ExitStack() as stack:
        tmp: Path | None = None
        try:
            size = path.stat().st_size
            with path.open("rb") as fh:
                head = fh.read(100)
            (page_size,) = struct.unpack_from(">H", head, 16) if len(head) >= 18 else (0,)
            page_size = 65536 if page_size == 1 else page_size
            declared = struct.unpack_from(">I", head, 28)[0] if len(head) >= 32 else 0
        except OSError as exc:
            damage.append(BagDamage(str(path), None, f"cannot read the file: {exc}", 0))
            return
        cut = bool(page_size) and size < declared * page_size
        open_path = path
        if cut:
            # sqlite refuses a file shorter than its header says: a copy cut to whole pages,
            # with the page count that is there, still opens
            import tempfile

            folder = Path(stack.enter_context(tempfile.TemporaryDirectory()))
            tmp = folder / path.name
            with path.open("rb") as fh:
                data = bytearray(fh.read((size // page_size) * page_size))
            data[28:32] = struct.pack(">I", len(data) // page_size)
            tmp.write_bytes(bytes(data))
            open_path = tmp
        try:
            con = sqlite3.connect(f"{open_path.resolve().as_uri()}?mode=ro", uri=True)
            stack.callback(con.close)
            rows = con.execute("SELECT id, name, type, serialization_format FROM topics").fetchall()
            defs: dict[str, tuple[str, str]] = {}
            tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master")}
            if "message_definitions" in tables:
                for typ, enc, text in con.execute(
                    "SELECT topic_type, encoding, encoded_message_definition "
                    "FROM message_definitions"
                ):
                    defs[typ] = (text, "idl" if enc == "ros2idl" else "msg")
        except sqlite3.Error as exc:
            damage.append(BagDamage(str(path), None, f"cannot read the topics table: {exc}", 0))
            return
        names: dict[int, str] = {}
        for tid, name, typ, ser in rows:
            names[tid] = name
            text, enc = defs.get(typ, ("", "msg"))
            yield ("conn", name, typ, ser, text, enc)
        broken = None
        try:
            cur = con.execute("SELECT id, topic_id, timestamp, data FROM messages ORDER BY id")
            for mid, tid, ts, data_ in cur:
                n += 1
                last, last_id = int(ts), int(mid)
                if tid in names:
                    yield ("msg", names[tid], int(ts), bytes(data_))
        except sqlite3.Error as exc:
            broken = str(exc)
        short = (
            f"the file is cut short ({size // page_size} of its {declared} pages are present); "
            if cut
            else ""
        )
        if broken is None:
            if cut:
                damage.append(
                    BagDamage(str(path), size, short + "every message was still readable", n, last)
                )
            return
        recovered = 0
        raw = open_path.read_bytes()
        for _, tid, ts, blob in _sqlite_leaf_rows(raw, last_id):
            recovered += 1
            if tid in names:
                yield ("msg", names[tid], ts, blob)
        damage.append(
            BagDamage(
                str(path), size if cut else None, f"{short}the messages table breaks after id "
                f"{last_id} ({broken}); {recovered} more message(s) recovered from its intact "
                "pages", n + recovered, last, resumed=not cut,
            )
        )  # fmt: skip


def _open_source(path: Path, store: Any, stack: ExitStack, *, scan: str | None = None) -> _Source:
    """The bag's messages through rosbags, or through the scanner when rosbags fails."""
    fmt, files = _bag_files(path)
    if scan is None:
        try:
            if fmt == "mcap" and files:
                return _McapSource(path, files, store, stack)
            return _RosbagsSource(path, fmt, store, stack)
        except Exception as exc:  # rosbags' errors (damaged files, bad indexes)
            scan = f"{type(exc).__name__}: {exc}"
    if not files:
        raise BagError(
            f"{path}: rosbags cannot read this bag ({scan}), and its files are compressed "
            "(.zstd), which forcesense cannot scan for what is readable; decompress them "
            "(zstd -d) and read again",
            path=str(path),
        )
    return _ScanSource(files, fmt, store, stack, scan)


def bag_topics(path: str | os.PathLike[str]) -> dict[str, tuple[str, int]]:
    """``{topic: (message type, message count)}`` of a bag (what ``rosbag info`` lists).

    Raises:
        BagError: not a bag. MissingDependencyError: rosbags is not installed.
    """
    p = Path(path)
    ros = 1 if _bag_files(p)[0] == "ros1" else 2
    with ExitStack() as stack:
        src = _open_source(p, typestore(ros), stack)
        return {k: (v.msgtype, v.count) for k, v in sorted(src.topics.items())}


# ------------------------------------------------------------------------------ decoding
class _Joints:
    """The model's joint order, fixed up front or taken from the first JointState."""

    def __init__(self, names: Sequence[str], joint_map: Mapping[str, str]) -> None:
        self.names: tuple[str, ...] = tuple(names)
        self.joint_map = dict(joint_map)


@dataclass
class _Decoded:
    """A topic's messages after decoding (before time selection)."""

    recv: np.ndarray
    stamp: np.ndarray | None
    signals: dict[str, np.ndarray]
    report: dict[str, Any]


class _Decoder:
    """Decodes one topic's messages block by block into named signals."""

    def __init__(
        self, spec: TopicSpec, info: _Topic, fielddefs: Mapping[str, Any], joints: _Joints,
        path: str,
    ) -> None:  # fmt: skip
        self.spec, self.info, self.fielddefs, self.joints, self.path = (
            spec, info, fielddefs, joints, path,
        )  # fmt: skip
        self.msgtype = info.msgtype
        self.blocks: list[tuple[np.ndarray, np.ndarray | None, dict[str, np.ndarray]]] = []
        self.report: dict[str, Any] = {
            "topic": spec.topic,
            "type": info.msgtype,
            "messages_in_bag": info.count,
            "undecodable_messages": 0,
        }
        self.frames: set[str] = set()
        self.bag_names: tuple[str, ...] | None = None
        if self.msgtype == JOINT_STATE and not spec.fields:
            self.kind = "joint"
        elif self.msgtype in (WRENCH_STAMPED, WRENCH) and not spec.fields:
            self.kind = "wrench"
        else:
            self.kind = "fields"
            self.field_map = dict(spec.fields)
            if not self.field_map and self.msgtype == FRANKA_STATE:
                defs = {f for f, _ in fielddefs[FRANKA_STATE][1]}
                self.field_map = {
                    k: (v if v in defs else v.lower()) for k, v in _FRANKA_DEFAULT_FIELDS.items()
                }
            if not self.field_map:
                raise BagTypeError(
                    f"{path}: topic {spec.topic!r} has type {self.msgtype}; forcesense reads "
                    f"{JOINT_STATE}, {WRENCH_STAMPED}, {WRENCH} and {FRANKA_STATE}, or any "
                    "type with numeric fields named by the topic's fields table (e.g. "
                    'fields = {q = "position"})',
                    msgtype=self.msgtype,
                    path=path,
                    field=spec.name,
                )

    def add(self, raws: Any, recv: Any) -> None:
        groups, bad = _decode_block(raws, self.msgtype, self.info.fmt, self.fielddefs)
        if bad:
            self.report["undecodable_messages"] += len(bad)
            self.report.setdefault("first_undecodable", bad[0][1])
        k = len(raws)
        r = np.asarray(recv, np.int64)
        outs: list[tuple[_Group, dict[str, np.ndarray]]] = []
        for g in groups:
            o = self._interpret(g)
            if o is not None:
                outs.append((g, o))
        if (
            len(outs) == 1
            and len(outs[0][0].rows) == k
            and bool(np.all(outs[0][0].rows == np.arange(k)))
        ):
            g, o = outs[0]  # the common case: one layout for the whole block, in order
            self.blocks.append((r, _stamp_ns(g.leaves), o))
            return
        keep = np.zeros(k, bool)
        stamp = np.zeros(k, np.int64)
        has_stamp = True
        sig: dict[str, np.ndarray] = {}
        for g, out in outs:
            keep[g.rows] = True
            st = _stamp_ns(g.leaves)
            if st is None:
                has_stamp = False
            else:
                stamp[g.rows] = st
            for name, vals in out.items():
                if name not in sig:
                    sig[name] = np.full((k, vals.shape[1]), np.nan)
                elif sig[name].shape[1] != vals.shape[1]:
                    raise BagError(
                        f"{self.path}: topic {self.spec.topic!r}: {name} has "
                        f"{sig[name].shape[1]} values in some messages and {vals.shape[1]} in "
                        "others",
                        path=self.path,
                        field=self.spec.name,
                    )
                sig[name][g.rows] = vals
        self.blocks.append(
            (r[keep], stamp[keep] if has_stamp else None, {n: v[keep] for n, v in sig.items()})
        )

    def _interpret(self, g: _Group) -> dict[str, np.ndarray] | None:
        if self.kind == "joint":
            return self._joint(g)
        if self.kind == "wrench":
            pre = "wrench." if self.msgtype == WRENCH_STAMPED else ""
            cols = [g.leaves[f"{pre}{a}.{c}"][:, 0] for a in ("force", "torque") for c in "xyz"]
            frame = g.layout.strings.get("header.frame_id")
            if frame is not None:
                self.frames.add(frame)
            return {"wrench": np.column_stack(cols).astype(float)}
        out = {}
        for name, path in self.field_map.items():
            sign = -1.0 if path.startswith("-") else 1.0
            leaf = g.leaves.get(path.lstrip("-"))
            if leaf is None:
                have = sorted(p for p in g.leaves if not p.startswith("header."))
                raise BagTypeError(
                    f"{self.path}: topic {self.spec.topic!r} ({self.msgtype}) has no numeric "
                    f"field {path.lstrip('-')!r}; its numeric fields are {have}",
                    msgtype=self.msgtype,
                    path=self.path,
                    field=self.spec.name,
                )
            out[name] = sign * leaf.astype(float)
        return out

    def _joint(self, g: _Group) -> dict[str, np.ndarray] | None:
        raw_names = tuple(g.layout.strings.get("name", ()))
        names = tuple(self.joints.joint_map.get(n, n) for n in raw_names)
        if not self.joints.names:
            if not names:
                raise JointNameError(
                    f"{self.path}: topic {self.spec.topic!r}: the JointState messages name no "
                    "joints; give joint_names (in the bag's column order)",
                    bag_names=(),
                    model_names=(),
                    path=self.path,
                )
            self.joints.names = names
        model = self.joints.names
        if not names and len(g.leaves["position"][0]) == len(model):
            names = model  # an anonymous JointState in the model's order
        self.bag_names = self.bag_names or raw_names
        missing = [j for j in model if j not in names]
        if len(missing) == len(model):
            self.report["skipped_other_joints"] = self.report.get("skipped_other_joints", 0) + len(
                g.rows
            )
            self.report.setdefault("other_joint_names", list(raw_names))
            return None
        if missing:
            raise JointNameError(
                f"{self.path}: topic {self.spec.topic!r}: the bag's joints {list(names)} lack "
                f"{missing} of the model's {list(model)}; map the bag's names with [joint_map] "
                "(bag name = model name) or give joint_names that the bag has",
                bag_names=names,
                model_names=model,
                path=self.path,
            )
        idx = [names.index(j) for j in model]
        out = {}
        for field_name in ("position", "velocity", "effort"):
            vals = g.leaves[field_name]
            if vals.shape[1] == 0:
                continue
            if vals.shape[1] != len(names):
                raise BagError(
                    f"{self.path}: topic {self.spec.topic!r}: a JointState names "
                    f"{len(names)} joints but has {vals.shape[1]} {field_name} values",
                    path=self.path,
                    field=field_name,
                )
            out[field_name] = vals[:, idx].astype(float)
        if "position" not in out:
            raise BagError(
                f"{self.path}: topic {self.spec.topic!r}: JointState messages without positions "
                "(an estimate bag? read effort-only JointStates with fields = "
                '{tau_ext = "effort"})',
                path=self.path,
                field="position",
            )
        return out

    def finish(self) -> _Decoded:
        recv = np.concatenate([b[0] for b in self.blocks]) if self.blocks else np.zeros(0, int)
        stamps = [b[1] for b in self.blocks]
        stamp = (
            np.concatenate([s for s in stamps if s is not None])
            if stamps and all(s is not None for s in stamps)
            else None
        )
        names = sorted({n for b in self.blocks for n in b[2]})
        sig = {}
        for n in names:
            parts = []
            for b in self.blocks:
                if n in b[2]:
                    parts.append(b[2][n])
                else:
                    width = next(bb[2][n].shape[1] for bb in self.blocks if n in bb[2])
                    parts.append(np.full((len(b[0]), width), np.nan))
            sig[n] = parts[0] if len(parts) == 1 else np.concatenate(parts)
        if self.kind == "wrench":
            self.report["frame_ids"] = sorted(self.frames)
        if self.bag_names is not None:
            self.report["bag_joint_names"] = list(self.bag_names)
        return _Decoded(recv, stamp, sig, self.report)


# ------------------------------------------------------------------------------ loading
@dataclass(frozen=True, eq=False)
class BagLog:
    """A bag's streams, before alignment (see :func:`load_bag`).

    Attributes:
        path: the bag. format: ``ros1``, ``mcap`` or ``sqlite3``.
        mapping: the mapping used (given or found).
        streams: ``{"<key>.<kind>": LogStream}``, values in SI, time stamps [s] relative to
            ``t0_ns`` on the stream's own clock (``LogStream.t`` adds its clock offset).
        reference: the reference stream's name.
        joint_names: the joint columns' names (model order).
        t0_ns: the time origin [ns] (Unix time for real bags): ``stamp = t0_ns + t · 1e9``.
        topics: per topic key what reading found (type, counts, time source, frames, ...).
        damage: where the bag is damaged (empty for an intact bag).
        reader: ``rosbags``, or the scanner and why rosbags could not read the bag.
    """

    path: Path
    format: str
    mapping: BagMapping
    streams: dict[str, LogStream]
    reference: str
    joint_names: tuple[str, ...]
    t0_ns: int
    topics: dict[str, dict[str, Any]]
    damage: tuple[BagDamage, ...]
    reader: str

    def metadata(self) -> dict[str, Any]:
        """What a :class:`Recording` records about the bag (JSON-able)."""
        return {
            "path": str(self.path),
            "format": self.format,
            "reader": self.reader,
            "t0_ns": int(self.t0_ns),
            "reference": self.reference,
            "topics": self.topics,
            "damage": [d.to_dict() for d in self.damage],
        }

    def align(self, **kw: Any) -> AlignedLog:
        """:func:`~forcesense.io.logs.align_streams` onto the reference stream's stamps."""
        return align_streams(self.streams, reference=self.reference, **kw)

    def to_recording(
        self,
        *,
        robot: str | None = None,
        streams: Sequence[str] | None = None,
        offsets: Mapping[str, float] | None = None,
        match: Mapping[str, ArrayLike] | None = None,
        max_lag: float = 0.25,
        gap_factor: float = 3.0,
        edge_tolerance: float = 0.25,
    ) -> Recording:
        """Align the streams and build the :class:`Recording` (metadata ``"bag"`` added).

        Arguments as :func:`~forcesense.io.logs.align_streams` and
        :meth:`~forcesense.io.logs.AlignedLog.to_recording`; ``robot`` defaults to the
        mapping's.

        Raises:
            RecordingError: no q/dq stream, two streams of one kind (pick with ``streams``),
                no overlap.
        """
        aligned = self.align(
            offsets=offsets,
            match=match,
            max_lag=max_lag,
            gap_factor=gap_factor,
            edge_tolerance=edge_tolerance,
        )
        return aligned.to_recording(
            self.joint_names,
            robot=self.mapping.robot if robot is None else robot,
            streams=streams,
            metadata={"bag": self.metadata()},
        )


def _auto_mapping(topics: Mapping[str, _Topic], path: str) -> BagMapping:
    """A mapping for a bag with one joint topic (and at most one wrench topic)."""
    by_type: dict[str, list[str]] = {}
    for name, t in topics.items():
        by_type.setdefault(t.msgtype, []).append(name)
    listing = _listing(topics)
    joints = by_type.get(JOINT_STATE, [])
    if len(joints) > 1:
        joints = [j for j in joints if j.rstrip("/").endswith("joint_states")] or joints
    if len(joints) > 1:
        raise BagTopicError(
            f"{path}: several JointState topics ({joints}); give a mapping that says which is "
            f"the robot's. The bag holds: {listing}",
            topic=joints[0],
            available={k: v.msgtype for k, v in topics.items()},
            path=path,
        )
    specs = []
    if joints:
        specs.append(TopicSpec("joint_states", joints[0]))
    elif len(by_type.get(FRANKA_STATE, [])) == 1:
        specs.append(TopicSpec("franka_state", by_type[FRANKA_STATE][0]))
    else:
        raise BagTopicError(
            f"{path}: no sensor_msgs/JointState or franka_msgs/FrankaState topic; give a mapping "
            f"(fields = ... for other types). The bag holds: {listing}",
            topic="",
            available={k: v.msgtype for k, v in topics.items()},
            path=path,
        )
    wrenches = by_type.get(WRENCH_STAMPED, [])
    if len(wrenches) == 1:
        specs.append(TopicSpec("wrench", wrenches[0], required=False))
    return BagMapping(tuple(specs), description="found in the bag (no mapping given)")


def _listing(topics: Mapping[str, _Topic]) -> str:
    return (
        "; ".join(f"{k} ({v.msgtype}, {v.count} messages)" for k, v in sorted(topics.items()))
        or "no topics"
    )


def load_bag(
    path: str | os.PathLike[str],
    mapping: BagMapping | str | os.PathLike[str] | None = None,
    *,
    robot: Any = None,
    joint_names: Sequence[str] | None = None,
    time: str | None = None,
    time_origin: str | int = "start",
    strict: bool = False,
    extra_types: Mapping[str, str] | None = None,
) -> BagLog:
    """Read the topics of a mapping from a bag into streams (see the module docstring).

    Args:
        path: a ``.bag``, ``.db3`` or ``.mcap`` file, or a ROS 2 bag folder.
        mapping: a :class:`BagMapping`, a TOML file of one, or None to find the topics
            (one JointState, or one FrankaState, topic; a single WrenchStamped topic too).
        robot: a robot model (:class:`~forcesense.robot.RobotModel`, anything with
            ``joint_names`` and ``name``): its joint order is the columns' order.
        joint_names: the columns' order (overrides the robot's and the mapping's).
        time: ``"header"`` or ``"receive"`` for every topic (overrides the mapping).
        time_origin: ``"start"`` (the reference stream's first stamp), ``"absolute"`` (0:
            Unix time) or an origin [ns].
        strict: raise :class:`BagCorruptError` on damage instead of reading what is readable.
        extra_types: definitions of message types the bag does not embed
            (``{"pkg/msg/Type": ".msg text"}``).

    Raises:
        BagError: not a bag, bad signals. BagTopicError: a required topic is missing (lists
            those present). EmptyTopicError: a required topic has no readable message.
        BagTypeError: an unreadable or unexpected message type. JointNameError: joint names
            that do not match. BagCorruptError: damage with ``strict``, or nothing readable.
        MissingDependencyError: rosbags is not installed.
    """
    p = Path(path)
    if mapping is not None and not isinstance(mapping, BagMapping):
        mapping = read_bag_mapping_toml(mapping)
    if time is not None:
        _choice(time, _TIMES, "time")
    if not (time_origin in ("start", "absolute") or _is_int(time_origin)):
        raise InputError(
            "time_origin must be 'start', 'absolute' or an integer [ns]", field="time_origin"
        )
    ros = 1 if _bag_files(p)[0] == "ros1" else 2
    store = typestore(ros, extra_types)
    try:
        with ExitStack() as stack:
            src = _open_source(p, store, stack)
            return _load(p, src, mapping, robot, joint_names, time, time_origin, strict)
    except _Midway as exc:
        with ExitStack() as stack:
            src = _open_source(p, store, stack, scan=str(exc))
            return _load(p, src, mapping, robot, joint_names, time, time_origin, strict)


def _is_int(v: Any) -> bool:
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def _load(
    p: Path,
    src: _Source,
    mapping: BagMapping | None,
    robot: Any,
    joint_names: Sequence[str] | None,
    time: str | None,
    time_origin: str | int,
    strict: bool,
) -> BagLog:
    path = str(p)
    if strict and src.damage:
        _raise_damage(path, src)
    if src.damage and not any(t.count for t in src.topics.values()):
        raise BagCorruptError(
            f"{path} holds nothing readable: " + "; ".join(d.describe() for d in src.damage),
            damage=src.damage,
            messages_read=0,
            path=path,
        )
    if mapping is None:
        mapping = _auto_mapping(src.topics, path)
    names = tuple(joint_names or getattr(robot, "joint_names", None) or mapping.joint_names)
    joints = _Joints(names, mapping.joint_map)
    available = {k: v.msgtype for k, v in src.topics.items()}
    broken = (
        f" The bag is damaged ({src.damage[0].describe()}): the topic may be in the lost part."
        if src.damage
        else ""
    )
    decoders: dict[str, _Decoder] = {}
    skipped: dict[str, dict[str, Any]] = {}
    for spec in mapping.topics:
        info = src.topics.get(spec.topic)
        if info is None:
            if spec.required:
                raise BagTopicError(
                    f"{path}: no topic {spec.topic!r} (mapping key {spec.name!r}); the bag "
                    f"holds: {_listing(src.topics)}.{broken}",
                    topic=spec.topic,
                    available=available,
                    path=path,
                )
            skipped[spec.name] = {"topic": spec.topic, "skipped": "not in the bag"}
            continue
        if spec.type is not None and spec.type != info.msgtype:
            raise BagTypeError(
                f"{path}: topic {spec.topic!r} has type {info.msgtype}, the mapping expects "
                f"{spec.type}",
                msgtype=info.msgtype,
                path=path,
                field=spec.name,
            )
        if " and " in info.msgtype:
            raise BagTypeError(
                f"{path}: topic {spec.topic!r} carries messages of several types "
                f"({info.msgtype}); forcesense reads one type per topic",
                msgtype=info.msgtype,
                path=path,
                field=spec.name,
            )
        if info.fmt not in ("cdr", "ros1"):
            raise BagTypeError(
                f"{path}: topic {spec.topic!r} is serialized as {info.fmt!r}; forcesense reads "
                "CDR (ROS 2) and ROS 1 messages",
                msgtype=info.msgtype,
                path=path,
                field=spec.name,
            )
        if info.msgtype not in src.fielddefs:
            raise BagTypeError(
                f"{path}: topic {spec.topic!r} has type {info.msgtype}, whose definition the bag "
                "does not embed and forcesense does not know; pass extra_types="
                f"{{{info.msgtype!r}: '<the .msg text>'}}",
                msgtype=info.msgtype,
                path=path,
                field=spec.name,
            )
        if info.count == 0:
            if spec.required:
                raise EmptyTopicError(
                    f"{path}: topic {spec.topic!r} ({info.msgtype}) holds no messages.{broken}",
                    path=path,
                    field=spec.topic,
                )
            skipped[spec.name] = {"topic": spec.topic, "skipped": "no messages"}
            continue
        decoders[spec.topic] = _Decoder(spec, info, src.fielddefs, joints, path)
    if not decoders:
        raise BagTopicError(
            f"{path}: none of the mapping's topics {[t.topic for t in mapping.topics]} has "
            f"messages; the bag holds: {_listing(src.topics)}.{broken}",
            topic=mapping.topics[0].topic,
            available=available,
            path=path,
        )
    for topic, raws, ts in src.batches(set(decoders)):
        decoders[topic].add(raws, ts)
    if strict and src.damage:
        _raise_damage(path, src)
    decoded = {d.spec.name: (d, d.finish()) for d in decoders.values()}
    for d, dec in decoded.values():
        if len(dec.recv) == 0 and dec.report.get("skipped_other_joints"):
            have = tuple(dec.report.get("other_joint_names", ()))
            raise JointNameError(
                f"{path}: topic {d.spec.topic!r}: no message names the model's joints "
                f"{list(joints.names)}; the bag's joints are {list(have)}. Map them with "
                "[joint_map] (bag name = model name) or give joint_names that the bag has",
                bag_names=have,
                model_names=joints.names,
                path=path,
            )
        if len(dec.recv) == 0 and d.spec.required:
            why = (
                f"{dec.report['undecodable_messages']} undecodable message(s), first: "
                f"{dec.report.get('first_undecodable')}"
                if dec.report["undecodable_messages"]
                else "no readable message"
            )
            raise EmptyTopicError(
                f"{path}: topic {d.spec.topic!r} ({d.msgtype}): {why}.{broken}",
                path=path,
                field=d.spec.topic,
            )
    series = {
        name: _choose_time(d.spec, dec, time or d.spec.time or mapping.time)
        for name, (d, dec) in decoded.items()
        if len(dec.recv)
    }
    if not series:
        raise EmptyTopicError(
            f"{path}: no topic of the mapping has a readable message "
            f"({[d.spec.topic for d in decoders.values()]}).{broken}",
            path=path,
        )
    if not joints.names and any(d.msgtype == FRANKA_STATE for d, _ in decoded.values()):
        joints.names = PANDA_JOINTS  # FrankaState names no joints: franka_ros' names
        for d, _ in decoded.values():
            if d.msgtype == FRANKA_STATE:
                d.report["joint_names"] = "panda_joint1..7 (FrankaState names none)"
    ref_key = mapping.reference
    if ref_key is None or ref_key not in series:
        if ref_key is not None:
            raise BagError(
                f"{path}: the reference topic {ref_key!r} has no messages", path=path, field=ref_key
            )
        ref_key = next(
            (n for n, (d, _) in decoded.items() if n in series and d.kind != "wrench"),
            next(iter(series)),
        )
    if time_origin == "start":
        t0 = int(series[ref_key][0][0])
    elif time_origin == "absolute":
        t0 = 0
    else:
        t0 = int(time_origin)
    streams: dict[str, LogStream] = {}
    reports: dict[str, dict[str, Any]] = dict(skipped)
    for name, (d, dec) in decoded.items():
        if name not in series:
            reports[name] = dec.report
            continue
        t_ns, sig = series[name]
        reports[name] = dec.report
        streams.update(_streams(d, dec, t_ns, sig, t0, len(joints.names), path))
    ref_streams = [s for s in streams if s.startswith(ref_key + ".")]
    if not ref_streams:
        raise EmptyTopicError(
            f"{path}: the reference topic {ref_key!r} has no finite values", path=path
        )
    reference = f"{ref_key}.q" if f"{ref_key}.q" in streams else ref_streams[0]
    damage = tuple(src.damage)
    if damage:
        warnings.warn(
            f"{path} is damaged; read what was readable: "
            + "; ".join(x.describe() for x in damage),
            BagDamageWarning,
            stacklevel=3,
        )
    return BagLog(
        p, src.format, mapping, streams, reference, joints.names, t0, reports, damage, src.reader
    )


def _raise_damage(path: str, src: _Source) -> None:
    raise BagCorruptError(
        f"{path} is damaged: " + "; ".join(d.describe() for d in src.damage)
        + " (strict=False reads what is readable)",
        damage=src.damage,
        messages_read=sum(d.messages_read for d in src.damage),
        path=path,
    )  # fmt: skip


def _choose_time(
    spec: TopicSpec, dec: _Decoded, want: str
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Time stamps [ns] (sorted, unique) and the matching signal rows of one topic."""
    rep = dec.report
    t = dec.recv
    rep["time_source"] = "receive"
    if want == "header":
        if dec.stamp is None:
            rep["time_note"] = "the type has no header: receive time used"
        elif not np.any(dec.stamp):
            rep["time_note"] = "header stamps are all zero: receive time used"
        else:
            rep["time_source"] = "header"
            lag = (dec.recv - dec.stamp) * 1e-9
            rep["receive_minus_header_s"] = {
                "median": float(np.median(lag)),
                "min": float(lag.min()),
                "max": float(lag.max()),
            }
            t = dec.stamp
    keep = np.ones(len(t), bool)
    if rep["time_source"] == "header" and dec.stamp is not None:
        # unset stamps among set ones (a driver that stamps late): zero, and far from receipt
        keep &= ~((dec.stamp == 0) & (np.abs(dec.recv - dec.stamp) > 1_000_000_000))
        if not keep.all():
            rep["zero_stamps_dropped"] = int((~keep).sum())
    by_receipt = np.argsort(dec.recv[keep], kind="stable")
    rep["reordered"] = int(np.sum(np.diff(t[keep][by_receipt]) < 0))
    order = np.flatnonzero(keep)[np.argsort(t[keep], kind="stable")]
    ts = t[order]
    first = np.r_[True, np.diff(ts) != 0]
    rep["duplicate_stamps_dropped"] = int((~first).sum())
    order = order[first]
    rep["messages"] = len(order)
    if len(order) == len(t) and bool(np.all(order == np.arange(len(t)))):
        return t, dict(dec.signals)
    return t[order], {n: v[order] for n, v in dec.signals.items()}


def _streams(
    d: _Decoder,
    dec: _Decoded,
    t_ns: np.ndarray,
    sig: Mapping[str, np.ndarray],
    t0: int,
    nv: int,
    path: str,
) -> dict[str, LogStream]:
    """The LogStreams of one topic."""
    spec, topic = d.spec, d.spec.topic
    t = (t_ns - t0).astype(np.float64) * 1e-9
    t.setflags(write=False)  # shared by the topic's streams
    out: dict[str, LogStream] = {}

    def add(s: StreamSpec, vals: np.ndarray, note: dict[str, Any] | None = None) -> None:
        ok = np.all(np.isfinite(vals), axis=1)
        if not ok.any():
            return
        factors = s.unit_factors(vals.shape[1])
        every = bool(ok.all())
        vals, tt = (vals, t) if every else (vals[ok], t[ok])
        if np.any(factors != 1):
            vals = vals * factors
        report = {**dec.report, **(note or {}), "rows": int(ok.sum())}
        if not ok.all():
            report["rows_without_values"] = int((~ok).sum())
        for a in (tt, vals):
            a.setflags(write=False)
        out[s.name] = LogStream(s, tt, vals, float(spec.clock_offset), report)

    if d.kind == "joint":
        add(spec.joint_spec("q", topic), sig["position"])
        if "velocity" in sig and np.isfinite(sig["velocity"]).all(axis=1).any():
            add(spec.joint_spec("dq", topic), sig["velocity"])
        elif len(t) >= 2:
            q = sig["position"] * spec.joint_spec("q", topic).unit_factors(nv)
            dq = np.gradient(q, t, axis=0) / spec.joint_spec("dq", topic).unit_factors(nv)
            add(spec.joint_spec("dq", topic), dq, {"dq_source": "differentiated from position"})
        if spec.effort != "none" and "effort" in sig:
            kind = "tau" if spec.effort == "torque" else "current"
            add(spec.joint_spec(kind, topic), sig["effort"])
        return out
    if d.kind == "wrench":
        frames = dec.report.get("frame_ids", [])
        if len(frames) > 1 and spec.frame is None:
            raise BagError(
                f"{path}: topic {topic!r} has wrenches in several frames {frames}; forcesense "
                "reads one frame per topic (give frame = ... to override)",
                path=path,
                field=spec.name,
            )
        add(spec.wrench_spec(topic, frames[0] if frames else None), sig["wrench"])
        return out
    for name, vals in sig.items():
        kind = name if name in SIGNAL_KINDS else "other"
        if kind in _JOINT_KINDS and nv == 0:
            raise BagError(
                f"{path}: topic {topic!r} gives {name} but no joint names are known: pass "
                "joint_names= or a robot, or give joint_names in the mapping",
                path=path,
                field="joint_names",
            )
        if kind in _JOINT_KINDS and vals.shape[1] != nv:
            raise BagError(
                f"{path}: topic {topic!r}: field {spec.fields.get(name, name)!r} has "
                f"{vals.shape[1]} values per message, the {nv} joints {name} needs one each",
                path=path,
                field=name,
            )
        s = StreamSpec(
            f"{spec.name}.{name}",
            topic,
            kind,
            clock_offset=float(spec.clock_offset),
            interpolation=spec.interpolation,
            required=spec.required,
            frame=spec.frame if kind in ("wrench", "tcp_wrench") else None,
        )
        if kind in ("wrench", "tcp_wrench") and vals.shape[1] not in (3, 6):
            raise BagError(
                f"{path}: topic {topic!r}: {name} needs 3 or 6 values, got {vals.shape[1]}",
                path=path,
                field=name,
            )
        add(s, vals)
    return out


def read_bag(
    path: str | os.PathLike[str],
    mapping: BagMapping | str | os.PathLike[str] | None = None,
    *,
    robot: Any = None,
    joint_names: Sequence[str] | None = None,
    time: str | None = None,
    time_origin: str | int = "start",
    strict: bool = False,
    extra_types: Mapping[str, str] | None = None,
    streams: Sequence[str] | None = None,
    offsets: Mapping[str, float] | None = None,
    match: Mapping[str, ArrayLike] | None = None,
    gap_factor: float = 3.0,
    edge_tolerance: float = 0.25,
) -> Recording:
    """Read a bag into a :class:`Recording`: :func:`load_bag`, then :meth:`BagLog.to_recording`.

    Arguments as those two; ``robot`` (a model) also names the recording's robot. The
    recording's ``metadata["bag"]`` holds the path, ``t0_ns``, per topic what reading found
    (time source, counts, frames, the bag's joint names), the gaps and any damage.

    Raises:
        As :func:`load_bag` and :meth:`BagLog.to_recording`.
    """
    log = load_bag(
        path,
        mapping,
        robot=robot,
        joint_names=joint_names,
        time=time,
        time_origin=time_origin,
        strict=strict,
        extra_types=extra_types,
    )
    return log.to_recording(
        robot=getattr(robot, "name", None),
        streams=streams,
        offsets=offsets,
        match=match,
        gap_factor=gap_factor,
        edge_tolerance=edge_tolerance,
    )

"""Bag mappings: which topic of a bag is what, and their TOML form.

See :mod:`forcesense.io.bags.read` for what reading does with them. This module holds
:class:`TopicSpec` (one topic: its time source, clock offset [s], units, effort meaning, wrench
frame and scale, or a table of numeric fields), :class:`BagMapping` (the topics, the reference
topic, the model's joint names and the bag-to-model joint renaming) with
:meth:`~BagMapping.to_dict` and :meth:`~BagMapping.to_toml`, and the readers
:func:`bag_mapping_from_dict` and :func:`read_bag_mapping_toml` (checked by the schema checkers
of :mod:`forcesense.io.schema`, as log mappings are). Units are given by name and checked when a
spec is built: angles, forces and torques as :mod:`forcesense.units` knows them (``rad``/``deg``,
``N``, ``N-m``, ...), ``A``/``mA`` for currents; the values are converted to SI when the streams
are built (:meth:`~forcesense.io.logs.StreamSpec.unit_factors`).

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

    [mounts.ft]                                    # optional: where a wrench topic sits
    parent = "tool0"                               # a frame of the robot's URDF
    rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]   # R_parent_sensor (det ±1)
    translation = [0.0, 0.0, 0.0]                  # [m]
    sign = 1                                       # -1: the topic holds the reaction

A mount (:mod:`forcesense.io.logs.mount`) puts a wrench topic into forcesense's convention
(the wrench the environment applies, ``parent`` axes); ``read_bag`` applies the F/T topic's.

Other topic keys: ``interpolation`` (``linear``, ``nearest``, ``previous``), ``fields`` (a
table ``{stream = "field path"}`` for types other than JointState and WrenchStamped, a leading
``-`` negates: ``fields = {q = "q", tau = "tau_J"}``). Unknown keys are errors.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from forcesense.errors import InputError
from forcesense.io.bags.types import normalize_type
from forcesense.io.logs.mount import WrenchMount, mounts_from_dict
from forcesense.io.logs.spec import WRENCH_KINDS, StreamSpec
from forcesense.io.schema import (
    BOOL,
    NUMBER,
    STRING,
    STRING_TABLE,
    STRINGS,
    TABLE,
    check_header,
    check_table,
    check_values,
    choice,
    numbers,
    read_toml,
    toml_key,
    toml_value,
)

__all__ = [
    "FORMAT",
    "TIME_SOURCES",
    "VERSION",
    "BagMapping",
    "TopicSpec",
    "bag_mapping_from_dict",
    "read_bag_mapping_toml",
]

FORMAT = "forcesense-bag-mapping"
VERSION = 1
TIME_SOURCES = ("header", "receive")
"""The time sources of a topic: the messages' header stamps or the recorder's receive times."""
_EFFORTS = ("torque", "current", "none")


@dataclass(frozen=True)
class TopicSpec:
    """One topic of a bag and how to read it (see :mod:`forcesense.io.bags.read`).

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
            object.__setattr__(self, "type", normalize_type(self.type))
        if self.time is not None:
            choice(self.time, TIME_SOURCES, f"{where}: time")
        choice(self.effort, _EFFORTS, f"{where}: effort")
        choice(self.kind, WRENCH_KINDS, f"{where}: kind")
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
    """Which topic of a bag is what (see :mod:`forcesense.io.bags.read`).

    Attributes:
        topics: the topics, unique names and unique bag topics.
        reference: the topic key whose stamps are the time base; None for the first topic
            with joint positions (or the first topic).
        joint_names: the model's joints, in column order; empty for the robot's (when one
            is given) or the order of the bag's first JointState.
        joint_map: renames the bag's joint names to the model's (``{bag: model}``).
        robot: the robot's name. time: default time source of the topics.
        name, description: free text. metadata: free-form provenance.
        mounts: ``{wrench topic key: WrenchMount}`` (TOML ``[mounts.<key>]``).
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
    mounts: dict[str, WrenchMount] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "topics", tuple(self.topics))
        object.__setattr__(self, "mounts", dict(self.mounts))
        for key in self.mounts:  # (the message type says which topic is a wrench)
            if key not in [t.name for t in self.topics]:
                raise InputError(f"[mounts.{key}]: a mount is for a wrench topic; the "
                                 f"mapping's topics are {[t.name for t in self.topics]}",
                                 field=f"mounts.{key}")  # fmt: skip
        object.__setattr__(self, "joint_names", tuple(str(j) for j in self.joint_names))
        object.__setattr__(self, "joint_map", {str(k): str(v) for k, v in self.joint_map.items()})
        object.__setattr__(self, "metadata", dict(self.metadata))
        choice(self.time, TIME_SOURCES, "time")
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
        if self.mounts:
            out["mounts"] = {k: m.to_dict() for k, m in self.mounts.items()}
        return out

    def to_toml(self) -> str:
        """The mapping as TOML text (round-trips through :func:`read_bag_mapping_toml`)."""
        d = self.to_dict()
        tables = ("topics", "joint_map", "metadata", "mounts")
        lines = [f"{k} = {toml_value(v)}" for k, v in d.items() if k not in tables]
        for key in ("joint_map", "metadata"):
            if key in d:
                lines += ["", f"[{key}]"]
                lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in d[key].items()]
        for name, t in d["topics"].items():
            lines += ["", f"[topics.{toml_key(name)}]"]
            for k, v in t.items():
                if k == "fields":
                    inner = ", ".join(f"{toml_key(a)} = {toml_value(b)}" for a, b in v.items())
                    lines.append(f"fields = {{{inner}}}")
                else:
                    lines.append(f"{k} = {toml_value(v)}")
        for name, mnt in d.get("mounts", {}).items():
            lines += ["", f"[mounts.{toml_key(name)}]"]
            lines += [f"{k} = {toml_value(v)}" for k, v in mnt.items()]
        return "\n".join(lines) + "\n"


_TOP_KEYS = {
    "format", "version", "name", "description", "robot", "joint_names", "reference", "time",
    "joint_map", "topics", "metadata", "mounts",
}  # fmt: skip
_TOPIC_KEYS = {f.name for f in fields(TopicSpec)} - {"name"}
_TOPIC_STR = ("topic", "type", "time", "interpolation", "effort", "position_unit",
              "effort_unit", "kind", "frame", "force_unit", "torque_unit")  # fmt: skip
_TOP_KINDS = {
    "joint_map": STRING_TABLE.described("a table of bag name = model name strings"),
    "joint_names": STRINGS,
    "metadata": TABLE,
    **{key: STRING for key in ("reference", "time", "robot", "name", "description")},
}
_TOPIC_KINDS = {
    **{key: STRING for key in _TOPIC_STR},
    "required": BOOL,
    "clock_offset": NUMBER.described("a number [s]"),
    "scale": numbers(6),
    "fields": STRING_TABLE.described("a table of stream = field path strings"),
}


def bag_mapping_from_dict(d: Mapping[str, Any], *, source: str = "mapping") -> BagMapping:
    """Build a :class:`BagMapping` from the dict form of the TOML format.

    Args:
        d: the parsed TOML (or an equal dict).
        source: the file it came from, for messages.

    Raises:
        InputError: wrong format or version, unknown keys, wrong types, bad values (the
            message names the file, the table and the key).
    """
    check_header(d, source, "bag mapping", _TOP_KEYS, FORMAT, VERSION)
    top = check_values(d, _TOP_KINDS, f"{source}:")
    topics = top.get("topics")
    if not isinstance(topics, Mapping) or not topics:
        raise InputError(f"{source}: give a [topics.<name>] table per topic", field="topics")
    specs = []
    for name, raw in topics.items():
        where = f"{source}: [topics.{name}]"
        check_table(raw, where, "a topic", _TOPIC_KEYS, required=("topic",), field=str(name))
        specs.append(TopicSpec(name=str(name), **check_values(raw, _TOPIC_KINDS, where)))
    return BagMapping(
        tuple(specs),
        reference=top.get("reference"),
        joint_names=top.get("joint_names", ()),
        joint_map=top.get("joint_map", {}),
        robot=top.get("robot", ""),
        time=top.get("time", "header"),
        name=top.get("name", ""),
        description=top.get("description", ""),
        metadata=top.get("metadata", {}),
        mounts=mounts_from_dict(top.get("mounts", {}), source, "topic"),
    )


def read_bag_mapping_toml(path: str | os.PathLike[str]) -> BagMapping:
    """Read a bag mapping from a TOML file (format: see :mod:`forcesense.io.bags.mapping`).

    Raises:
        InputError: unreadable file, invalid TOML, or an invalid mapping (names the key).
    """
    p = Path(path)
    data = read_toml(p)
    return bag_mapping_from_dict(data, source=str(p))

"""Bag mappings: which topic of a bag is what, and their TOML form.

See :mod:`forcesense.io.bags.read`, whose docstring gives the TOML format
(``format = "forcesense-bag-mapping"``, ``version = 1``). This module holds
:class:`TopicSpec` (one topic: its time source, clock offset [s], units, effort meaning, wrench
frame and scale, or a table of numeric fields), :class:`BagMapping` (the topics, the reference
topic, the model's joint names and the bag-to-model joint renaming) with
:meth:`~BagMapping.to_dict` and :meth:`~BagMapping.to_toml`, and the readers
:func:`bag_mapping_from_dict` and :func:`read_bag_mapping_toml`. Units are given by name and
checked when a spec is built: angles, forces and torques as :mod:`forcesense.units` knows them
(``rad``/``deg``, ``N``, ``N-m``, ...), ``A``/``mA`` for currents; the values are converted to
SI when the streams are built (:meth:`~forcesense.io.logs.load.StreamSpec.unit_factors`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from forcesense.errors import InputError
from forcesense.io.bags.types import _normalize_type
from forcesense.io.logs.load import StreamSpec
from forcesense.io.schema import check_header, read_toml
from forcesense.io.schema import choice as _choice
from forcesense.io.schema import is_number as _is_number
from forcesense.io.schema import toml_key as _toml_key
from forcesense.io.schema import toml_value as _toml_value

__all__ = [
    "FORMAT",
    "VERSION",
    "BagMapping",
    "TopicSpec",
    "bag_mapping_from_dict",
    "read_bag_mapping_toml",
]

FORMAT = "forcesense-bag-mapping"
VERSION = 1
_TIMES = ("header", "receive")
_EFFORTS = ("torque", "current", "none")
_WRENCH_KINDS = ("wrench", "tcp_wrench")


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
    check_header(d, source, "bag mapping", _TOP_KEYS, FORMAT, VERSION)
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


def read_bag_mapping_toml(path: str | os.PathLike[str]) -> BagMapping:
    """Read a bag mapping from a TOML file (format: see :mod:`forcesense.io.bags.read`).

    Raises:
        InputError: unreadable file, invalid TOML, or an invalid mapping (names the key).
    """
    p = Path(path)
    data = read_toml(p)
    return bag_mapping_from_dict(data, source=str(p))

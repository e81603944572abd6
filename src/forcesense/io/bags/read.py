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
  negates). Keys that are signal kinds of :mod:`forcesense.io.logs.load` (q, dq, ddq, tau,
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
on the bag's clock (:mod:`forcesense.io.bags.write`).

**Several clocks.** Every signal becomes a :class:`~forcesense.io.logs.load.LogStream` (named
``<topic key>.<kind>``, with the topic as its ``spec.file``) and the streams are aligned onto
the reference stream's stamps with :func:`~forcesense.io.logs.load.align_streams`: per-topic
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

**The code.** This module holds the entry points (:func:`read_bag`, :func:`load_bag`,
:func:`bag_topics`, :class:`BagLog`) and re-exports the rest of the public names:
:mod:`~forcesense.io.bags.errors` (the errors, :class:`BagDamage`),
:mod:`~forcesense.io.bags.types` (type names, Franka's definitions, :func:`typestore`),
:mod:`~forcesense.io.bags.mapping` (:class:`BagMapping`, :class:`TopicSpec`, TOML),
:mod:`~forcesense.io.bags.source` (rosbags, the fast MCAP reader, the choice of reader),
:mod:`~forcesense.io.bags.scan` (the record scanners for damaged files),
:mod:`~forcesense.io.bags.decode` (bulk numpy decoding of serialized messages) and
:mod:`~forcesense.io.bags.signals` (JointState by name, wrenches, fields, times, streams).
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from forcesense.errors import InputError
from forcesense.io.bags.decode import _decode_block, _layout  # noqa: F401 - importable from here
from forcesense.io.bags.errors import (
    BagCorruptError,
    BagDamage,
    BagDamageWarning,
    BagError,
    BagTopicError,
    BagTypeError,
    EmptyTopicError,
    JointNameError,
)
from forcesense.io.bags.mapping import (
    _TIMES,
    FORMAT,
    VERSION,
    BagMapping,
    TopicSpec,
    bag_mapping_from_dict,
    read_bag_mapping_toml,
)
from forcesense.io.bags.signals import _choose_time, _Decoder, _Joints, _streams
from forcesense.io.bags.source import _bag_files, _Midway, _open_source, _Source, _Topic
from forcesense.io.bags.types import (
    FRANKA_ERRORS,  # noqa: F401 - importable from here as before the split
    FRANKA_ERRORS_MSG,
    FRANKA_STATE,
    FRANKA_STATE_MSG,
    JOINT_STATE,
    PANDA_JOINTS,
    WRENCH,  # noqa: F401
    WRENCH_STAMPED,
    _rosbags,  # noqa: F401
    typestore,
)
from forcesense.io.logs.load import AlignedLog, LogStream, align_streams
from forcesense.io.schema import choice as _choice
from forcesense.io.schema import is_int as _is_int
from forcesense.recording import Recording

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
        """:func:`~forcesense.io.logs.load.align_streams` onto the reference stream's stamps."""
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

        Arguments as :func:`~forcesense.io.logs.load.align_streams` and
        :meth:`~forcesense.io.logs.load.AlignedLog.to_recording`; ``robot`` defaults to the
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

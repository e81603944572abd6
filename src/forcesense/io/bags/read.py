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

The mapping's TOML format is in :mod:`forcesense.io.bags.mapping`.

**The code.** This module holds :func:`read_bag` and :func:`bag_topics`;
:func:`~forcesense.io.bags.load.load_bag` reads the streams (a
:class:`~forcesense.io.bags.load.BagLog`) that :func:`read_bag` aligns. Beneath them:
:mod:`~forcesense.io.bags.errors` (the errors, :class:`BagDamage`),
:mod:`~forcesense.io.bags.types` (type names, Franka's definitions, :func:`typestore`),
:mod:`~forcesense.io.bags.mapping` (:class:`BagMapping`, :class:`TopicSpec`, TOML),
:mod:`~forcesense.io.bags.source` (where the messages come from: rosbags, the fast MCAP
reader or the scanners), :mod:`~forcesense.io.bags.mcap` (MCAP records, the fast reader and the
scanner), :mod:`~forcesense.io.bags.scan` (the ROS 1 and sqlite3 scanners for damaged files),
:mod:`~forcesense.io.bags.decode` (bulk numpy decoding of serialized messages),
:mod:`~forcesense.io.bags.signals` (JointState by name, wrenches, fields, times, streams),
:mod:`~forcesense.io.bags.backend` (rosbags, imported on first use) and
:mod:`~forcesense.io.bags.write` (estimates into new bags). The package face
:mod:`forcesense.io.bags` re-exports the public names.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING, Any

from forcesense.io.bags.load import load_bag
from forcesense.io.bags.mapping import BagMapping
from forcesense.io.bags.source import bag_files, open_source
from forcesense.io.bags.types import typestore
from forcesense.io.logs.mount import mount_recording
from forcesense.recording import Recording

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["bag_topics", "read_bag"]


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
    """Read a bag into a :class:`Recording`: :func:`load_bag`, then ``BagLog.to_recording``.

    Arguments as those two; ``robot`` (a model) also names the recording's robot. The
    recording's ``metadata["bag"]`` holds the path, ``t0_ns``, per topic what reading found
    (time source, counts, frames, the bag's joint names), the gaps and any damage.

    The mapping's mount of the F/T topic (``[mounts.<key>]``) puts its wrench into the mount's
    parent frame and forcesense's sign (:mod:`forcesense.io.logs.mount`).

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
    rec = log.to_recording(
        robot=getattr(robot, "name", None),
        streams=streams,
        offsets=offsets,
        match=match,
        gap_factor=gap_factor,
        edge_tolerance=edge_tolerance,
    )
    ft = [t.name for t in log.mapping.topics if t.kind == "wrench" and t.name in log.mapping.mounts]
    if rec.wrench is not None and ft:  # the F/T topic's mount, at the edge
        rec = mount_recording(rec, log.mapping.mounts[ft[0]])
    return rec


def bag_topics(path: str | os.PathLike[str]) -> dict[str, tuple[str, int]]:
    """``{topic: (message type, message count)}`` of a bag (what ``rosbag info`` lists).

    Raises:
        BagError: not a bag. MissingDependencyError: rosbags is not installed.
    """
    p = Path(path)
    ros = 1 if bag_files(p)[0] == "ros1" else 2
    with ExitStack() as stack:
        src = open_source(p, typestore(ros), stack)
        return {k: (v.msgtype, v.count) for k, v in sorted(src.topics.items())}

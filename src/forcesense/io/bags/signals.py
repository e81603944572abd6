"""What a topic's messages mean: joint states by name, wrenches, fields, times, streams.

See :mod:`forcesense.io.bags.read`. A :class:`TopicDecoder` takes one topic's raw messages
block by block (bulk decoding: :mod:`forcesense.io.bags.decode`) and interprets them:

* ``sensor_msgs/JointState``: columns matched by joint name (after the mapping's
  ``joint_map``) and put in the model's order (:class:`JointOrder`); messages naming none of
  the model's joints are skipped and counted, some but not all is a
  :class:`~forcesense.io.bags.errors.JointNameError`;
* ``geometry_msgs/WrenchStamped`` and ``Wrench``: ``[force; torque]`` and the frame ids;
* other types (FrankaState by default ``q``, ``dq``, ``tau_J``): the numeric fields named by
  the topic's ``fields`` table, a leading ``-`` negating.

:func:`choose_time` picks each topic's time stamps [ns] (header stamps or receive times, with
the fall-backs and counts the reading reports), sorts them and drops repeats;
:func:`topic_streams` turns the signals into :class:`~forcesense.io.logs.LogStream` objects
with times [s] relative to the time origin and values in SI (units converted through the
:class:`~forcesense.io.logs.StreamSpec` of :mod:`forcesense.io.bags.mapping`; dq
differentiated from q where a JointState has no velocities).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from forcesense.io.bags.decode import DecodedGroup, decode_block, stamp_ns
from forcesense.io.bags.errors import BagError, BagTypeError, JointNameError
from forcesense.io.bags.mapping import TopicSpec
from forcesense.io.bags.source import TopicInfo
from forcesense.io.bags.types import FRANKA_STATE, JOINT_STATE, WRENCH, WRENCH_STAMPED
from forcesense.io.logs.spec import SIGNAL_KINDS, StreamSpec
from forcesense.io.logs.stream import LogStream

__all__ = ["DecodedTopic", "JointOrder", "TopicDecoder", "choose_time", "topic_streams"]

_FRANKA_DEFAULT_FIELDS = {"q": "q", "dq": "dq", "tau": "tau_J"}
_JOINT_KINDS = ("q", "dq", "ddq", "current", "tau", "tau_cmd")


class JointOrder:
    """The model's joint order, fixed up front or taken from the first JointState.

    Attributes:
        names: the model's joint names in column order (empty until known).
        joint_map: renames the bag's joint names to the model's (``{bag: model}``).
    """

    def __init__(self, names: Sequence[str], joint_map: Mapping[str, str]) -> None:
        self.names: tuple[str, ...] = tuple(names)
        self.joint_map = dict(joint_map)


@dataclass
class DecodedTopic:
    """A topic's messages after decoding (before time selection).

    Attributes:
        recv: (N,) receive times [ns]. stamp: (N,) header stamps [ns], or None.
        signals: per signal (N, m) values in the message's units (``position``, ``wrench``,
            a ``fields`` key, ...).
        report: what decoding found (counts, frames, the bag's joint names).
    """

    recv: np.ndarray
    stamp: np.ndarray | None
    signals: dict[str, np.ndarray]
    report: dict[str, Any]


class TopicDecoder:
    """Decodes one topic's messages block by block into named signals.

    ``add`` takes each block (raw messages and receive times [ns]), ``finish`` gives the
    :class:`DecodedTopic`. ``kind`` is ``joint``, ``wrench`` or ``fields``.

    Raises:
        BagTypeError: a type forcesense cannot read without a ``fields`` table, or a field
            the messages do not have. JointNameError, BagError: see the module docstring.
    """

    def __init__(
        self, spec: TopicSpec, info: TopicInfo, fielddefs: Mapping[str, Any], joints: JointOrder,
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
        """Decode one block: raw messages (a list, or a (k, L) array) and receive times [ns]."""
        groups, bad = decode_block(raws, self.msgtype, self.info.fmt, self.fielddefs)
        if bad:
            self.report["undecodable_messages"] += len(bad)
            self.report.setdefault("first_undecodable", bad[0][1])
        k = len(raws)
        r = np.asarray(recv, np.int64)
        outs: list[tuple[DecodedGroup, dict[str, np.ndarray]]] = []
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
            self.blocks.append((r, stamp_ns(g.leaves), o))
            return
        keep = np.zeros(k, bool)
        stamp = np.zeros(k, np.int64)
        has_stamp = True
        sig: dict[str, np.ndarray] = {}
        for g, out in outs:
            keep[g.rows] = True
            st = stamp_ns(g.leaves)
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

    def _interpret(self, g: DecodedGroup) -> dict[str, np.ndarray] | None:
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

    def _joint(self, g: DecodedGroup) -> dict[str, np.ndarray] | None:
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

    def finish(self) -> DecodedTopic:
        """The topic's messages decoded so far, joined (signals a block lacks are NaN)."""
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
        return DecodedTopic(recv, stamp, sig, self.report)


def choose_time(
    spec: TopicSpec, dec: DecodedTopic, want: str
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Time stamps [ns] (sorted, unique) and the matching signal rows of one topic.

    ``want`` is ``"header"`` or ``"receive"``; header stamps that are missing or all zero fall
    back to receive times. What was chosen and dropped goes into ``dec.report``.
    """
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


def topic_streams(
    d: TopicDecoder,
    dec: DecodedTopic,
    t_ns: np.ndarray,
    sig: Mapping[str, np.ndarray],
    t0: int,
    nv: int,
    path: str,
) -> dict[str, LogStream]:
    """The LogStreams of one topic (``<key>.<kind>``), times [s] after ``t0`` [ns], values SI.

    ``t_ns`` and ``sig`` are :func:`choose_time`'s, ``nv`` the number of joints, ``path`` the
    bag for messages.

    Raises:
        BagError: wrenches in several frames, joint values without joint names or of the
            wrong width, a wrench field of neither 3 nor 6 values.
    """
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

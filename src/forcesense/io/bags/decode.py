"""Bulk decoding of serialized ROS messages (CDR and ROS 1) with numpy.

See :mod:`forcesense.io.bags.read` ("Speed"). :func:`message_layout` walks one serialized
message along its definition (rosbags' ``fielddefs``: node kinds base, name, array, sequence as in
``rosbags.interfaces.Nodetype``) and finds where each numeric field lies: dtype, byte offset
[bytes] and element count, the values of its strings, and the byte ranges (encapsulation
header, string lengths and contents, sequence lengths) that another message must share to
have the same layout. :func:`decode_block` decodes a block of messages: those of one length
whose key bytes agree are one (k, L) byte array, and each numeric field is one strided view
of it, so that k messages cost one layout walk and a few numpy slices instead of k Python
objects. Numbers come back in their own dtype and units (whatever the message holds);
:func:`stamp_ns` combines ``header.stamp`` into int64 [ns].

Serialization rules: ROS 2 CDR (the 4-byte encapsulation header ``00 00`` big endian or
``00 01`` little endian, then every primitive aligned to its size relative to the end of the
header, strings and sequences with a uint32 length, strings NUL-terminated), as rosbags'
serializer writes it (``rosbags.serde``); ROS 1 (little endian, packed, no alignment, uint32
lengths, strings without NUL). :mod:`forcesense.io.bags.write` uses :func:`message_layout` the
other way round, to write numbers into copies of one serialized message.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from forcesense.errors import ForcesenseError

__all__ = [
    "DecodedGroup",
    "LayoutError",
    "MessageLayout",
    "decode_block",
    "message_layout",
    "stamp_ns",
]


class LayoutError(ForcesenseError):
    """A message does not fit its definition (too short, unsupported type).

    :func:`decode_block` catches it and reports the message as undecodable.
    """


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
class MessageLayout:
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


def message_layout(
    fielddefs: Mapping[str, Any], msgtype: str, buf: bytes, fmt: str
) -> MessageLayout:
    """Walk one serialized message along its definition: where its numbers and strings are.

    Args:
        fielddefs: rosbags' type definitions (``typestore.fielddefs``).
        msgtype: the message's type (``pkg/msg/Type``).
        buf: the serialized message.
        fmt: ``"cdr"`` (ROS 2) or ``"ros1"``.

    Raises:
        LayoutError: the message does not fit the definition, or holds a type the bulk
            decoder does not support.
    """
    leaves: dict[str, tuple[str, int, int]] = {}
    strings: dict[str, Any] = {}
    keys: list[tuple[int, int]] = []
    n = len(buf)
    if fmt == "cdr":
        if n < 4 or buf[0] != 0 or buf[1] not in (0, 1):
            raise LayoutError("not a CDR message (bad encapsulation header)")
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
            raise LayoutError(f"message ends at byte {n}, a length is due at byte {pos}")
        keys.append((pos, pos + 4))
        return u32.unpack_from(buf, pos)[0], pos + 4

    def string(pos: int) -> tuple[str, int]:
        start = align(pos, 4)
        size, pos = length(pos)
        end = pos + size
        if end > n:
            raise LayoutError(f"a string of {size} bytes at byte {pos} overruns the message")
        keys[-1] = (start, end)
        raw = buf[pos : end - 1] if fmt == "cdr" and size else buf[pos:end]
        return raw.decode("utf-8", "replace"), end

    def numbers(tname: str, pos: int, path: str, count: int) -> int:
        if tname not in _SIZES:
            raise LayoutError(f"type {tname!r} is not supported by the bulk decoder")
        size = _SIZES[tname]
        if count:
            pos = align(pos, size)
        end = pos + size * count
        if end > n:
            raise LayoutError(f"{path}: {count} × {tname} at byte {pos} overrun the message")
        dtype = ("|" if size == 1 else order) + _KINDS[tname] + str(size)
        leaves[path] = (dtype, pos, count)
        return end

    def walk(typename: str, pos: int, prefix: str) -> int:
        if typename not in fielddefs:
            raise LayoutError(f"no definition of {typename}")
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
            raise LayoutError(f"{path}: {count} elements cannot fit in {n} bytes")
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
        raise LayoutError(f"the definition covers {end} bytes, the message has {n}")
    merged: list[tuple[int, int]] = []
    for a, b in sorted(keys):
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(b, merged[-1][1]))
        else:
            merged.append((a, b))
    return MessageLayout(n, leaves, strings, tuple(merged))


@dataclass
class DecodedGroup:
    """Messages of one block that share a layout: their rows and their decoded numbers.

    Attributes:
        rows: (k,) the messages' rows in the block.
        layout: the layout they share.
        leaves: numeric field path → (k, count) values in the field's own dtype.
    """

    rows: np.ndarray
    layout: MessageLayout
    leaves: dict[str, np.ndarray]


def decode_block(
    raws: Sequence[bytes | memoryview] | np.ndarray,
    msgtype: str,
    fmt: str,
    fielddefs: Mapping[str, Any],
    *,
    max_layouts: int = 64,
) -> tuple[list[DecodedGroup], list[tuple[int, str]]]:
    """Decode messages in bulk: groups of equal layout, and (row, error) of undecodable ones.

    Args:
        raws: a list of serialized messages, or a (k, L) uint8 array of k messages of L
            bytes each.
        msgtype: their type (``pkg/msg/Type``).
        fmt: ``"cdr"`` (ROS 2) or ``"ros1"``.
        fielddefs: rosbags' type definitions.
        max_layouts: layouts worked out per message length; beyond, every message gets its
            own group (a topic whose strings change in every message).

    Returns:
        The groups (numbers as (k, count) arrays of their own dtype, native byte order), and
        ``(row, why)`` of each message that does not decode.
    """
    groups: list[DecodedGroup] = []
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
                lay = message_layout(fielddefs, msgtype, arr[first].tobytes(), fmt)
            except LayoutError as exc:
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
            groups.append(DecodedGroup(idx[sel], lay, leaves))
            remaining = remaining[~ok]
            layouts += 1
    return groups, bad


def stamp_ns(leaves: Mapping[str, np.ndarray], prefix: str = "header.stamp.") -> Any:
    """(k,) int64 header stamps [ns] of a group's leaves (``sec`` · 1e9 + ``nanosec``), or None.

    ``prefix`` names the stamp's fields; None when the group has none (a type without header).
    """
    sec, nsec = leaves.get(prefix + "sec"), leaves.get(prefix + "nanosec")
    if sec is None or nsec is None:
        return None
    return sec[:, 0].astype(np.int64) * 1_000_000_000 + nsec[:, 0].astype(np.int64)

"""Where a bag's messages come from: rosbags, the fast MCAP reader, or the scanners.

See :mod:`forcesense.io.bags.read`. A :class:`_Source` lists a bag's topics (:class:`_Topic`:
type, serialization, message count), the type definitions it knows (rosbags' ``fielddefs``)
and the damage found, and hands out the raw messages of the wanted topics in blocks
(``batches``: topic, raw messages, receive times [ns]; at most :data:`_BLOCK` messages per
topic and block). :func:`_open_source` picks one:

* :class:`_RosbagsSource`: rosbags' ``AnyReader`` (ROS 1, sqlite3, compressed MCAP);
* :class:`_McapSource`: an intact, uncompressed-message MCAP file, opened by rosbags for its
  topics and then read chunk by chunk with numpy (:func:`_mcap_fast`): consecutive message
  records of one length become one (k, L) byte array (https://mcap.dev/spec, message record:
  channel id, sequence, log time [ns], publish time [ns], payload);
* :class:`_ScanSource`: when rosbags cannot open a bag, forcesense's record scanners
  (:mod:`forcesense.io.bags.scan`), which read up to the damage and record it.

A rosbags failure in the middle of reading raises :class:`_Midway`, and the caller reads the
bag again through the scanners.
"""

from __future__ import annotations

import mmap
import struct
import zlib
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.io.bags.errors import BagDamage, BagError
from forcesense.io.bags.scan import (
    _Cut,
    _decompress_partial,
    _mcap_chunk,
    _mcap_records,
    _scan_mcap,
    _scan_ros1,
    _scan_sqlite,
)
from forcesense.io.bags.types import _normalize_type, _parse_msgdef, _rosbags

_BLOCK = 1 << 16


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

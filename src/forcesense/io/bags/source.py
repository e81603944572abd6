"""Where a bag's messages come from: rosbags, the fast MCAP reader, or the scanners.

See :mod:`forcesense.io.bags.read`. A :class:`MessageSource` lists a bag's topics
(:class:`TopicInfo`: type, serialization, message count), the type definitions it knows
(rosbags' ``fielddefs``) and the damage found, and hands out the raw messages of the wanted
topics in blocks (``batches``: topic, raw messages, receive times [ns]; at most 65536 messages
per topic and block). :func:`open_source` picks one:

* rosbags' ``AnyReader`` (ROS 1, sqlite3, compressed MCAP);
* an intact, uncompressed-message MCAP file: opened by rosbags for its topics, then read
  chunk by chunk with numpy (:func:`forcesense.io.bags.mcap.mcap_blocks`);
* when rosbags cannot open a bag: forcesense's record scanners (:mod:`forcesense.io.bags.scan`,
  :func:`forcesense.io.bags.mcap.scan_mcap`), which read up to the damage and record it.

A rosbags failure in the middle of reading raises :class:`MidwayFailure`, and the caller reads
the bag again through the scanners (``open_source(..., scan=why)``).
"""

from __future__ import annotations

import mmap
import struct
from collections.abc import Iterator, Mapping
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from forcesense.errors import ForcesenseError
from forcesense.io.bags.backend import import_rosbags
from forcesense.io.bags.errors import BagDamage, BagError
from forcesense.io.bags.mcap import mcap_blocks, scan_mcap
from forcesense.io.bags.scan import RecordCut, decompress_partial, scan_ros1, scan_sqlite
from forcesense.io.bags.types import normalize_type, parse_msgdef

__all__ = ["MessageSource", "MidwayFailure", "TopicInfo", "bag_files", "open_source",
           "topic_listing"]  # fmt: skip

_BLOCK = 1 << 16


class MidwayFailure(ForcesenseError):
    """rosbags failed while iterating a bag (the caller rereads it with the scanner).

    The message says what rosbags raised; :func:`open_source` takes it as ``scan``.
    """


@dataclass
class TopicInfo:
    """A topic of a bag: its type, serialization and message count.

    Attributes:
        msgtype: the type (``pkg/msg/Type``; ``"A and B"`` for a topic of several types).
        fmt: the serialization (``cdr``, ``ros1``, ...).
        count: the messages it holds (as the bag's index, or the scanner, counts them).
    """

    msgtype: str
    fmt: str
    count: int


def bag_files(path: Path) -> tuple[str, list[Path]]:
    """The bag's format (``ros1``, ``mcap``, ``sqlite3``) and its data files.

    The files are empty for a folder of file-compressed (``.zstd``) storage files, which only
    rosbags reads.

    Raises:
        BagError: no such path, not a bag (the message names the accepted forms), a folder
            mixing ``.mcap`` and ``.db3`` files.
    """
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


class MessageSource:
    """Messages of a bag: topics, definitions and an iterator over (topic, time, raw).

    Attributes:
        format: ``ros1``, ``mcap`` or ``sqlite3``.
        topics: per topic what the bag holds (:class:`TopicInfo`).
        fielddefs: rosbags' definitions of the types known (the typestore's and the bag's).
        damage: the breaks found so far (the scanners add them).
        reader: ``rosbags``, or the scanner and why rosbags could not read the bag.
    """

    format: str
    topics: dict[str, TopicInfo]
    fielddefs: dict[str, Any]
    damage: list[BagDamage]
    reader: str

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:  # pragma: no cover
        """(topic, receive time [ns], raw message) of the wanted topics, in the bag's order."""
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


class _RosbagsSource(MessageSource):
    """The normal path: rosbags' AnyReader."""

    def __init__(self, path: Path, fmt: str, store: Any, stack: ExitStack) -> None:
        _, highlevel = import_rosbags()
        self.format, self.damage, self.reader = fmt, [], "rosbags"
        self._reader = highlevel.AnyReader([path], default_typestore=store)
        stack.enter_context(self._reader)
        self.fielddefs = {**store.fielddefs, **self._reader.typestore.fielddefs}
        self.topics = {}
        for c in self._reader.connections:
            ser = "ros1" if fmt == "ros1" else getattr(c.ext, "serialization_format", "cdr")
            t = self.topics.get(c.topic)
            if t is None:
                self.topics[c.topic] = TopicInfo(normalize_type(c.msgtype), ser, c.msgcount)
            else:
                if t.msgtype != normalize_type(c.msgtype):
                    t.msgtype = f"{t.msgtype} and {normalize_type(c.msgtype)}"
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
                raise MidwayFailure(f"{type(exc).__name__}: {exc}") from exc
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
                yield from mcap_blocks(buf, topics, _BLOCK)
            except (RecordCut, ValueError, OSError, struct.error) as exc:
                why = exc.why if isinstance(exc, RecordCut) else str(exc)
                raise MidwayFailure(f"{f.name}: {why}") from exc


_ZSTD_MAGIC = b"\x28\xb5\x2f\xfd"


class _ScanSource(MessageSource):
    """The fallback for damaged bags: forcesense's own record scanners."""

    def __init__(self, files: list[Path], fmt: str, store: Any, stack: ExitStack, why: str) -> None:
        typesys, _ = import_rosbags()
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
                    msgtype = normalize_type(msgtype)
                    t = self.topics.setdefault(topic, TopicInfo(msgtype, fmt_, 0))
                    if t.msgtype != msgtype:
                        t.msgtype = f"{t.msgtype} and {msgtype}"
                    if msgdef:
                        try:
                            defs.update(parse_msgdef(typesys, msgtype, msgdef, enc))
                        except (
                            Exception
                        ):  # a definition rosbags cannot parse: the known types serve
                            continue
                elif ev[0] == "msg":
                    self.topics[ev[1]].count += 1
        self.fielddefs = {**store.fielddefs, **defs}

    def _events(self, f: Path, damage: list[BagDamage]) -> Iterator[Any]:
        if self.format == "sqlite3":
            return scan_sqlite(f, damage)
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
        scan = scan_ros1 if self.format == "ros1" else scan_mcap
        return scan(buf, str(f), damage)

    def messages(self, topics: set[str]) -> Iterator[tuple[str, int, Any]]:
        for f in self._files:
            for ev in self._events(f, []):
                if ev[0] == "msg" and ev[1] in topics:
                    raw = ev[3]
                    if raw[:4] == _ZSTD_MAGIC:  # rosbag2's per-message compression
                        try:
                            raw = decompress_partial(bytes(raw), "zstd")
                        except Exception:  # not compressed after all: the decoder decides
                            raw = ev[3]
                    yield ev[1], ev[2], raw


def open_source(
    path: Path, store: Any, stack: ExitStack, *, scan: str | None = None
) -> MessageSource:
    """The bag's messages through rosbags, or through the scanner when rosbags fails.

    Args:
        path: the bag (a file or a ROS 2 bag folder).
        store: the rosbags typestore (:func:`~forcesense.io.bags.types.typestore`).
        stack: closes the files when it exits.
        scan: read with the scanner, for this reason (a :class:`MidwayFailure`'s message).

    Raises:
        BagError: not a bag, or a compressed bag that rosbags cannot read.
    """
    fmt, files = bag_files(path)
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


def topic_listing(topics: Mapping[str, TopicInfo]) -> str:
    """The topics for a message: ``"/arm (sensor_msgs/msg/JointState, 700 messages); ..."``."""
    return (
        "; ".join(f"{k} ({v.msgtype}, {v.count} messages)" for k, v in sorted(topics.items()))
        or "no topics"
    )

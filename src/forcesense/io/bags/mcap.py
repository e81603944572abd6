"""MCAP files (https://mcap.dev/spec): records and chunks, the fast reader, the scanner.

See :mod:`forcesense.io.bags.read`. An MCAP file is a magic (:data:`MCAP_MAGIC`) and records:
schema (op 0x03), channel (0x04), message (0x05: channel id, sequence, log time [ns], publish
time [ns], payload) and chunk (0x06: records compressed with ``none``, ``lz4`` or ``zstd``, with
their CRC-32), up to the footer (0x02) or data end (0x0F). :func:`mcap_records` reads records,
:func:`mcap_chunk` a chunk's; on them

* :func:`mcap_blocks` reads an intact file fast: consecutive message records of one length
  inside a chunk are one (k, L) byte array (channel, log time and payload columns), so that
  the decoder (:mod:`forcesense.io.bags.decode`) slices them without a Python object each;
* :func:`scan_mcap` reads a damaged file record by record, as the scanners of
  :mod:`forcesense.io.bags.scan` do: it keeps every message it can, skips a corrupt chunk,
  gives up what a cut one holds, and records each break as a
  :class:`~forcesense.io.bags.errors.BagDamage`.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Iterator
from typing import Any

import numpy as np

from forcesense.io.bags.errors import BagDamage
from forcesense.io.bags.scan import RecordCut, decompress_partial

__all__ = ["MCAP_MAGIC", "mcap_blocks", "mcap_chunk", "mcap_records", "scan_mcap"]

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts with (and ends with)."""


def _mcap_str(buf: Any, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4 : pos + 4 + n]).decode("utf-8", "replace"), pos + 4 + n


def mcap_records(
    buf: Any, start: int, end: int, schemas: dict[int, Any], channels: dict[int, Any],
    counter: list[Any],
) -> Iterator[Any]:  # fmt: skip
    """Events of the MCAP records in ``buf[start:end]``.

    ``("conn", topic, type, encoding, definition, "msg" | "idl")`` for a new channel,
    ``("msg", topic, log time [ns], raw)``, ``("chunk", offset, body, end)`` for a chunk (the
    caller reads it with :func:`mcap_chunk`) and ``("end", offset)`` at the footer or data
    end. ``schemas`` and ``channels`` collect the schema and channel records read so far,
    ``counter`` is ``[messages read, last log time]``.

    Raises:
        RecordCut: a record runs past ``end`` (with its opcode and body offset).
    """
    pos = start
    while pos < end:
        if pos + 9 > end:
            raise RecordCut(pos, "a record header is cut off", 0, pos)
        op = buf[pos]
        (size,) = struct.unpack_from("<Q", buf, pos + 1)
        body, rend = pos + 9, pos + 9 + size
        if rend > end:
            raise RecordCut(
                pos, f"a record of {size} bytes (opcode {op:#04x}) is cut off", op, body
            )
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


def mcap_chunk(buf: Any, body: int, end: int) -> tuple[bytes, int, str]:
    """(records, CRC-32 of the uncompressed records, compression) of a chunk (possibly cut).

    ``body`` is where the chunk record's body starts, ``end`` where the data ends [bytes].
    """
    _, crc = struct.unpack_from("<QI", buf, body + 16)
    comp, p = _mcap_str(buf, body + 28)
    (n,) = struct.unpack_from("<Q", buf, p)
    data = bytes(buf[p + 8 : min(p + 8 + n, end)])
    return data, crc, comp


def scan_mcap(buf: Any, file: str, damage: list[BagDamage]) -> Iterator[Any]:
    """Events (``conn``, ``msg``) of an MCAP file, record by record, recording damage.

    Args:
        buf: the file's bytes (an mmap).
        file: its name, for the damage records.
        damage: where each break found is appended.
    """
    if bytes(buf[:8]) != MCAP_MAGIC:
        damage.append(BagDamage(file, 0, "not an MCAP file (bad magic bytes)", 0))
        return
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    counter: list[Any] = [0, None]
    end = len(buf)
    pos = 8
    try:
        for ev in mcap_records(buf, 8, end, schemas, channels, counter):
            if ev[0] == "end":
                return
            if ev[0] != "chunk":
                yield ev
                continue
            pos, body, rend = ev[1], ev[2], ev[3]
            try:
                data, crc, comp = mcap_chunk(buf, body, rend)
                inner = decompress_partial(data, comp)
                if crc and zlib.crc32(inner) != crc:
                    raise ValueError("chunk checksum mismatch")
                yield from mcap_records(inner, 0, len(inner), schemas, channels, counter)
            except RecordCut as exc:
                damage.append(BagDamage(file, pos, f"corrupt chunk: {exc.why}",
                                        counter[0], counter[1], resumed=True))  # fmt: skip
            except Exception as exc:  # decompression, checksum, malformed records
                damage.append(BagDamage(file, pos, f"corrupt chunk: {exc}", counter[0],
                                        counter[1], resumed=True))  # fmt: skip
        damage.append(BagDamage(file, end, "the file ends without an MCAP footer (cut short?)",
                                counter[0], counter[1]))  # fmt: skip
    except RecordCut as exc:
        off, why, op, body = exc.offset, exc.why, exc.op, exc.body
        if op == 0x06:
            try:
                data, _, comp = mcap_chunk(buf, body, end)
                inner = decompress_partial(data, comp)
                yield from mcap_records(inner, 0, len(inner), schemas, channels, counter)
            except Exception:  # the cut chunk yields what it can
                pass
            why = "the file ends inside a chunk"
        damage.append(BagDamage(file, off, why, counter[0], counter[1]))
    except struct.error as exc:
        damage.append(BagDamage(file, pos, f"malformed record ({exc})", counter[0], counter[1]))


_MIN_RUN = 16


def mcap_blocks(buf: Any, wanted: set[str], block: int) -> Iterator[tuple[str, Any, Any]]:
    """(topic, raws, receive times [ns]) blocks of the messages of an intact MCAP file.

    Inside a chunk, consecutive message records of one length are read as one (k, L) byte
    array (with (k,) log times) instead of one Python object each; other messages come as a
    list of bytes. A block holds at most about ``block`` messages of one topic.

    Args:
        buf: the file's bytes (an mmap).
        wanted: the topics to read.
        block: the messages per block and topic at which a block is handed out.

    Raises:
        RecordCut, ValueError, struct.error: the file is not intact (the caller reads it
            again with the scanner).
    """
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    counter: list[Any] = [0, None]
    arrays: dict[tuple[str, int], tuple[list[np.ndarray], list[np.ndarray], list[int]]] = {}
    lists: dict[str, tuple[list[Any], list[int]]] = {}

    def flush(final: bool) -> Iterator[tuple[str, Any, Any]]:
        for key, (parts, times, rows) in arrays.items():
            if parts and (final or rows[0] >= block):
                yield key[0], np.concatenate(parts), np.concatenate(times)
                arrays[key] = ([], [], [0])
        for topic, (raws, ts) in lists.items():
            if raws and (final or len(raws) >= block):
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

    for ev in mcap_records(buf, 8, len(buf), schemas, channels, counter):
        if ev[0] == "end":
            break
        if ev[0] == "chunk":
            data, crc, comp = mcap_chunk(buf, ev[2], ev[3])
            inner = decompress_partial(data, comp)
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
            raise RecordCut(pos, "a record header is cut off")
        op = data[pos]
        (size,) = struct.unpack_from("<Q", data, pos + 1)
        stride = 9 + size
        if pos + stride > end:
            raise RecordCut(pos, f"a record of {size} bytes is cut off")
        if op != 0x05:
            yield from mcap_records(data, pos, pos + stride, schemas, channels, counter)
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

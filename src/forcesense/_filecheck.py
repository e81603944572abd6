"""Reading user files safely (internal): size, nesting, encoding, ``.npz`` archives, fields.

Every loader of forcesense reads its file through these helpers so that a truncated, corrupt,
hostile or mislabelled file gives one :class:`~forcesense.errors.ForcesenseError` that names
the file and the fix, never an ``EOFError``, ``BadZipFile``, ``RecursionError`` or
``MemoryError`` from below. Each helper takes ``error``, a callable that builds the loader's own
error class from a message (``lambda m: DriveFileError(m, path=p)``).
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import tomllib
import zipfile
import zlib
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np

from forcesense.errors import ForcesenseError, InputError

__all__ = [
    "MAX_DEPTH",
    "MAX_NPZ_BYTES",
    "MAX_TEXT_BYTES",
    "ErrorFactory",
    "check_depth",
    "default_error",
    "field_number",
    "field_numbers",
    "field_str",
    "field_strings",
    "npz_array",
    "parse_json",
    "parse_toml",
    "read_npz",
    "read_text",
    "sniff",
]

MAX_DEPTH = 32  # levels of nesting any forcesense JSON/TOML file may have
MAX_TEXT_BYTES = 64 * 2**20  # a JSON/TOML/CSV file read whole [bytes]
MAX_NPZ_BYTES = 4 * 2**30  # the arrays of one .npz once decompressed [bytes]

ErrorFactory = Callable[[str], ForcesenseError]


def default_error(path: str | Path | None) -> ErrorFactory:
    """A factory of :class:`InputError` prefixed with ``path``."""
    prefix = f"{path}: " if path is not None else ""
    return lambda msg: InputError(prefix + msg, field=None if path is None else str(path))


def sniff(data: bytes) -> str:
    """What ``data`` looks like, for the messages.

    One of ``"npz"``, ``"json"``, ``"toml"``, ``"csv"``, ``"empty"``, ``"text"``, ``"binary"``.
    """
    if not data.strip():
        return "empty"
    if data[:4] == b"PK\x03\x04":
        return "npz"
    head = data[:4096]
    try:
        text = head.decode("utf-8")
    except UnicodeDecodeError as exc:
        if exc.start < len(head) - 4:  # not just a character cut at the end of the head
            return "binary"
        text = head[: exc.start].decode("utf-8")
    if "\x00" in text:
        return "binary"
    s = text.lstrip()
    first = s.splitlines()[0] if s else ""
    if s[:1] == "{" or (s[:1] == "[" and not re.match(r"\[\[?\s*[\w\"'.-]+\s*\]", first)):
        return "json"
    if first.startswith("[") or re.match(r"[\w\"'.-]+\s*=", first):
        return "toml"
    if "," in first or "\t" in first or ";" in first:
        return "csv"
    return "text"


_HINTS = {
    "json": "it looks like JSON text",
    "toml": "it looks like TOML text",
    "csv": "it looks like CSV text: give it as a .csv with --map (or convert it)",
    "text": "it looks like a text file",
    "empty": "it is empty",
    "binary": "it is not a zip archive",
}


def read_text(
    path: str | os.PathLike[str], error: ErrorFactory, *, max_bytes: int = MAX_TEXT_BYTES
) -> str:
    """The UTF-8 text of ``path`` (at most ``max_bytes``).

    Raises:
        the ``error`` of: a missing or unreadable file, one too large, one not UTF-8.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise error(f"the file is {size} bytes, more than the {max_bytes} this reader takes; "
                        "is it the right file?")  # fmt: skip
        data = p.read_bytes()
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror or exc}; check the path") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        kind = sniff(data)
        what = " (it is a .npz archive)" if kind == "npz" else ""
        raise error(f"the file is not UTF-8 text{what} (byte {exc.start}); give the text file "
                    "this option expects") from None  # fmt: skip


def check_depth(text: str, error: ErrorFactory, *, max_depth: int = MAX_DEPTH) -> None:
    """Refuse text whose brackets nest deeper than ``max_depth`` (strings skipped).

    A linear scan before parsing, so a hostile file cannot exhaust the parser's recursion.
    """
    depth = worst = 0
    quote = ""
    escape = False
    for ch in text:
        if quote:
            if escape:
                escape = False
            elif ch == "\\" and quote == '"':
                escape = True
            elif ch == quote or ch == "\n":
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
            if depth > worst:
                worst = depth
                if worst > max_depth:
                    raise error(f"the file nests deeper than {max_depth} levels; a forcesense "
                                "file never does: is it malformed or hostile?")  # fmt: skip
        elif ch in "]}":
            depth = max(depth - 1, 0)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number JSON allows")


def parse_json(text: str, error: ErrorFactory, *, max_depth: int = MAX_DEPTH) -> Any:
    """Parse JSON text (no NaN/Infinity literals, bounded nesting).

    Raises:
        the ``error`` of: malformed JSON, too deep a nesting.
    """
    check_depth(text, error, max_depth=max_depth)
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise error(f"not valid JSON: {exc}") from None


def parse_toml(text: str, error: ErrorFactory, *, max_depth: int = MAX_DEPTH) -> dict[str, Any]:
    """Parse TOML text (bounded nesting); NaN/Inf values are left for the field checks.

    Raises:
        the ``error`` of: malformed TOML, too deep a nesting.
    """
    check_depth(text, error, max_depth=max_depth)
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError, ValueError) as exc:
        raise error(f"not valid TOML: {exc}") from None


_PARALLEL_BYTES = 64 * 2**20  # archives decompressing to more are read with a thread per member


def _members(data: bytes, names: list[str]) -> list[tuple[str, np.ndarray]]:
    """The arrays ``names`` of the .npz in ``data`` (its own reader: threads may share data)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return [(k, np.asarray(z[k])) for k in names]


def read_npz(
    path: str | os.PathLike[str], error: ErrorFactory, *, max_bytes: int = MAX_NPZ_BYTES
) -> dict[str, np.ndarray]:
    """Every array of the ``.npz`` at ``path``, read eagerly with ``allow_pickle=False``.

    Raises:
        the ``error`` of: a missing file, one that is not a zip archive (saying what it looks
        like), a truncated or corrupt archive, an array that needs pickle (object arrays), a
        decompressed size over ``max_bytes``.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise error(f"cannot read the file: {exc.strerror or exc}; check the path") from None
    kind = sniff(data)
    if kind != "npz":
        raise error(f"not a .npz archive ({_HINTS.get(kind, kind)})")
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            infos = zf.infolist()
            total = sum(i.file_size for i in infos)
            if total > max_bytes:
                raise error(f"the archive would decompress to {total} bytes, more than the "
                            f"{max_bytes} this reader takes")  # fmt: skip
            bad = [i.filename for i in infos if not i.filename.endswith(".npy")]
            if bad:
                raise error(f"not a NumPy .npz archive (it holds {bad[:3]})")
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            names = z.files
        if len(names) < 2 or total < _PARALLEL_BYTES:
            return dict(_members(data, names))
        # large archives: members decompressed in parallel (zlib releases the GIL)
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
        with ThreadPoolExecutor(max(1, min(len(names), cores or 1))) as pool:
            parts = list(pool.map(lambda k: _members(data, [k])[0], names))
        return dict(parts)
    except ForcesenseError:
        raise
    except ValueError as exc:
        if "pickle" in str(exc):
            raise error("an array holds pickled objects (object dtype), which forcesense "
                        "never reads: save plain numeric arrays") from None  # fmt: skip
        raise error(f"not a valid .npz (corrupt array: {exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile, zlib.error, KeyError, TypeError,
            NotImplementedError, UnicodeDecodeError, OverflowError,
            MemoryError) as exc:  # fmt: skip
        raise error(f"not a valid .npz (truncated or corrupt zip: {type(exc).__name__}: {exc}); "
                    "write it again") from None  # fmt: skip


def npz_array(
    arrays: dict[str, np.ndarray],
    name: str,
    error: ErrorFactory,
    *,
    kinds: str = "biuf",
    ndim: int | tuple[int, ...] | None = None,
    finite: bool = True,
    required: bool = True,
) -> np.ndarray | None:
    """The array ``name`` of an archive, checked: dtype kind in ``kinds``, ``ndim``, finite.

    Returns None for an absent array that is not ``required``.
    """
    if name not in arrays:
        if required:
            raise error(f"the array {name!r} is missing")
        return None
    arr = arrays[name]
    if arr.dtype.kind not in kinds:
        raise error(f"the array {name!r} has dtype {arr.dtype}, expected a numeric array")
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if arr.ndim not in allowed:
            raise error(f"the array {name!r} has shape {arr.shape}, expected "
                        f"{' or '.join(map(str, allowed))} dimension(s)")  # fmt: skip
    if finite and arr.dtype.kind in "fc" and not np.all(np.isfinite(arr)):
        n = int(np.count_nonzero(~np.isfinite(arr)))
        raise error(f"the array {name!r} holds {n} NaN/Inf value(s); write finite numbers")
    return arr


def field_str(d: Any, key: str, error: ErrorFactory, *, default: Any = ..., where: str = "") -> Any:
    """``d[key]`` as a string (``default`` when absent and given; ``default`` may be None)."""
    if not isinstance(d, dict):
        raise error(f"{where or 'the document'} must be a table/object, got {type(d).__name__}")
    if key not in d:
        if default is ...:
            raise error(f"the field {where + key!r} is missing")
        return default
    v = d[key]
    if v is None and default is None:
        return None
    if not isinstance(v, str):
        raise error(f"the field {where + key!r} must be a string, got {_kind(v)}")
    return v


def field_strings(d: Any, key: str, error: ErrorFactory, *, where: str = "") -> tuple[str, ...]:
    """``d[key]`` as a non-empty list of unique strings."""
    if not isinstance(d, dict) or key not in d:
        raise error(f"the field {where + key!r} is missing")
    v = d[key]
    if not isinstance(v, list) or not v or not all(isinstance(s, str) and s for s in v):
        raise error(f"the field {where + key!r} must be a non-empty list of names, got {_kind(v)}")
    if len(set(v)) != len(v):
        raise error(f"the field {where + key!r} repeats a name: {v}")
    return tuple(v)


def field_number(
    v: Any, name: str, error: ErrorFactory, *, integer: bool = False,
    min_value: float | None = None, positive: bool = False, nonzero: bool = False,
    max_abs: float | None = None,
) -> float:  # fmt: skip
    """``v`` as a finite number (an int with ``integer``), checked against the bounds."""
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise error(f"the field {name!r} must be a number, got {_kind(v)}")
    if integer and not isinstance(v, int):
        raise error(f"the field {name!r} must be an integer, got {v!r}")
    try:
        x = float(v)
    except OverflowError:  # an int beyond float's range
        raise error(f"the field {name!r} must be finite, got an integer of "
                    f"{int(v).bit_length()} bits") from None  # fmt: skip
    if integer:
        x = v
    if not math.isfinite(x):
        raise error(f"the field {name!r} must be finite, got {v!r}")
    if positive and not x > 0:
        raise error(f"the field {name!r} must be positive, got {v!r}")
    if nonzero and x == 0:
        raise error(f"the field {name!r} must be non-zero, got {v!r}")
    if min_value is not None and x < min_value:
        raise error(f"the field {name!r} must be at least {min_value:g}, got {v!r}")
    if max_abs is not None and abs(x) > max_abs:
        raise error(f"the field {name!r} is {v!r}, beyond the plausible ±{max_abs:g}: "
                    "check its unit and the file")  # fmt: skip
    return x


def field_numbers(
    v: Any, name: str, error: ErrorFactory, *, length: int | None = None, scalar_ok: bool = False,
    positive: bool = False, nonzero: bool = False, min_value: float | None = None,
    max_abs: float | None = None,
) -> np.ndarray:  # fmt: skip
    """``v`` (a list of numbers, or one number with ``scalar_ok``) as a finite float array."""
    if scalar_ok and not isinstance(v, list):
        x = field_number(v, name, error, positive=positive, nonzero=nonzero, min_value=min_value,
                         max_abs=max_abs)  # fmt: skip
        return np.full(length if length is not None else 1, x)
    if not isinstance(v, list) or not v:
        raise error(f"the field {name!r} must be a non-empty list of numbers, got {_kind(v)}")
    if length is not None and len(v) != length:
        raise error(f"the field {name!r} must have {length} values (one per joint), "
                    f"got {len(v)}")  # fmt: skip
    out = [field_number(x, f"{name}[{i}]", error, positive=positive, nonzero=nonzero,
                        min_value=min_value, max_abs=max_abs)
           for i, x in enumerate(v)]  # fmt: skip
    return np.array(out, dtype=float)


def _kind(v: Any) -> str:
    if v is None:
        return "null"
    r = repr(v)
    return f"{type(v).__name__} {r[:40] + '...' if len(r) > 40 else r}"

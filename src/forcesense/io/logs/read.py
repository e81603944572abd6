"""Reading robot logs (CSV, with or without a header) through a :class:`LogMapping`.

See :mod:`forcesense.io.logs.load` for the format and the policy on damaged files; this module holds
:class:`LogStream` and :func:`load_log`.
"""

from __future__ import annotations

import glob
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.io.logs.mapping import (
    JOINT_KINDS,
    PLAUSIBLE_RATE,
    TIME_UNITS,
    WRENCH_KINDS,
    LogMapping,
    StreamSpec,
)
from forcesense.recording import RecordingError

__all__ = ["LogStream", "load_log"]

_MAX_LISTED = 40  # columns named in a "not found" message


@dataclass(frozen=True, eq=False)
class LogStream:
    """One signal read from its file (read-only arrays).

    Attributes:
        spec: the stream's :class:`StreamSpec`.
        t_file: (N,) time stamps of the file, converted to [s] on the file's own clock.
        values: (N, m) values in SI.
        offset: the clock offset applied [s]: ``t = t_file + offset``.
        report: what reading found: ``file``, ``rows``, ``columns`` (the header names used),
            ``truncated_last_line``, ``truncated_at_line`` (first line of a damaged end that
            was cut off, or None), ``malformed_lines`` (line numbers dropped),
            ``nan_lines``, ``duplicate_lines``, ``repeated_rows``, ``dropped_repeats``,
            ``offset_source``, ``start_time`` and ``start_time_resolution`` [s] when known.
        dropped_t: (K,) file-clock times [s] of rows dropped for NaN values: alignment
            treats the interval around each as a gap, never interpolating across it.
    """

    spec: StreamSpec
    t_file: FloatArray
    values: FloatArray
    offset: float
    report: dict[str, Any]
    dropped_t: FloatArray = field(default_factory=lambda: np.empty(0))

    @property
    def name(self) -> str:
        """The stream's name."""
        return self.spec.name

    @property
    def kind(self) -> str:
        """The stream's signal kind."""
        return self.spec.kind

    @property
    def t(self) -> FloatArray:
        """(N,) time stamps on the common (reference) clock [s]."""
        return self.t_file + self.offset

    def __len__(self) -> int:
        return len(self.t_file)

    def with_offset(self, offset: float) -> LogStream:
        """The same stream with another clock offset [s]."""
        rep = dict(self.report, offset_source="given")
        return replace(self, offset=float(offset), report=rep)


# ------------------------------------------------------------------------------ files
def _resolve(folder: Path, pattern: str, what: str) -> Path | None:
    hits = sorted(glob.glob(glob.escape(str(folder)) + os.sep + pattern))
    hits = [h for h in hits if Path(h).is_file()]
    if len(hits) > 1:
        raise RecordingError(
            f"{what}: the pattern {pattern!r} matches {len(hits)} files in {folder} "
            f"({', '.join(Path(h).name for h in hits[:5])}); make it match exactly one, or "
            "pass the file itself to load_log",
            field=pattern,
        )
    return Path(hits[0]) if hits else None


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise RecordingError(f"cannot read {path}: {exc}", field=str(path)) from None


def _split_lines(text: str) -> tuple[list[tuple[int, str]], bool]:
    """Numbered non-empty lines, the cut-off last line (no final newline) dropped."""
    lines = text.split("\n")
    truncated = not text.endswith("\n") and bool(lines[-1].strip())
    if truncated or not lines[-1].strip():
        lines = lines[:-1]
    return [(k + 1, ln.rstrip("\r")) for k, ln in enumerate(lines) if ln.strip()], truncated


@dataclass
class _Table:
    """A delimited text file split into fields: the header and every later line."""

    path: Path
    header: list[str] | None
    header_line: int
    delimiter: str
    width: int
    rows: list[tuple[int, list[str] | None]]  # (line number, fields or None when unusable)
    truncated_last_line: bool
    parsed: dict[int, tuple[FloatArray, np.ndarray]] = field(default_factory=dict)
    usable: list[list[str]] = field(default_factory=list)

    def column(self, c: int) -> tuple[FloatArray, np.ndarray]:
        """(values, parsed) of column c over the usable rows (NaN where not a number)."""
        if c not in self.parsed:
            if not self.usable:
                self.usable = [f for _, f in self.rows if f is not None]
            self.parsed[c] = _to_float(list(map(itemgetter(c), self.usable)))
        return self.parsed[c]


def _sniff(line: str) -> str:
    counts = {d: line.count(d) for d in (",", ";", "\t")}
    best = max(counts, key=lambda d: counts[d])
    return best if counts[best] else " "


def _fields(line: str, delimiter: str) -> list[str]:
    """The cells of a line (numbers may keep blanks around them: float() ignores them)."""
    return line.split() if delimiter == " " else line.split(delimiter)


def _read_table(path: Path, header: bool, delimiter: str) -> _Table:
    """Split a file into lines and fields, keeping undecodable or ragged lines as None."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"cannot read {path}: {exc.strerror}", field=str(path)) from None
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    raw = data.split(b"\n")
    truncated = not data.endswith(b"\n") and bool(raw[-1].strip())
    if truncated or not raw[-1].strip():
        raw = raw[:-1]
    lines: list[tuple[int, str | None]] = []
    for k, b in enumerate(raw):
        b = b.rstrip(b"\r")
        if not b.strip():
            continue
        try:
            text = b.decode("utf-8")
        except UnicodeDecodeError:
            lines.append((k + 1, None))
            continue
        if text.lstrip().startswith("#"):
            continue
        lines.append((k + 1, None if "\x00" in text else text))
    first = next((ln for _, ln in lines if ln is not None), None)
    if first is None:
        raise RecordingError(f"{path} holds no complete, readable lines", field=str(path))
    delim = _sniff(first) if delimiter == "auto" else delimiter
    trailing = delim != " " and first.rstrip().endswith(delim)
    names: list[str] | None = None
    header_line = 0
    if header:
        header_line, head = next((n, ln) for n, ln in lines if ln is not None)
        lines = [(n, ln) for n, ln in lines if n > header_line]
        names = [
            c.strip()
            for c in _fields(head.rstrip().removesuffix(delim) if trailing else head, delim)
        ]
        if all(_is_number(c) for c in names):
            raise RecordingError(
                f"{path}, line {header_line}: the first line holds numbers, not column names: "
                "the file has no header; name the columns by index (columns = [1, 2, ...], "
                "time_column = 0)",
                field=str(path),
            )
    rows: list[tuple[int, list[str] | None]] = []
    width = len(names) if names is not None else -1
    for n, ln in lines:
        if ln is None:
            rows.append((n, None))
            continue
        if trailing:
            ln = ln.rstrip().removesuffix(delim)
        cells = _fields(ln, delim)
        if width < 0:
            width = len(cells)
        rows.append((n, cells if len(cells) == width else None))
    return _Table(path, names, header_line, delim, width, rows, truncated)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


# ------------------------------------------------------------------------------ columns
def _listing(header: Sequence[str]) -> str:
    shown = ", ".join(header[:_MAX_LISTED])
    more = f", ... ({len(header)} in all)" if len(header) > _MAX_LISTED else ""
    return shown + more


def _name_index(table: _Table, name: str, spec: StreamSpec, what: str) -> int:
    header = table.header or []
    if name not in header:
        raise _missing(table, spec, f"{what} column {name!r}")
    _unique(table, header, [header.index(name)], spec)
    return header.index(name)


def _unique(table: _Table, header: list[str], cols: Sequence[int], spec: StreamSpec) -> None:
    """Refuse columns whose header name appears more than once (which one is meant?)."""
    dup = sorted({header[c] for c in cols if header.count(header[c]) > 1})
    if dup:
        raise RecordingError(
            f"{table.path.name}: the header names {dup} more than once; stream {spec.name!r} "
            "reads them: fix the header or name the columns by index",
            field=spec.name,
        )


def _patterns(spec: StreamSpec) -> tuple[str, ...]:
    p = spec.pattern
    return (p,) if isinstance(p, str) else tuple(p or ())


def _missing(table: _Table, spec: StreamSpec, what: str) -> RecordingError:
    have = _listing(table.header or [])
    return RecordingError(
        f"{table.path.name}: stream {spec.name!r} ({spec.kind}) needs the {what}, which the "
        f"file does not have; it has the columns: {have}. Fix the mapping's column names "
        "(or column_prefix)",
        field=spec.name,
    )


def _column_ref(table: _Table, ref: int | str, spec: StreamSpec, what: str) -> int:
    if isinstance(ref, str):
        return _name_index(table, ref, spec, what)
    if ref >= table.width:
        raise RecordingError(
            f"{table.path} has {table.width} columns; stream {spec.name!r} reads {what} "
            f"column {ref}",
            field=str(table.path),
        )
    return ref


def _time_columns(table: _Table, spec: StreamSpec) -> tuple[int, int | None]:
    tc = spec.time_column
    if isinstance(tc, tuple):
        have = [c for c in tc if table.header is not None and c in table.header]
        if not have:
            raise _missing(table, spec, f"time column (one of {list(tc)})")
        tc = have[0]
    t_idx = _column_ref(table, tc, spec, "time")
    ns = spec.time_nsec_column
    return t_idx, None if ns is None else _column_ref(table, ns, spec, "nanosecond time")


def _value_count(spec: StreamSpec, n_joints: int) -> int | None:
    if spec.kind in JOINT_KINDS:
        return n_joints
    return 6 if spec.kind in WRENCH_KINDS else None


def _prefix_ok(prefix: str) -> bool:
    return not prefix or not prefix[-1].isalnum()


def _pattern_columns(
    table: _Table, header: list[str], spec: StreamSpec, n_joints: int
) -> tuple[list[int], list[str]] | None:
    """The header columns a stream's pattern(s) name, or None when no pattern matches."""
    want = _value_count(spec, n_joints)
    for pat in _patterns(spec):
        token = "{i}" if "{i}" in pat else "{j}"
        base = 0 if token == "{i}" else 1
        left, right = pat.split(token)
        pre = "(?P<pre>.*?)" if spec.column_prefix == "*" else re.escape(spec.column_prefix)
        rx = re.compile(f"^{pre}{re.escape(left)}(?P<idx>[0-9]+){re.escape(right)}$")
        found: dict[str, dict[int, int]] = {}
        for col, name in enumerate(header):
            m = rx.match(name)
            if m is None:
                continue
            p = m.groupdict().get("pre") or ""
            if spec.column_prefix == "*" and not _prefix_ok(p):
                continue
            found.setdefault(p, {})[int(m.group("idx"))] = col
        fits: dict[str, list[int]] = {}
        for p, idx in found.items():
            if want is None:
                n = 0
                while base + n in idx:
                    n += 1
            elif spec.kind in WRENCH_KINDS and base + 3 not in idx:
                n = 3
            else:
                n = want
            if n == 0 or any(base + k not in idx for k in range(n)):
                continue
            if want is not None and base + n in idx:
                extra = header[idx[base + n]]
                raise RecordingError(
                    f"{table.path.name}: stream {spec.name!r} ({spec.kind}) expects {n} "
                    f"columns {pat!r}, but the file also has {extra!r}: more joints than the "
                    f"mapping's {n_joints} joint names (or a 1-based layout read as 0-based); "
                    "fix joint_names or the pattern",
                    field=spec.name,
                )
            fits[p] = [idx[base + k] for k in range(n)]
        if len(fits) > 1:
            raise RecordingError(
                f"{table.path.name}: stream {spec.name!r}: the pattern {pat!r} matches with "
                f"the prefixes {sorted(fits)}; set column_prefix to one of them",
                field=spec.name,
            )
        if fits:
            cols = next(iter(fits.values()))
            _unique(table, header, cols, spec)
            return cols, [header[c] for c in cols]
    return None


def _named_columns(table: _Table, header: list[str], spec: StreamSpec) -> list[int] | None:
    names = [str(c) for c in spec.columns or ()]
    if spec.column_prefix != "*":
        full = [spec.column_prefix + n for n in names]
        if not all(n in header for n in full):
            return None
        _unique(table, header, [header.index(n) for n in full], spec)
        return [header.index(n) for n in full]
    pres = {h[: len(h) - len(names[0])] for h in header if h.endswith(names[0])}
    fits = sorted(p for p in pres if _prefix_ok(p) and all(p + n in header for n in names))
    if len(fits) > 1:
        raise RecordingError(
            f"{table.path.name}: stream {spec.name!r}: the columns {names} exist with the "
            f"prefixes {fits}; set column_prefix to one of them",
            field=spec.name,
        )
    cols = [header.index(fits[0] + n) for n in names] if fits else None
    if cols is not None:
        _unique(table, header, cols, spec)
    return cols


def _value_columns(
    table: _Table, spec: StreamSpec, n_joints: int, skip: Sequence[int]
) -> tuple[list[int], list[str]] | None:
    """(column indices, names) of a stream's values; None when named columns are missing."""
    if spec.pattern is not None or (spec.columns and isinstance(spec.columns[0], str)):
        if table.header is None:
            raise RecordingError(
                f"{table.path.name}: stream {spec.name!r} names its columns but the file is "
                "read without a header",
                field=spec.name,
            )
        if spec.pattern is not None:
            return _pattern_columns(table, table.header, spec, n_joints)
        cols = _named_columns(table, table.header, spec)
        return None if cols is None else (cols, [table.header[c] for c in cols])
    if spec.columns is None:
        cols = [c for c in range(table.width) if c not in skip]
    else:
        cols = [int(c) for c in spec.columns]
        if max(cols) >= table.width:
            raise RecordingError(
                f"{table.path} has {table.width} columns; stream {spec.name!r} reads column "
                f"{max(cols)}",
                field=str(table.path),
            )
    names = [table.header[c] for c in cols] if table.header else [str(c) for c in cols]
    return cols, names


# ------------------------------------------------------------------------------ parsing
def _to_float(cells: list[str]) -> tuple[FloatArray, np.ndarray]:
    """Parse cells; returns (values with NaN where unparsable, parsed mask)."""
    try:
        return np.array(cells, dtype=float), np.ones(len(cells), bool)
    except ValueError:
        out = np.full(len(cells), np.nan)
        ok = np.zeros(len(cells), bool)
        for k, c in enumerate(cells):
            try:
                out[k] = float(c)
                ok[k] = True
            except ValueError:
                pass
        return out, ok


def _stream_arrays(
    table: _Table, spec: StreamSpec, cols: list[int], t_idx: int, ns_idx: int | None
) -> tuple[FloatArray, FloatArray, list[int], dict[str, Any]]:
    """Time [s], values, line numbers and a report of one stream's columns of a table."""
    rows = table.rows
    usable = np.array([f is not None for _, f in rows], bool)
    line_nos = np.array([n for n, _ in rows], int)
    need = [t_idx, *([] if ns_idx is None else [ns_idx]), *cols]
    parsed = np.empty((int(usable.sum()), len(need)))
    ok = np.ones(len(parsed), bool)
    for k, c in enumerate(need):
        parsed[:, k], ok_k = table.column(c)
        ok &= ok_k
    time_ok = np.all(np.isfinite(parsed[:, : len(need) - len(cols)]), axis=1)
    row_ok = np.zeros(len(rows), bool)
    row_ok[usable] = ok & time_ok
    data = np.full((len(rows), len(need)), np.nan)
    data[usable] = parsed
    good = np.flatnonzero(row_ok)
    if len(good) == 0:
        raise RecordingError(
            f"{table.path}: no line has numbers in the columns stream {spec.name!r} reads "
            f"(delimiter {table.delimiter!r}); check the delimiter and the columns",
            field=str(table.path),
        )
    bad = np.flatnonzero(~row_ok)
    tail = bad[bad > good[-1]]
    inner = bad[bad < good[-1]]
    report: dict[str, Any] = {
        "file": table.path.name,
        "truncated_last_line": table.truncated_last_line,
        "truncated_at_line": int(line_nos[tail[0]]) if len(tail) else None,
        "malformed_lines": [int(n) for n in line_nos[inner]],
    }
    if len(inner) and len(inner) > spec.max_bad_fraction * (len(rows) - len(tail)):
        n0 = int(line_nos[inner[0]])
        raise RecordingError(
            f"{table.path}, line {n0}: not {table.width} fields separated by "
            f"{table.delimiter!r} with numbers where stream {spec.name!r} reads them "
            f"({len(inner)} such line(s) of {len(rows)}); fix the file or allow a few with "
            "max_bad_fraction",
            field=str(table.path),
        )
    data = data[good]
    t = data[:, 0] * TIME_UNITS[spec.time_unit]
    if ns_idx is not None:
        t = t + data[:, 1] * 1e-9
    return t, data[:, len(need) - len(cols) :], [int(n) for n in line_nos[good]], report


def _drop_nan(
    t: FloatArray, values: FloatArray, lines: list[int], spec: StreamSpec, path: Path,
    names: list[str], report: dict[str, Any],
) -> tuple[FloatArray, FloatArray, list[int], FloatArray]:  # fmt: skip
    finite = np.all(np.isfinite(values), axis=1)
    report["nan_lines"] = [lines[k] for k in np.flatnonzero(~finite)]
    if finite.all():
        return t, values, lines, np.empty(0)
    if spec.nan == "error":
        k = int(np.flatnonzero(~finite)[0])
        col = int(np.flatnonzero(~np.isfinite(values[k]))[0])
        raise RecordingError(
            f"{path}, line {lines[k]}, column {names[col]}: '{values[k, col]}' is not a "
            f"finite number (NaN/Inf) in stream {spec.name!r}; fix or remove that line, or "
            'set nan = "drop" to drop such rows (they become gaps)',
            field=str(path),
        )
    keep = np.flatnonzero(finite)
    return t[finite], values[finite], [lines[k] for k in keep], t[~finite]


def _check_time(
    t: FloatArray, values: FloatArray, lines: list[int], spec: StreamSpec, path: Path,
    report: dict[str, Any],
) -> tuple[FloatArray, FloatArray, list[int]]:  # fmt: skip
    d = np.diff(t)
    report["duplicate_lines"] = []
    if spec.duplicates == "drop" and np.any(d == 0):
        dup = np.r_[False, d == 0]
        same = np.r_[False, np.all(values[1:] == values[:-1], axis=1)]
        clash = np.flatnonzero(dup & ~same)
        if len(clash):
            k = int(clash[0])
            raise RecordingError(
                f"{path}, line {lines[k]}: the time stamp {t[k]!r} [s] repeats the previous "
                "line's with different values; forcesense cannot tell which is right: fix the "
                "log (a clock with too coarse a resolution?)",
                field=str(path),
            )
        report["duplicate_lines"] = [lines[k] for k in np.flatnonzero(dup)]
        keep = np.flatnonzero(~dup)
        t, values, lines = t[~dup], values[~dup], [lines[k] for k in keep]
        d = np.diff(t)
    if np.any(d <= 0):
        i = int(np.flatnonzero(d <= 0)[0])
        how = "repeats" if d[i] == 0 else "goes back from"
        hint = ' or set duplicates = "drop" for a logger that writes a state twice'
        hint = hint if d[i] == 0 else ""
        raise RecordingError(
            f"{path}, line {lines[i + 1]}: the time stamp {how} the previous line's "
            f"({t[i + 1]!r} after {t[i]!r} [s]); time must increase strictly (sort the rows, "
            f"drop duplicates{hint}, or check for a clock reset)",
            field=str(path),
        )
    if spec.kind != "other" and len(t) >= 3:
        rate = 1.0 / float(np.median(d))
        lo, hi = PLAUSIBLE_RATE
        if not lo <= rate <= hi:
            raise RecordingError(
                f"{path}: stream {spec.name!r} is sampled at {rate:.3g} Hz with time_unit "
                f"{spec.time_unit!r}, outside the {lo:g} Hz to {hi:g} Hz of robot and sensor "
                "logs: the time column is probably in another unit; set time_unit "
                "(s, ms, us, ns)",
                field=spec.name,
            )
    return t, values, lines


def _check_range(
    values: FloatArray, lines: list[int], spec: StreamSpec, path: Path, names: list[str]
) -> None:
    bound = spec.plausible_max_abs(values.shape[1])
    if bound is None or len(values) == 0:
        return
    over = np.abs(values) > bound
    if not over.any():
        return
    k, col = (int(x) for x in np.argwhere(over)[0])
    raise RecordingError(
        f"{path}, line {lines[k]}, column {names[col]}: {values[k, col]:.6g} (SI) is not a "
        f"plausible {spec.kind} for stream {spec.name!r} declared in {spec.unit_label()} "
        f"(|value| ≤ {bound[col]:.4g} in SI): the column is probably in another unit; fix "
        "unit (force_unit, torque_unit, scale), or raise max_abs if the values are real",
        field=spec.name,
    )


def _read_stream(
    table: _Table, spec: StreamSpec, n_joints: int
) -> tuple[FloatArray, FloatArray, dict[str, Any], FloatArray] | None:
    """One stream's (t [s], SI values, report, NaN-dropped times); None if columns missing."""
    path = table.path
    t_idx, ns_idx = _time_columns(table, spec)
    found = _value_columns(table, spec, n_joints, [t_idx, *([] if ns_idx is None else [ns_idx])])
    if found is None:
        if not spec.required:
            return None
        what = (
            f"columns {list(_patterns(spec))} (with prefix {spec.column_prefix!r})"
            if spec.pattern is not None
            else f"columns {[spec.column_prefix + str(c) for c in spec.columns or ()]}"
        )
        raise _missing(table, spec, what)
    cols, names = found
    if spec.kind in JOINT_KINDS and len(cols) != n_joints:
        raise RecordingError(
            f"{path.name}: stream {spec.name!r} ({spec.kind}) has {len(cols)} value columns but "
            f"the mapping names {n_joints} joints",
            field=spec.name,
        )
    t, values, lines, report = _stream_arrays(table, spec, cols, t_idx, ns_idx)
    report["columns"] = names
    report["time_column"] = table.header[t_idx] if table.header else t_idx
    t, values, lines, dropped_t = _drop_nan(t, values, lines, spec, path, names, report)
    t, values, lines = _check_time(t, values, lines, spec, path, report)
    values = values * spec.unit_factors(values.shape[1])
    _check_range(values, lines, spec, path, names)
    report["rows"] = len(t)
    return t, values, report, dropped_t


def _read_start_time(path: Path) -> tuple[float, float, int]:
    """(start time [s], its resolution [s], number of rows) of a start-time file."""
    numbered, _ = _split_lines(_read_text(path))
    if not numbered:
        raise RecordingError(f"{path}: the start-time file is empty", field=str(path))
    first = numbered[0][1].split(",")[0].strip()
    try:
        value = float(first)
    except ValueError:
        raise RecordingError(
            f"{path}, line {numbered[0][0]}: {first!r} is not a time [s]", field=str(path)
        ) from None
    if not math.isfinite(value):
        raise RecordingError(f"{path}: the start time is not finite", field=str(path))
    mantissa, _, exponent = first.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    resolution = 10.0 ** (int(exponent or 0) - decimals)
    return value, resolution, len(numbered)


def load_log(
    folder: str | os.PathLike[str],
    mapping: LogMapping,
    *,
    streams: Sequence[str] | None = None,
) -> dict[str, LogStream]:
    """Read the streams of ``mapping`` from a log folder or a single log file.

    Args:
        folder: the folder holding one log's files, or the log file itself when every stream
            of the mapping reads one file (the single-file layouts: libfranka, RTDE, FRI).
        mapping: which file and columns are what (e.g. :func:`bundled_mapping`).
        streams: names of the streams to read (default all); the reference is always read.

    Returns:
        ``{name: LogStream}`` for every stream found (optional streams whose file or columns
        are missing are left out), time stamps on the reference clock.

    Raises:
        RecordingError: missing folder, file or columns (the message lists the columns the
            file has), ambiguous pattern or prefix, malformed lines or NaN/Inf values (naming
            the line; see the stream's ``max_bad_fraction`` and ``nan``), non-increasing time
            stamps, implausible values or sample rate for the declared units, a wrong number
            of columns for the kind, a stream whose start time is needed but missing.
    """
    given = Path(folder)
    single: Path | None = None
    if given.is_file():
        if mapping.single_file is None:
            raise RecordingError(
                f"{given} is a file, but the mapping {mapping.name or ''!r} reads several "
                f"files ({sorted({s.file for s in mapping.streams})}); pass their folder",
                field="folder",
            )
        single, base = given, given.parent
    elif given.is_dir():
        base = given
    else:
        raise RecordingError(f"{given} is not a folder or a file", field="folder")
    wanted = list(mapping.names) if streams is None else list(streams)
    for n in wanted:
        mapping.stream(n)  # unknown names fail here
    if mapping.reference not in wanted:
        wanted.insert(0, mapping.reference)
    ref = mapping.stream(mapping.reference)
    ref_start = None
    if ref.start_time_file is not None:
        p = _resolve(base, ref.start_time_file, f"stream {ref.name!r}")
        ref_start = None if p is None else _read_start_time(p)
    tables: dict[tuple[Path, bool, str], _Table] = {}
    out: dict[str, LogStream] = {}
    ref_path = single or _resolve(base, ref.file, f"stream {ref.name!r}")
    for name in wanted:
        spec = mapping.stream(name)
        path = single or _resolve(base, spec.file, f"stream {name!r}")
        if path is None:
            if not spec.required:
                continue
            have = sorted(p.name for p in base.iterdir())[:20]
            raise RecordingError(
                f"{base}: no file matches {spec.file!r} (stream {name!r}, kind {spec.kind}); "
                f"the folder holds {', '.join(have) or 'nothing'}",
                field=spec.file,
            )
        key = (path, spec.header, spec.delimiter)
        if key not in tables:
            tables[key] = _read_table(path, spec.header, spec.delimiter)
        got = _read_stream(tables[key], spec, len(mapping.joint_names))
        if got is None:
            continue
        t, values, report, dropped_t = got
        repeated = np.r_[False, np.all(np.diff(values, axis=0) == 0, axis=1)]
        report["repeated_rows"] = int(repeated.sum())
        report["dropped_repeats"] = 0
        if spec.repeats == "drop" and repeated.any():
            t, values = t[~repeated], values[~repeated]
            report["dropped_repeats"] = int(repeated.sum())
        offset, source = float(spec.clock_offset), "clock_offset"
        if path == ref_path and name != mapping.reference and not spec.clock_offset:
            source = "the reference's file"
        if spec.start_time_file is not None and name != mapping.reference:
            sp = _resolve(base, spec.start_time_file, f"stream {name!r}")
            missing = [spec.start_time_file] if sp is None else []
            if ref_start is None:
                missing.append(ref.start_time_file or f"(none declared for {ref.name!r})")
            if sp is None or ref_start is None:
                if spec.required:
                    raise RecordingError(
                        f"{base}: stream {name!r} is on its own clock but the start-time "
                        f"file(s) {missing} are missing, so it cannot be put on the clock of "
                        f"{mapping.reference!r}",
                        field=name,
                    )
                source = f"clock_offset only (start-time file(s) {missing} missing)"
            else:
                start, resolution, _ = _read_start_time(sp)
                offset += start - ref_start[0]
                source = "start-time files" + (" + clock_offset" if spec.clock_offset else "")
                report["start_time"] = start
                report["start_time_resolution"] = max(resolution, ref_start[1])
        elif name == mapping.reference:
            source = "reference" + (" + clock_offset" if spec.clock_offset else "")
            if ref_start is not None:
                report["start_time"] = ref_start[0]
                report["start_time_resolution"] = ref_start[1]
        report["offset_source"] = source
        for a in (t, values, dropped_t):
            a.setflags(write=False)
        out[name] = LogStream(spec, t, values, offset, report, dropped_t)
    return out

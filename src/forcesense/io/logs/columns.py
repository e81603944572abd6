"""Which columns of a log file a stream reads: time, nanoseconds, values by index, name or pattern.

Step two of :func:`~forcesense.io.logs.load.load_log`, on a
:class:`~forcesense.io.logs.textfile.LogFile`: :func:`time_columns` finds a stream's time
column (an index, a name, or the first of several candidate names the header has) and its
nanosecond column; :func:`value_columns` its value columns: indices, header names (after a
``column_prefix``, ``"*"`` for any prefix ending in a non-alphanumeric character, as long as one
fits) or a pattern (``actual_q_{i}``: as many columns as the kind needs, one per joint or 6 for
a wrench; every consecutive index for ``other``). A missing column is an error that lists the
columns the file has (:func:`missing_columns`); so are two prefixes that fit, more joint
columns than joint names, and a header that names a column twice.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from forcesense.io.logs.spec import JOINT_KINDS, WRENCH_KINDS, StreamSpec
from forcesense.io.logs.textfile import LogFile
from forcesense.recording import RecordingError

__all__ = ["missing_columns", "stream_patterns", "time_columns", "value_columns"]

_MAX_LISTED = 40  # columns named in a "not found" message


def _listing(header: Sequence[str]) -> str:
    shown = ", ".join(header[:_MAX_LISTED])
    more = f", ... ({len(header)} in all)" if len(header) > _MAX_LISTED else ""
    return shown + more


def _name_index(table: LogFile, name: str, spec: StreamSpec, what: str) -> int:
    header = table.header or []
    if name not in header:
        raise missing_columns(table, spec, f"{what} column {name!r}")
    _unique(table, header, [header.index(name)], spec)
    return header.index(name)


def _unique(table: LogFile, header: list[str], cols: Sequence[int], spec: StreamSpec) -> None:
    """Refuse columns whose header name appears more than once (which one is meant?)."""
    dup = sorted({header[c] for c in cols if header.count(header[c]) > 1})
    if dup:
        raise RecordingError(
            f"{table.path.name}: the header names {dup} more than once; stream {spec.name!r} "
            "reads them: fix the header or name the columns by index",
            field=spec.name,
        )


def stream_patterns(spec: StreamSpec) -> tuple[str, ...]:
    """The stream's column name patterns (``()`` when it has none)."""
    p = spec.pattern
    return (p,) if isinstance(p, str) else tuple(p or ())


def missing_columns(table: LogFile, spec: StreamSpec, what: str) -> RecordingError:
    """The error for columns a stream needs and the file lacks (it lists the file's columns)."""
    have = _listing(table.header or [])
    return RecordingError(
        f"{table.path.name}: stream {spec.name!r} ({spec.kind}) needs the {what}, which the "
        f"file does not have; it has the columns: {have}. Fix the mapping's column names "
        "(or column_prefix)",
        field=spec.name,
    )


def _column_ref(table: LogFile, ref: int | str, spec: StreamSpec, what: str) -> int:
    if isinstance(ref, str):
        return _name_index(table, ref, spec, what)
    if ref >= table.width:
        raise RecordingError(
            f"{table.path} has {table.width} columns; stream {spec.name!r} reads {what} "
            f"column {ref}",
            field=str(table.path),
        )
    return ref


def time_columns(table: LogFile, spec: StreamSpec) -> tuple[int, int | None]:
    """(time column, nanosecond column or None) of a stream in a file.

    Raises:
        RecordingError: a named column the header lacks (or names twice), an index beyond
            the file's width.
    """
    tc = spec.time_column
    if isinstance(tc, tuple):
        have = [c for c in tc if table.header is not None and c in table.header]
        if not have:
            raise missing_columns(table, spec, f"time column (one of {list(tc)})")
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
    table: LogFile, header: list[str], spec: StreamSpec, n_joints: int
) -> tuple[list[int], list[str]] | None:
    """The header columns a stream's pattern(s) name, or None when no pattern matches."""
    want = _value_count(spec, n_joints)
    for pat in stream_patterns(spec):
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


def _named_columns(table: LogFile, header: list[str], spec: StreamSpec) -> list[int] | None:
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


def value_columns(
    table: LogFile, spec: StreamSpec, n_joints: int, skip: Sequence[int]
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

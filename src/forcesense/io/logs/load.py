"""Reading the streams of a robot log (CSV, with or without a header): :func:`load_log`.

See :mod:`forcesense.io.logs.read` for the layouts and :mod:`forcesense.io.logs.mapping` for the
mapping that names the files and columns. :func:`load_log` finds each stream's file, splits it
(:mod:`~forcesense.io.logs.textfile`), finds its columns (:mod:`~forcesense.io.logs.columns`),
parses them, converts them to SI, checks them, and puts each stream on the reference clock.

Damaged files, and the policy for each case (never a silent wrong number):

* **a cut-off last line** (the logger was stopped mid-write): a last line without a final
  newline is dropped even when it parses, since its last number may be cut; reported as
  ``truncated_last_line``;
* **a damaged end** (lines that do not parse, from some line to the end of the file: a crash,
  a full disk, NUL bytes): the readable part before it is read, and the line where it broke
  is reported as ``truncated_at_line``;
* **malformed lines inside the file** (wrong field count, non-numbers, undecodable bytes) are
  errors naming the line; ``max_bad_fraction`` lets a stream drop (and report) a few;
* **missing files or columns** are errors listing what the folder or the header has (an
  optional stream, ``required = false``, is skipped);
* **NaN/Inf cells** in a stream's columns are errors naming the line and column, or with
  ``nan = "drop"`` the rows are dropped, reported, and become gaps in alignment (never
  interpolated across); cells of columns no stream reads are not looked at;
* **non-monotonic time stamps** are errors naming the line; **duplicated stamps** too, or
  with ``duplicates = "drop"`` a repeated row (same stamp, same values: a recorder that wrote
  one state twice) is dropped and reported; different values at one stamp always raise;
* **repeated values** (a new stamp, the previous row's values) are kept and counted
  (``repeats = "keep"``): a sensor that logs at a fixed rate repeats its output while the
  load does not change; ``repeats = "drop"`` keeps the first row of each run;
* **mixed units**: values implausible for the declared unit (|q| beyond 4π rad, currents
  beyond 200 A, ...: :data:`PLAUSIBLE_MAX_ABS`) and sample rates implausible for the declared
  ``time_unit`` (:data:`PLAUSIBLE_RATE`) are errors that say which unit is probably meant;
* **files of one log with different row counts**: every stream keeps its own samples; they
  are joined on time by interpolation, never by row index.

Time on the common clock: ``t = t_file · time_factor (+ nsec · 1e-9) + start_offset +
clock_offset``, where ``start_offset = start(stream) − start(reference)`` when both have a
start-time file, else 0.
"""

from __future__ import annotations

import glob
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.io.logs.columns import (
    missing_columns,
    stream_patterns,
    time_columns,
    value_columns,
)
from forcesense.io.logs.mapping import LogMapping
from forcesense.io.logs.spec import JOINT_KINDS, PLAUSIBLE_RATE, TIME_UNITS, StreamSpec
from forcesense.io.logs.stream import LogStream
from forcesense.io.logs.textfile import LogFile, read_log_file
from forcesense.recording import RecordingError

__all__ = ["load_log"]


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


def _stream_arrays(
    table: LogFile, spec: StreamSpec, cols: list[int], t_idx: int, ns_idx: int | None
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
    table: LogFile, spec: StreamSpec, n_joints: int
) -> tuple[FloatArray, FloatArray, dict[str, Any], FloatArray] | None:
    """One stream's (t [s], SI values, report, NaN-dropped times); None if columns missing."""
    path = table.path
    t_idx, ns_idx = time_columns(table, spec)
    found = value_columns(table, spec, n_joints, [t_idx, *([] if ns_idx is None else [ns_idx])])
    if found is None:
        if not spec.required:
            return None
        what = (
            f"columns {list(stream_patterns(spec))} (with prefix {spec.column_prefix!r})"
            if spec.pattern is not None
            else f"columns {[spec.column_prefix + str(c) for c in spec.columns or ()]}"
        )
        raise missing_columns(table, spec, what)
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
    tables: dict[tuple[Path, bool, str], LogFile] = {}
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
            tables[key] = read_log_file(path, spec.header, spec.delimiter)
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

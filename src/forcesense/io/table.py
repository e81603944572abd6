"""Numeric CSV tables with a header row: the format of load sets, signals and wrenches.

A table is read into an ordered ``dict`` of column name to float array. Every value must be a
finite number; the error names the file, line and column of the first bad cell. Output is
written atomically (a failed write leaves no partial file).
"""

from __future__ import annotations

import io
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from forcesense._atomic import atomic_write_text
from forcesense._validate import FloatArray
from forcesense.errors import InputError, NonFiniteError, ShapeError
from forcesense.io.delimited import sniff_delimiter, split_fields

__all__ = ["read_table", "select_columns", "write_table"]


def read_table(path: str | os.PathLike[str], *, allow_nan: bool = False) -> dict[str, FloatArray]:
    """Read a CSV file with a header row into ``{column: values}``.

    Lines starting with ``#`` are comments. Columns are separated by commas, semicolons, tabs
    or runs of blanks, found from the header and the first row by the rule of
    :mod:`forcesense.io.delimited` (which the log reader uses too); double-quoted names may
    hold the delimiter. ``allow_nan`` accepts ``nan`` cells (what
    ``forcesense estimate`` writes for components the joints cannot see); Inf is refused.

    Raises:
        InputError: unreadable file, no header, duplicate or empty column names, ragged rows,
            non-numeric cells.
        NonFiniteError: NaN (unless allowed) or Inf cells.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{p}: cannot read the file: {exc.strerror}", field=str(p)) from None
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines()) if ln.strip()]
    lines = [(i, ln) for i, ln in lines if not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{p}: the file is empty; expected a header row", field=str(p))
    delimiter = sniff_delimiter(lines[0][1], (ln for _, ln in lines[1:]))
    rows = [split_fields(ln, delimiter) for _, ln in lines]
    header = [h.strip() for h in rows[0]]
    if any(not h for h in header) or len(set(header)) != len(header):
        raise InputError(
            f"{p}: the header {header} has empty or duplicate column names", field="header"
        )
    if len(rows) < 2:
        raise InputError(f"{p}: the file has a header but no data rows", field=str(p))
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:]):
        line_no = lines[r + 1][0]
        if len(row) != len(header):
            raise ShapeError(
                f"{p}, line {line_no}: {len(row)} values but the header has {len(header)} columns",
                field=str(p),
            )
        for c, cell in enumerate(row):
            try:
                data[r, c] = float(cell)
            except ValueError:
                raise InputError(
                    f"{p}, line {line_no}, column {header[c]!r}: {cell!r} is not a number",
                    field=header[c],
                ) from None
    bad = np.isinf(data) if allow_nan else ~np.isfinite(data)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise NonFiniteError(
            f"{p}, line {lines[r + 1][0]}, column {header[c]!r}: NaN/Inf value; remove or "
            "interpolate the sample",
            field=header[c],
        )
    return {name: data[:, i].copy() for i, name in enumerate(header)}


def select_columns(
    table: Mapping[str, FloatArray], names: Sequence[str], what: str, source: str = ""
) -> FloatArray:
    """Return the named columns of ``table`` stacked as (rows, len(names)).

    Raises:
        InputError: a column is missing; the message lists the columns that are there.
    """
    missing = [n for n in names if n not in table]
    if missing:
        where = f"{source}: " if source else ""
        raise InputError(
            f"{where}{what} column(s) {', '.join(missing)} not found; the file has "
            f"{', '.join(table)}. Name the columns with the command's options",
            field=missing[0],
        )
    return np.column_stack([table[n] for n in names])


def write_table(
    path: str | os.PathLike[str],
    columns: Mapping[str, FloatArray],
    *,
    comment: str | None = None,
    fmt: str = "%.10g",
) -> Path:
    """Write ``{column: values}`` as CSV with a header row, atomically."""
    names = list(columns)
    arrays = [np.asarray(columns[n], dtype=float).reshape(-1) for n in names]
    lengths = {len(a) for a in arrays}
    if len(lengths) > 1:
        raise ShapeError(f"columns have different lengths {sorted(lengths)}", field="columns")
    buf = io.StringIO()
    if comment:
        for line in comment.splitlines():
            buf.write(f"# {line}\n")
    buf.write(",".join(names) + "\n")
    if arrays:
        np.savetxt(buf, np.column_stack(arrays), delimiter=",", fmt=fmt)
    return atomic_write_text(path, buf.getvalue())

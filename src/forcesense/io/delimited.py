"""Delimited text lines: which character separates the fields, and the fields of a line.

The one rule both CSV readers use (:func:`forcesense.io.table.read_table` and the log reader
:func:`forcesense.io.logs.load_log` with ``delimiter = "auto"``), given the first line of a
file (its header, or its first row when it has none) and the lines after it:

1. the candidates are ``,``, ``;`` and tab, counted in the first line where they separate
   fields (not inside quoted ones); the most frequent comes first (ties in that order);
2. several candidates: the first under which the next line has as many fields as the first
   line (a header ``a,b;c;d`` over rows ``1,2`` is comma-separated); none fits: the most
   frequent;
3. no candidate: fields are separated by runs of blanks (spaces, tabs), as UR's RTDE recorder
   writes them; except when no later line splits at blanks (a one-column table whose header
   holds a space, ``my column``): then each line is one field (reported as ``,``).

:func:`split_fields` splits a line: at runs of blanks for ``" "``, else at the delimiter, with
quoted fields (``"Fx, N",Fy``; single quotes in a line without double ones) kept whole and
unquoted, as Python's :mod:`csv` reads them. Cells keep
the blanks around them (``float`` ignores them; header names are stripped by the readers).
"""

from __future__ import annotations

import csv
from collections.abc import Iterable

__all__ = ["BLANKS", "CANDIDATES", "sniff_delimiter", "split_fields"]

CANDIDATES = (",", ";", "\t")
"""The delimiters :func:`sniff_delimiter` looks for, in the order that breaks ties."""
BLANKS = " "
"""The delimiter value for fields separated by runs of blanks."""


def _quote(line: str) -> str | None:
    """The quote character a line may use (``"``, else ``'``), or None when it has neither."""
    if '"' in line:
        return '"'
    return "'" if "'" in line else None


def _quoted_split(line: str, delimiter: str, quote: str) -> list[str]:
    """The fields of a line with quoted fields, as :mod:`csv` reads them."""
    try:
        return next(csv.reader([line], delimiter=delimiter, quotechar=quote, skipinitialspace=True))
    except (csv.Error, StopIteration):
        return line.split(delimiter)


def _count(line: str, delimiter: str) -> int:
    """How often ``delimiter`` separates fields of ``line`` (not counted inside quotes)."""
    quote = _quote(line)
    if quote is None:
        return line.count(delimiter)
    return len(_quoted_split(line, delimiter, quote)) - 1


def sniff_delimiter(first: str, others: Iterable[str] = ()) -> str:
    r"""The delimiter of a file whose first line is ``first`` (see the module's rule).

    Args:
        first: the first line (a header, or the first row of a file without one).
        others: the lines after it, in order (only as many are read as the rule needs).

    Returns:
        ``","``, ``";"``, ``"\t"``, or :data:`BLANKS` (runs of blanks).
    """
    counts = {d: _count(first, d) for d in CANDIDATES}
    found = sorted((d for d in CANDIDATES if counts[d]), key=lambda d: -counts[d])
    rest = iter(others)
    if len(found) > 1:
        nxt = next(rest, None)
        if nxt is not None:
            for d in found:
                width = len(split_fields(first, d))
                if len(split_fields(nxt, d)) == width:
                    return d
        return found[0]
    if found:
        return found[0]
    if len(first.split()) > 1:
        seen = False
        for line in rest:
            if len(line.split()) > 1:
                return BLANKS
            seen = True
        if seen:
            return ","  # one field per line: no later line has blanks between fields
    return BLANKS


def split_fields(line: str, delimiter: str) -> list[str]:
    """The fields of one line (``delimiter`` as :func:`sniff_delimiter` returns it)."""
    if delimiter == BLANKS:
        return line.split()
    quote = _quote(line)
    if quote is None:
        return line.split(delimiter)
    return _quoted_split(line, delimiter, quote)

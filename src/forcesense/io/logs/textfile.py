"""A robot log's text split into numbered lines and fields: :class:`LogFile`.

The first step of :func:`~forcesense.io.logs.load.load_log`: :func:`read_log_file` reads the
bytes, keeps the line numbers (for messages), splits each line by the delimiter rule of
:mod:`forcesense.io.delimited` (the same as :func:`forcesense.io.table.read_table`'s), and keeps
a line it cannot use (undecodable bytes, NUL characters from a crash, another number of
fields) as None, so that the stream reader can tell a damaged end from a malformed line;
:meth:`LogFile.column` parses one column of every usable row (:func:`parse_floats`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from operator import itemgetter
from pathlib import Path

import numpy as np

from forcesense._validate import FloatArray
from forcesense.io.delimited import BLANKS, sniff_delimiter, split_fields
from forcesense.recording import RecordingError

__all__ = ["LogFile", "parse_floats", "read_log_file"]


@dataclass
class LogFile:
    """A delimited text file split into fields: the header and every later line.

    Attributes:
        path: the file. header: the column names (stripped), or None without a header.
        header_line: the header's line number (0 without one).
        delimiter: the delimiter used (the one given, or found for ``auto``).
        width: the number of fields of a row (the header's, or the first row's).
        rows: ``(line number, fields)`` of every later line; fields None where the line is
            unusable (undecodable bytes, NUL characters, another number of fields).
        truncated_last_line: the last line had no final newline and was dropped.
        parsed, usable: caches of :meth:`column`.
    """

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
            self.parsed[c] = parse_floats(list(map(itemgetter(c), self.usable)))
        return self.parsed[c]


def read_log_file(path: Path, header: bool, delimiter: str) -> LogFile:
    """Split a log file into lines and fields, keeping undecodable or ragged lines as None.

    A UTF-8 byte order mark is dropped, ``#`` lines are comments, blank lines are skipped, and
    a last line without a final newline is dropped (``truncated_last_line``); a line ending in
    the delimiter (a logger that writes one after every value) loses it.

    Args:
        path: the file.
        header: its first line (after comments) names the columns.
        delimiter: ``,``, ``;``, tab, ``" "`` (runs of blanks) or ``auto``
            (:func:`forcesense.io.delimited.sniff_delimiter` on the first lines).

    Raises:
        RecordingError: unreadable file, no readable line, or a header of numbers.
    """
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
    first: str | None = None
    at = 0
    for at, (_, ln) in enumerate(lines):  # noqa: B007 - at is used after the loop
        if ln is not None:
            first = ln
            break
    if first is None:
        raise RecordingError(f"{path} holds no complete, readable lines", field=str(path))
    delim = (
        sniff_delimiter(first, (ln for _, ln in lines[at + 1 :] if ln is not None))
        if delimiter == "auto"
        else delimiter
    )
    trailing = delim != BLANKS and first.rstrip().endswith(delim)
    names: list[str] | None = None
    header_line = 0
    if header:
        header_line, head = next((n, ln) for n, ln in lines if ln is not None)
        lines = [(n, ln) for n, ln in lines if n > header_line]
        names = [
            c.strip()
            for c in split_fields(head.rstrip().removesuffix(delim) if trailing else head, delim)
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
        cells = split_fields(ln, delim)
        if width < 0:
            width = len(cells)
        rows.append((n, cells if len(cells) == width else None))
    return LogFile(path, names, header_line, delim, width, rows, truncated)


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def parse_floats(cells: list[str]) -> tuple[FloatArray, np.ndarray]:
    """(values with NaN where a cell is not a number, mask of the cells that parse)."""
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

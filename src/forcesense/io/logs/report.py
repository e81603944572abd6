"""What reading and aligning a log found: :class:`LogReport`, :class:`StreamReport`, :class:`Gap`.

``AlignedLog.report`` (:mod:`forcesense.io.logs.align`) builds them from the reading reports of
:func:`~forcesense.io.logs.load.load_log` and the gaps and offsets of alignment; the
:class:`LogReport` goes into ``Recording.metadata["log_report"]`` (:meth:`LogReport.to_dict`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

__all__ = ["Gap", "LogReport", "StreamReport"]


@dataclass(frozen=True)
class Gap:
    """An interval of the common time base a stream does not cover.

    Attributes:
        start: last covered time before the gap [s] (common clock).
        end: first covered time after it [s].
        missing: samples missing at the stream's median interval (an estimate).
        reason: ``"missing_samples"`` (the stream's stamps jump), ``"dropped_rows"`` (rows
            dropped for NaN values), ``"before_start"`` or ``"after_end"`` (the time base
            extends beyond the stream).
    """

    start: float
    end: float
    missing: int
    reason: str


@dataclass(frozen=True)
class StreamReport:
    """What reading and aligning found in one stream.

    Attributes:
        name, kind, file: the stream, its signal kind and its file.
        rows: rows read (after dropping). rate: median sample rate [Hz].
        offset: clock offset applied [s]. offset_source: where it came from.
        correlation: Pearson correlation of an estimated offset, or None.
        coverage: fraction of the common time base where the stream is valid [-].
        gaps: the intervals it does not cover.
        duplicate_lines: lines dropped as repeated time stamps (duplicates = "drop").
        repeated_rows: rows whose values repeat the previous row's (kept unless dropped).
        malformed_lines: lines dropped as malformed (max_bad_fraction).
        nan_lines: lines dropped for NaN/Inf values (nan = "drop").
        truncated_at_line: first line of a damaged end that was cut off, or None.
        truncated_last_line: the last line had no final newline and was dropped.
    """

    name: str
    kind: str
    file: str
    rows: int
    rate: float
    offset: float
    offset_source: str
    correlation: float | None
    coverage: float
    gaps: tuple[Gap, ...]
    duplicate_lines: tuple[int, ...]
    repeated_rows: int
    malformed_lines: tuple[int, ...]
    nan_lines: tuple[int, ...]
    truncated_at_line: int | None
    truncated_last_line: bool

    @property
    def problems(self) -> list[str]:
        """One line per defect found (empty when the stream is clean)."""
        out = []
        if self.truncated_at_line is not None:
            out.append(f"damaged from line {self.truncated_at_line} on: the rest was not read")
        if self.truncated_last_line:
            out.append("last line cut off (no final newline): dropped")
        for what, lines in (
            ("malformed", self.malformed_lines),
            ("NaN/Inf", self.nan_lines),
            ("duplicate time stamp", self.duplicate_lines),
        ):
            if lines:
                shown = ", ".join(map(str, lines[:5])) + (", ..." if len(lines) > 5 else "")
                out.append(f"{len(lines)} {what} line(s) dropped (line {shown})")
        inner = [g for g in self.gaps if g.reason in ("missing_samples", "dropped_rows")]
        if inner:
            worst = max(inner, key=lambda g: g.end - g.start)
            out.append(
                f"{len(inner)} gap(s), {sum(g.missing for g in inner)} samples missing; "
                f"longest {worst.end - worst.start:.4g} s from t = {worst.start:.6g} s"
            )
        if self.coverage < 1.0:
            out.append(f"covers {100 * self.coverage:.1f} % of the time base")
        return out


@dataclass(frozen=True)
class LogReport:
    """The report of an aligned log: per stream what reading and aligning found.

    Attributes:
        streams: per stream its :class:`StreamReport`.
        reference: the reference stream, or None for an explicit time base.
        n_samples: length of the common time base. t_start, t_end: its span [s].
    """

    streams: dict[str, StreamReport]
    reference: str | None
    n_samples: int
    t_start: float
    t_end: float

    @property
    def ok(self) -> bool:
        """No stream has a defect."""
        return not any(s.problems for s in self.streams.values())

    def summary(self) -> str:
        """A few lines for people: one per stream, its rate, offset and problems."""
        lines = [
            f"{self.n_samples} samples from {self.t_start:.6g} s to {self.t_end:.6g} s "
            f"(reference: {self.reference or 'given time stamps'})"
        ]
        for s in self.streams.values():
            corr = "" if s.correlation is None else f", correlation {s.correlation:.3f}"
            lines.append(
                f"  {s.name} ({s.kind}, {s.file}): {s.rows} rows at {s.rate:.4g} Hz, offset "
                f"{s.offset:+.6g} s ({s.offset_source}{corr})"
            )
            lines += [f"    - {p}" for p in s.problems]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (for ``Recording.metadata``)."""
        return {
            "reference": self.reference,
            "n_samples": self.n_samples,
            "t_start": self.t_start,
            "t_end": self.t_end,
            "streams": {n: _lists(asdict(s)) for n, s in self.streams.items()},
        }


def _lists(v: Any) -> Any:
    """Tuples to lists, recursively (the form JSON gives back)."""
    if isinstance(v, dict):
        return {k: _lists(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_lists(x) for x in v]
    return v

"""One signal read from a log: :class:`LogStream` (time stamps on its clock, values in SI).

:func:`~forcesense.io.logs.load.load_log` makes them from CSV files, the bag reader
(:mod:`forcesense.io.bags`) from topics; :func:`~forcesense.io.logs.align.align_streams` puts
several on one time base.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from forcesense._validate import FloatArray
from forcesense.io.logs.spec import StreamSpec

__all__ = ["LogStream"]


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

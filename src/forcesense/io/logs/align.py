"""Putting log streams on one time base: :func:`align_streams` and the :class:`AlignedLog`.

See :mod:`forcesense.io.logs.read`. :func:`align_streams` interpolates streams (from one or
several logs, or a bag's topics) onto the reference stream's stamps (or given ones), with
clock offsets given, found by :func:`~forcesense.io.logs.load.load_log` (start-time files), or
estimated by cross-correlation (:mod:`forcesense.io.logs.clock`), and reports gaps (never
interpolated across); :meth:`AlignedLog.to_recording` builds the recording and
:attr:`AlignedLog.report` the :class:`~forcesense.io.logs.report.LogReport`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.io.logs.clock import ClockOffset, estimate_clock_offset, stream_feature
from forcesense.io.logs.report import Gap, LogReport, StreamReport
from forcesense.io.logs.spec import StreamSpec
from forcesense.io.logs.stream import LogStream
from forcesense.recording import Recording, RecordingError, check_timestamps

__all__ = ["AlignedLog", "align_streams"]


def _interp(t_new: FloatArray, t: FloatArray, x: FloatArray, how: str) -> FloatArray:
    """Interpolate columns of x (N, m) from t onto t_new (no extrapolation: edge values)."""
    if how == "linear":
        return np.column_stack([np.interp(t_new, t, x[:, j]) for j in range(x.shape[1])])
    if how == "previous":
        idx = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(t) - 1)
        return x[idx]
    if len(t) == 1:
        return np.repeat(x, len(t_new), axis=0)
    idx = np.clip(np.searchsorted(t, t_new), 1, len(t) - 1)
    idx = np.where(np.abs(t_new - t[idx - 1]) <= np.abs(t[idx] - t_new), idx - 1, idx)
    return x[idx]


@dataclass(frozen=True, eq=False)
class AlignedLog:
    """Streams interpolated onto one time base (read-only arrays).

    Attributes:
        t: (N,) the common time stamps [s] (reference clock).
        values: per stream (N, m) values in SI; NaN where the stream is not valid.
        valid: per stream (N,) whether the stream covers the sample: inside its time span and
            not inside a gap.
        gaps: per stream the intervals (start, end) [s] on the common clock it does not
            cover (:attr:`gap_details` says why).
        offsets: per stream the clock offset applied [s].
        offset_estimates: the :class:`ClockOffset` of each stream whose offset was estimated.
        specs: per stream its :class:`StreamSpec`.
        reference: the reference stream's name, or None for an explicit time base.
        reports: per stream the reading report of :func:`load_log`.
        gap_details: per stream its :class:`Gap` objects.
        rates: per stream its median sample rate [Hz].
    """

    t: FloatArray
    values: dict[str, FloatArray]
    valid: dict[str, np.ndarray]
    gaps: dict[str, tuple[tuple[float, float], ...]]
    offsets: dict[str, float]
    offset_estimates: dict[str, ClockOffset]
    specs: dict[str, StreamSpec]
    reference: str | None
    reports: dict[str, dict[str, Any]]
    gap_details: dict[str, tuple[Gap, ...]] = field(default_factory=dict)
    rates: dict[str, float] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    def all_valid(self, names: Sequence[str] | None = None) -> np.ndarray:
        """(N,) samples where every stream in ``names`` (default all) is valid."""
        ok = np.ones(len(self.t), bool)
        for n in self.values if names is None else names:
            ok &= self.valid[n]
        return ok

    @property
    def report(self) -> LogReport:
        """The structured :class:`LogReport` of reading and aligning."""
        out = {}
        for n, spec in self.specs.items():
            r = self.reports.get(n, {})
            est = self.offset_estimates.get(n)
            out[n] = StreamReport(
                name=n,
                kind=spec.kind,
                file=str(r.get("file", spec.file)),
                rows=int(r.get("rows", 0)),
                rate=float(self.rates.get(n, float("nan"))),
                offset=float(self.offsets[n]),
                offset_source="cross-correlation" if est else str(r.get("offset_source", "")),
                correlation=None if est is None else est.correlation,
                coverage=float(np.mean(self.valid[n])) if len(self.t) else 0.0,
                gaps=self.gap_details.get(n, ()),
                duplicate_lines=tuple(r.get("duplicate_lines", ())),
                repeated_rows=int(r.get("repeated_rows", 0)),
                malformed_lines=tuple(r.get("malformed_lines", ())),
                nan_lines=tuple(r.get("nan_lines", ())),
                truncated_at_line=r.get("truncated_at_line"),
                truncated_last_line=bool(r.get("truncated_last_line", False)),
            )
        return LogReport(out, self.reference, len(self.t), float(self.t[0]), float(self.t[-1]))

    def to_recording(
        self,
        joint_names: Sequence[str],
        *,
        robot: str = "",
        streams: Sequence[str] | None = None,
        metadata: Mapping[str, Any] | None = None,
        dq_from_q: bool = False,
    ) -> Recording:
        """A :class:`Recording` of the samples where every stream used is valid.

        Args:
            joint_names: the joint columns' names.
            robot: the robot's name.
            streams: the streams to put in (default: every stream whose kind is a
                :class:`Recording` field); ``tcp_wrench``, ``tau_ext_ref`` and ``other`` have
                no field and stay in :attr:`values`.
            metadata: extra metadata (the reading reports, offsets and the
                :class:`LogReport` are added).
            dq_from_q: with no dq stream, differentiate q (central differences on the time
                base; samples next to a gap are dropped) instead of raising: for logs
                without velocities (KUKA FRI). Recorded in ``metadata["dq"]``.

        Raises:
            RecordingError: no q (or dq) stream, two streams of one kind, no valid samples.
        """
        unknown = [n for n in streams or () if n not in self.values]
        if unknown:
            raise RecordingError(
                f"no aligned streams {unknown} (have {sorted(self.values)})", field="streams"
            )
        use = [
            n
            for n in (self.values if streams is None else streams)
            if self.specs[n].kind not in ("tcp_wrench", "tau_ext_ref", "other")
        ]
        by_kind: dict[str, str] = {}
        for n in use:
            k = self.specs[n].kind
            if k in by_kind:
                raise RecordingError(
                    f"streams {by_kind[k]!r} and {n!r} are both {k}; pick one with streams=",
                    field="streams",
                )
            by_kind[k] = n
        derive = dq_from_q and "dq" not in by_kind
        for need in ("q", "dq"):
            if need not in by_kind and not (need == "dq" and derive):
                hint = " (or pass dq_from_q=True to differentiate q)" if need == "dq" else ""
                raise RecordingError(
                    f"a recording needs a {need} stream; the log has kinds {sorted(by_kind)}{hint}",
                    field=need,
                )
        ok = self.all_valid(use)
        kw: dict[str, Any] = {k: self.values[n] for k, n in by_kind.items()}
        meta_dq = f"measured (stream {by_kind.get('dq')!r})"
        if derive:
            q = np.where(ok[:, None], kw["q"], np.nan)
            if len(self.t) < 3:
                raise RecordingError("too few samples to differentiate q", field="dq")
            kw["dq"] = np.gradient(q, self.t, axis=0, edge_order=2)
            ok = ok & np.all(np.isfinite(kw["dq"]), axis=1)
            meta_dq = "central difference of q (dq_from_q)"
        if ok.sum() < 2:
            raise RecordingError(
                f"the streams {use} overlap in {int(ok.sum())} samples only", field="t"
            )
        kw = {k: v[ok] for k, v in kw.items()}
        if "wrench" in by_kind:
            kw["ft_frame"] = self.specs[by_kind["wrench"]].frame
        report = self.report
        meta = {
            "logs": {n: self.reports.get(n, {}) for n in use},
            "clock_offsets": {n: self.offsets[n] for n in use},
            "gaps": {n: [list(g) for g in self.gaps[n]] for n in use},
            "samples_dropped": int((~ok).sum()),
            "dq": meta_dq,
            "log_report": report.to_dict(),
            **dict(metadata or {}),
        }
        q, dq = kw.pop("q"), kw.pop("dq")
        return Recording(self.t[ok], tuple(joint_names), q, dq, robot=robot, metadata=meta, **kw)


def _coverage(
    t_new: FloatArray,
    ts: FloatArray,
    dropped: FloatArray,
    gap_factor: float,
    edge_tolerance: float,
) -> tuple[np.ndarray, tuple[Gap, ...]]:
    """Which of t_new a stream sampled at ts covers, and its gaps (common clock)."""
    d = np.diff(ts)
    dt = float(np.median(d)) if len(d) else 0.0
    tol = edge_tolerance * dt
    valid = (t_new >= ts[0] - tol) & (t_new <= ts[-1] + tol)
    gaps: list[Gap] = []

    def missing(span: float) -> int:
        return max(1, round(span / dt) - 1) if dt > 0 else 1

    if len(t_new) and t_new[0] < ts[0] - tol:
        gaps.append(Gap(float(t_new[0]), float(ts[0]), missing(ts[0] - t_new[0]), "before_start"))
    inner = set(np.flatnonzero(d > gap_factor * dt).tolist()) if len(d) > 1 else set()
    holes = np.searchsorted(ts, dropped) - 1
    holes = holes[(holes >= 0) & (holes < len(ts) - 1)]
    for i in sorted(inner | set(holes.tolist())):
        a, b = float(ts[i]), float(ts[i + 1])
        valid &= ~((t_new > a) & (t_new < b))
        n_dropped = int(np.sum(holes == i))
        reason = "dropped_rows" if n_dropped else "missing_samples"
        gaps.append(Gap(a, b, max(missing(b - a), n_dropped), reason))
    if len(t_new) and t_new[-1] > ts[-1] + tol:
        gaps.append(Gap(float(ts[-1]), float(t_new[-1]), missing(t_new[-1] - ts[-1]), "after_end"))
    return valid, tuple(gaps)


def align_streams(
    streams: Mapping[str, LogStream],
    *,
    reference: str | ArrayLike,
    names: Sequence[str] | None = None,
    offsets: Mapping[str, float] | None = None,
    match: Mapping[str, ArrayLike] | None = None,
    correlate: Mapping[str, str] | None = None,
    max_lag: float = 0.25,
    gap_factor: float = 3.0,
    edge_tolerance: float = 0.25,
) -> AlignedLog:
    """Interpolate streams onto one time base, reporting gaps; optionally estimate offsets.

    A stream's clock offset is, in order of precedence: estimated (``match`` or
    ``correlate``, searched around the next one), given in ``offsets``, or the one
    :func:`load_log` found (the mapping's ``clock_offset`` and start-time files).

    Args:
        streams: as :func:`load_log` returns them (several logs' dicts may be merged).
        reference: the name of the stream whose time stamps are the base, or (N,) time
            stamps [s] on the reference clock.
        names: the streams to align (default all).
        offsets: clock offsets [s] that replace a stream's (``t = t_file + offset``).
        match: per stream to estimate, a scalar signal (N,) on the reference time base; the
            stream's offset is refined by cross-correlating it with :func:`stream_feature`
            of the stream within ``±max_lag`` of its current offset
            (:func:`estimate_clock_offset`).
        correlate: per stream to estimate, the name of another stream that records the same
            physical signal on a known clock (an F/T sensor's log against the controller's
            own TCP wrench estimate; a second logger's q against the robot's q): its
            :func:`stream_feature` on the time base is the ``match`` signal.
        max_lag: half-width of the offset search [s].
        gap_factor: consecutive samples further apart than this many median intervals make
            a gap; reference samples inside a gap are invalid, not interpolated across.
            Rows dropped for NaN values always make a gap.
        edge_tolerance: reference samples at most this many of the stream's median
            intervals before its first or after its last sample still count as covered (the
            edge value is held): logs of one clock whose stamps differ by microseconds.

    Returns:
        An :class:`AlignedLog`; its :attr:`~AlignedLog.report` is the :class:`LogReport`.

    Raises:
        InputError: unknown stream names, bad reference times, bad match signals, a stream
            correlated with itself or with a stream that is estimated too.
    """
    sel = list(streams) if names is None else list(names)
    correlate = dict(correlate or {})
    for n in [*sel, *(offsets or {}), *(match or {}), *correlate, *correlate.values()]:
        if n not in streams:
            raise InputError(f"no stream {n!r} (have {sorted(streams)})", field="names")
    for n, partner in correlate.items():
        if partner == n or partner in correlate or n in (match or {}):
            raise InputError(
                f"stream {n!r} cannot be correlated with {partner!r}: the partner must be "
                "another stream whose clock is known (not estimated itself), and a stream "
                "takes match or correlate, not both",
                field="correlate",
            )
    if not (math.isfinite(gap_factor) and gap_factor > 1):
        raise InputError("gap_factor must be greater than 1", field="gap_factor")
    if not (math.isfinite(edge_tolerance) and 0 <= edge_tolerance < 1):
        raise InputError("edge_tolerance must lie in [0, 1)", field="edge_tolerance")
    given = dict(offsets or {})
    if isinstance(reference, str):
        if reference not in streams:
            raise InputError(f"no reference stream {reference!r}", field="reference")
        ref_name: str | None = reference
        ref_stream = streams[reference]
        t_new = ref_stream.t_file + given.get(reference, ref_stream.offset)
    else:
        ref_name = None
        t_new = as_float_array(reference, "reference", ndim=1)
    check_timestamps(t_new, "reference time stamps")
    signals = dict(match or {})
    for n, partner in correlate.items():
        p = streams[partner]
        ts = p.t_file + float(given.get(partner, p.offset))
        signals[n] = _interp(t_new, ts, stream_feature(p)[:, None], "linear")[:, 0]
    out_v: dict[str, FloatArray] = {}
    out_ok: dict[str, np.ndarray] = {}
    out_gaps: dict[str, tuple[Gap, ...]] = {}
    out_off: dict[str, float] = {}
    rates: dict[str, float] = {}
    estimates: dict[str, ClockOffset] = {}
    for n in sel:
        s = streams[n]
        off = float(given.get(n, s.offset))
        if n in signals:
            sig = as_float_array(signals[n], f"match[{n!r}]", shape=(len(t_new),))
            est = estimate_clock_offset(
                t_new, sig, s.t_file, stream_feature(s), initial=off, max_lag=max_lag
            )
            estimates[n] = est
            off = est.offset
        ts = s.t_file + off
        vals = _interp(t_new, ts, s.values, s.spec.interpolation)
        ok, gaps = _coverage(t_new, ts, s.dropped_t + off, gap_factor, edge_tolerance)
        vals = np.where(ok[:, None], vals, np.nan)
        vals.setflags(write=False)
        ok.setflags(write=False)
        out_v[n], out_ok[n], out_gaps[n], out_off[n] = vals, ok, gaps, off
        rates[n] = 1.0 / float(np.median(np.diff(ts))) if len(ts) > 1 else float("nan")
    t_new = t_new.copy()
    t_new.setflags(write=False)
    return AlignedLog(
        t_new,
        out_v,
        out_ok,
        {n: tuple((g.start, g.end) for g in gs) for n, gs in out_gaps.items()},
        out_off,
        estimates,
        {n: streams[n].spec for n in sel},
        ref_name,
        {n: dict(streams[n].report) for n in sel},
        out_gaps,
        rates,
    )

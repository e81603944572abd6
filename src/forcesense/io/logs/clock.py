"""Clock offsets between log streams, found by cross-correlation: :func:`estimate_clock_offset`.

Streams written by different programs run on different clocks. :func:`estimate_clock_offset`
finds the offset [s] that best lines up a stream's signal with a reference signal (Pearson
correlation over a grid of offsets, refined by a parabola), and :func:`stream_feature` is the
scalar a stream is correlated by. :func:`~forcesense.io.logs.align.align_streams` uses both for
its ``match`` and ``correlate`` arguments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError
from forcesense.io.logs.spec import WRENCH_KINDS
from forcesense.io.logs.stream import LogStream
from forcesense.recording import check_timestamps

__all__ = ["ClockOffset", "estimate_clock_offset", "stream_feature"]


@dataclass(frozen=True, eq=False)
class ClockOffset:
    """A clock offset found by cross-correlation.

    Attributes:
        offset: the offset [s] to add to the stream's time stamps (file clock) so that its
            signal best matches the reference signal.
        correlation: Pearson correlation at that offset [-].
        initial: the offset the search started from [s] (e.g. from start-time files).
        lags: (L,) offsets searched [s]. correlations: (L,) the correlation at each.
        n_samples: reference samples that overlapped at the best offset.
    """

    offset: float
    correlation: float
    initial: float
    lags: FloatArray
    correlations: FloatArray
    n_samples: int

    @property
    def refinement(self) -> float:
        """The change from the initial offset, ``offset − initial`` [s]."""
        return self.offset - self.initial


def estimate_clock_offset(
    t_ref: ArrayLike,
    x_ref: ArrayLike,
    t: ArrayLike,
    x: ArrayLike,
    *,
    initial: float = 0.0,
    max_lag: float = 0.25,
    step: float | None = None,
    min_overlap: float = 0.5,
) -> ClockOffset:
    """Find the offset d [s] with ``x(t_ref − d) ≈ x_ref(t_ref)`` by cross-correlation.

    The stream (t, x) is linearly interpolated at ``t_ref − d`` for d on a grid from
    ``initial − max_lag`` to ``initial + max_lag`` (spacing ``step``, default a tenth of the
    finer median sample interval), the Pearson correlation with ``x_ref`` is computed over
    the overlapping samples, and the best grid point is refined by a parabola through it and
    its neighbours. Adding d to the stream's stamps puts it on the reference clock. A delay
    of the signal itself (a filter, a control loop) is indistinguishable from a clock offset:
    correlate signals with the same dynamics (e.g. a raw measurement against a zero-phase
    estimate).

    Args:
        t_ref: (N,) reference time stamps [s].
        x_ref: (N,) a scalar signal at ``t_ref``.
        t: (M,) the stream's time stamps [s] (its file clock; with an offset already applied,
            search around ``initial = 0``).
        x: (M,) the stream's scalar signal.
        initial: centre of the search [s].
        max_lag: half-width of the search [s].
        step: grid spacing [s].
        min_overlap: smallest fraction of reference samples that must overlap [-].

    Raises:
        ShapeError: mismatched lengths. NonFiniteError: NaN/Inf.
        InputError: a signal that does not vary, or no overlap in the search window.
    """
    tr = as_float_array(t_ref, "t_ref", ndim=1)
    xr = as_float_array(x_ref, "x_ref", shape=(len(tr),))
    ts = as_float_array(t, "t", ndim=1)
    xs = as_float_array(x, "x", shape=(len(ts),))
    check_timestamps(tr, "t_ref")
    check_timestamps(ts, "t")
    if not (math.isfinite(max_lag) and max_lag > 0):
        raise InputError("max_lag must be positive [s]", field="max_lag")
    if np.ptp(xr) == 0 or np.ptp(xs) == 0:
        raise InputError(
            "a signal to correlate is constant: choose an interval where the signal changes "
            "(a contact, a motion)",
            field="x",
        )
    if step is None:
        step = 0.1 * min(float(np.median(np.diff(tr))), float(np.median(np.diff(ts))))
    lags = initial + np.arange(-max_lag, max_lag + 0.5 * step, step)
    corr = np.full(len(lags), np.nan)
    counts = np.zeros(len(lags), int)
    for k, d in enumerate(lags):
        tq = tr - d
        inside = (tq >= ts[0]) & (tq <= ts[-1])
        counts[k] = int(inside.sum())
        if counts[k] < max(3, min_overlap * len(tr)):
            continue
        a, b = xr[inside], np.interp(tq[inside], ts, xs)
        sa, sb = a.std(), b.std()
        if sa > 0 and sb > 0:
            corr[k] = float(np.mean((a - a.mean()) * (b - b.mean())) / (sa * sb))
    if not np.any(np.isfinite(corr)):
        raise InputError(
            f"the signals do not overlap enough within ±{max_lag:g} s of {initial:g} s; widen "
            "max_lag or check the clocks",
            field="t",
        )
    k = int(np.nanargmax(corr))
    best = float(lags[k])
    if 0 < k < len(lags) - 1 and np.isfinite(corr[k - 1]) and np.isfinite(corr[k + 1]):
        den = corr[k - 1] - 2 * corr[k] + corr[k + 1]
        if den < 0:
            best += float(0.5 * (corr[k - 1] - corr[k + 1]) / den * step)
    for a in (lags, corr):
        a.setflags(write=False)
    return ClockOffset(best, float(corr[k]), float(initial), lags, corr, int(counts[k]))


def stream_feature(stream: LogStream) -> FloatArray:
    """(N,) the scalar a stream is cross-correlated by: the norm of its change from its median.

    For wrench kinds only the force columns count (forces and torques have different units).
    """
    v = stream.values[:, :3] if stream.kind in WRENCH_KINDS else stream.values
    return np.asarray(np.linalg.norm(v - np.median(v, axis=0), axis=1))

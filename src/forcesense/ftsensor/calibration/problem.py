"""The least-squares problem behind a calibration, built and checked before it is solved.

Given m loads with gauge signals u_i (n per load) and known applied wrenches W_i, the calibration
fits the forward model u = Bᵀ·x(W, T) (see :mod:`.features`) by weighted, optionally
ridge-regularized least squares, one column of B per gauge; its inverse is the seed's
W = K·u. :func:`build_calibration_problem` validates the data and refuses load sets that cannot
determine the calibration, naming what is missing; the returned :class:`CalibrationProblem` can
be inspected (regressors, conditioning) before it is solved.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, same_length
from forcesense.errors import InputError, ObservabilityError, ShapeError
from forcesense.ftsensor.calibration.features import FeatureMap, check_model
from forcesense.ftsensor.describe import describe_combination

__all__ = [
    "AXES_3",
    "AXES_6",
    "CalibrationProblem",
    "build_calibration_problem",
    "check_load_observability",
    "check_temperature_excitation",
]

AXES_6 = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
AXES_3 = ("Fx", "Fy", "Fz")
_REL_RANK_TOL = 1e-8


@dataclass(frozen=True)
class CalibrationProblem:
    """A validated calibration least-squares problem.

    Attributes:
        design: (m, p) regressors x(W, T) per load, unweighted.
        targets: (m, n) gauge signals u [signal units].
        wrenches: (m, a) reference wrenches W [N, N·m].
        weights: (m,) relative weights (inverse variance, mean 1).
        feature_map: the fitted feature map that produced ``design``.
        ridge: ridge penalty on the quadratic terms, relative to the standardized design.
        axis_names: names of the a wrench axes.
        gauge_names: names of the n gauge signals.
        groups: (m,) group label of each load (session, orientation) for cross-validation.
        temperature: (m,) temperatures, or None.
        signals: (m, n) the gauge signals (same array as ``targets``).
    """

    design: FloatArray
    targets: FloatArray
    wrenches: FloatArray
    weights: FloatArray
    feature_map: FeatureMap
    ridge: float
    axis_names: tuple[str, ...]
    gauge_names: tuple[str, ...]
    groups: FloatArray | None
    temperature: FloatArray | None
    signals: FloatArray

    @property
    def n_loads(self) -> int:
        """Number of loads m."""
        return int(self.design.shape[0])

    @property
    def n_coefficients(self) -> int:
        """Number of coefficients p per gauge signal."""
        return int(self.design.shape[1])

    def column_scale(self) -> FloatArray:
        """(p,) scale that standardizes each design column (1 for the constant)."""
        s = self.design.std(axis=0)
        s[0] = 1.0
        return np.where(s > 0, s, 1.0)

    def condition_number(self) -> float:
        """Condition number of the centred, per-axis standardized loads (1 is ideal)."""
        w = self.wrenches - self.wrenches.mean(axis=0)
        w = w / np.where(w.std(axis=0) > 0, w.std(axis=0), 1.0)
        s = np.linalg.svd(w * np.sqrt(self.weights)[:, None], compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def check_load_observability(targets: FloatArray, axis_names: Sequence[str]) -> None:
    """Raise :class:`ObservabilityError` when the loads do not excite every wrench axis.

    Each axis must vary over the load set, and no combination of axes may stay constant
    (the centred, per-axis standardized load matrix must have full column rank).
    """
    centred = targets - targets.mean(axis=0)
    std = centred.std(axis=0)
    flat = [name for name, s in zip(axis_names, std, strict=True) if s <= 1e-12 * (1 + std.max())]
    if flat:
        raise ObservabilityError(
            f"the load set never varies {', '.join(flat)}: the calibration of "
            f"{'that axis' if len(flat) == 1 else 'those axes'} is unobservable; add loads that "
            f"apply {', '.join(flat)} (positive and negative)",
            unobservable=flat,
        )
    _, s, vt = np.linalg.svd(centred / std, full_matrices=False)
    if s[-1] < _REL_RANK_TOL * s[0] * np.sqrt(len(targets)):
        direction = describe_combination(vt[-1], axis_names)
        raise ObservabilityError(
            "the loads only excite a combination of axes, never them separately: the direction "
            f"[{direction}] is unobservable; add loads that vary those axes independently",
            unobservable=[axis_names[int(i)] for i in np.flatnonzero(np.abs(vt[-1]) > 0.2)],
        )


def check_temperature_excitation(temp: FloatArray | None, term: str) -> None:
    """Raise :class:`ObservabilityError` when a temperature term meets a constant temperature."""
    if term != "none" and temp is not None and np.ptp(temp) <= 0:
        raise ObservabilityError(
            f"temperature_term={term!r} needs loads at several temperatures, but every load has "
            f"T = {temp[0]}; record loads across the operating temperature range or drop the term",
            unobservable=["temperature"],
        )


def build_calibration_problem(
    signals: ArrayLike,
    wrenches: ArrayLike,
    *,
    model: str = "linear",
    temperature: ArrayLike | None = None,
    temperature_term: str = "none",
    weights: ArrayLike | None = None,
    ridge: float = 1e-4,
    groups: ArrayLike | None = None,
    axis_names: Sequence[str] | None = None,
    gauge_names: Sequence[str] | None = None,
) -> CalibrationProblem:
    """Validate calibration data and build the least-squares problem.

    Args:
        signals: (m, n) gauge signals u per load [any consistent unit: strain, V, counts].
        wrenches: (m, 6) or (m, 3) known applied wrenches W [N, N·m], in the sensor frame
            about its origin, the wrench the load applies to the sensor.
        model: ``"linear"`` or ``"quadratic"`` (see :mod:`.features`).
        temperature: (m,) temperature of each load [K or °C], needed by a temperature term.
        temperature_term: ``"none"``, ``"offset"`` or ``"offset+span"``.
        weights: (m,) positive relative weights (inverse variance of each load's error).
        ridge: ridge penalty on the quadratic terms, relative to the standardized design [-].
        groups: (m,) labels of the load session or orientation each load belongs to.
        axis_names: names of the wrench axes (default Fx..Mz or Fx..Fz).
        gauge_names: names of the gauge signals (default s0, s1, ...).

    Raises:
        ShapeError, NonFiniteError: malformed arrays or mismatched row counts.
        InputError: too few loads, bad weights, unknown model.
        ObservabilityError: an axis the loads never excite, or a constant temperature with a
            temperature term.
    """
    check_model(model, temperature_term)
    u = as_float_array(signals, "signals", ndim=2)
    w = as_float_array(wrenches, "wrenches", ndim=2)
    same_length(u, "signals", w, "wrenches")
    if w.shape[1] not in (3, 6):
        raise ShapeError(
            f"wrenches must have 6 columns (Fx Fy Fz Mx My Mz) or 3 (Fx Fy Fz), got {w.shape[1]}",
            field="wrenches",
        )
    axes = tuple(axis_names) if axis_names is not None else (AXES_6 if w.shape[1] == 6 else AXES_3)
    gauges = (
        tuple(gauge_names) if gauge_names is not None else tuple(f"s{i}" for i in range(u.shape[1]))
    )
    if len(axes) != w.shape[1] or len(gauges) != u.shape[1]:
        raise ShapeError("axis_names/gauge_names do not match the data's columns", field="names")
    if u.shape[1] < w.shape[1]:
        raise ObservabilityError(
            f"{u.shape[1]} gauge signals cannot resolve {w.shape[1]} wrench axes; a sensor needs "
            "at least as many independent gauges as axes",
            unobservable=axes,
        )
    temp = None
    if temperature is not None:
        temp = as_float_array(temperature, "temperature", shape=(len(u),))
    elif temperature_term != "none":
        raise InputError(
            f"temperature_term={temperature_term!r} needs the temperature of each load",
            field="temperature",
        )
    if weights is None:
        wt = np.ones(len(u))
    else:
        wt = as_float_array(weights, "weights", shape=(len(u),))
        if np.any(wt <= 0):
            raise InputError("weights must all be positive", field="weights")
        wt = wt / wt.mean()
    if not np.isfinite(ridge) or ridge < 0:
        raise InputError(f"ridge must be finite and non-negative, got {ridge}", field="ridge")
    grp = None
    if groups is not None:
        grp = np.asarray(groups)
        if grp.shape != (len(u),):
            raise ShapeError(f"groups must have shape ({len(u)},), got {grp.shape}", field="groups")
    fmap = FeatureMap.fit(w, model, temperature_term, temp)
    p = fmap.n_features
    if len(u) < p + 2:
        raise InputError(
            f"too few loads: the {model} model has {p} coefficients per gauge and needs at least "
            f"{p + 2} loads to fit them with an error estimate, got {len(u)}; apply more loads",
            field="wrenches",
        )
    check_load_observability(w, axes)
    check_temperature_excitation(temp, temperature_term)
    design = fmap(w, temp)
    return CalibrationProblem(design, u, w, wt, fmap, float(ridge), axes, gauges, grp, temp, u)

"""Stroke recognition: a $1-style template matcher with lines, letters and digits built in.

See :mod:`.touch`; distances are in unit-box units.

**Hooks.** A stroke reconstructed from joint torques often carries a hook at either end: the
finger's force ramps up and down there, so the first and last samples are the noisiest, and a
smoother bends the path's ends towards them. :meth:`StrokeClassifier.classify` therefore
also matches the stroke with up to ``max_trim`` of its length cut from each end (steps of
``trim_step``), each cut fraction adding ``trim_penalty`` × fraction to the distance, and
keeps the best: a clean stroke still matches uncut (a cut costs), a hooked one matches its
body. ``max_trim=0`` is the plain $1 matcher.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array, positive
from forcesense.errors import InputError
from forcesense.sensorless.touch.paths import resample_by_length
from forcesense.sensorless.touch.strokes import SurfaceStroke

__all__ = ["BUILTIN_TEMPLATES", "StrokeClassifier", "StrokeMatch"]


# --------------------------------------------------------------------------- recognition


def _arc(cx: float, cy: float, r: float, a0: float, a1: float, n: int = 16) -> list[list[float]]:
    a = np.radians(np.linspace(a0, a1, n))
    return np.stack([cx + r * np.cos(a), cy + r * np.sin(a)], axis=1).tolist()


#: Built-in templates: label → polyline (u right, v up), drawn in the usual direction.
_TEMPLATE_POINTS: dict[str, list[list[float]]] = {
    "right": [[0.0, 0.0], [1.0, 0.0]],
    "left": [[1, 0], [0, 0]],
    "up": [[0, 0], [0, 1]],
    "down": [[0, 1], [0, 0]],
    "O": _arc(0, 0, 1, 90, 450, 33),
    "C": _arc(0, 0, 1, 45, 315, 25),
    "L": [[0, 1], [0, 0], [0.6, 0]],
    "V": [[0, 1], [0.4, 0], [0.8, 1]],
    "Z": [[0, 1], [0.8, 1], [0, 0], [0.8, 0]],
    "N": [[0, 0], [0, 1], [0.8, 0], [0.8, 1]],
    "M": [[0, 0], [0, 1], [0.4, 0.5], [0.8, 1], [0.8, 0]],
    "W": [[0, 1], [0.25, 0], [0.5, 0.7], [0.75, 0], [1, 1]],
    "S": _arc(0, 0.75, 0.25, 30, 270, 14) + _arc(0, 0.25, 0.25, 90, -150, 14),
    "3": _arc(0, 0.75, 0.25, 150, -90, 14) + _arc(0, 0.25, 0.25, 90, -150, 14),
}
BUILTIN_TEMPLATES: Mapping[str, tuple[tuple[float, float], ...]] = MappingProxyType(
    {k: tuple((float(x), float(y)) for x, y in v) for k, v in _TEMPLATE_POINTS.items()}
)


@dataclass(frozen=True)
class StrokeMatch:
    """The classifier's answer.

    Attributes:
        label: the best template's label, or None when rejected.
        distance: mean point distance to the best template (unit-box units).
        score: 1 − distance/(½·√2), as in $1 (1: identical).
        best: the best template's label even when rejected.
        ranking: (label, distance) of every label, best first.
    """

    label: str | None
    distance: float
    score: float
    best: str
    ranking: tuple[tuple[str, float], ...] = field(repr=False)


_PHI = 0.5 * (math.sqrt(5.0) - 1.0)


class StrokeClassifier:
    """Template matching of 2-D strokes, $1-style (see the module doc).

    Args:
        templates: label → polyline (K, 2); default: :data:`BUILTIN_TEMPLATES`. Give ``{}``
            and use :meth:`add_template` for user templates only.
        n_points: resampling size N.
        rotation_invariant: rotate to the indicative angle and search ±45°.
        max_distance: rejection threshold on the mean distance (unit-box units; 0.3: the
            default rejects a circle against lines, and accepts 90 % of the strokes drawn on
            the Panda's link 5 in ``benchmarks/bench_touch.py``, 8 % of them misread).
        one_d_ratio: short/long side under which a stroke is scaled uniformly.
        max_trim: largest fraction of the stroke's length cut from each end against hooks,
            in [0, 0.4] (module docstring; 0: none).
        trim_step: step of the cut fractions tried, in (0, max_trim].
        trim_penalty: distance added per fraction cut (unit-box units).
    """

    def __init__(
        self,
        templates: Mapping[str, ArrayLike] | None = None,
        *,
        n_points: int = 64,
        rotation_invariant: bool = False,
        max_distance: float = 0.3,
        one_d_ratio: float = 0.3,
        max_trim: float = 0.2,
        trim_step: float = 0.05,
        trim_penalty: float = 0.3,
    ) -> None:
        if not isinstance(n_points, int) or n_points < 8:
            raise InputError(f"n_points must be an integer ≥ 8, got {n_points!r}", field="n_points")
        self.n_points = n_points
        self.rotation_invariant = bool(rotation_invariant)
        self.max_distance = positive(max_distance, "max_distance")
        self.one_d_ratio = positive(one_d_ratio, "one_d_ratio")
        self.max_trim = positive(max_trim, "max_trim", allow_zero=True)
        if self.max_trim > 0.4:
            raise InputError(f"max_trim must be in [0, 0.4], got {max_trim!r}", field="max_trim")
        self.trim_step = positive(trim_step, "trim_step")
        if self.max_trim and self.trim_step > self.max_trim:
            raise InputError(f"trim_step ({trim_step!r}) must not exceed max_trim ({max_trim!r})",
                             field="trim_step")  # fmt: skip
        self.trim_penalty = positive(trim_penalty, "trim_penalty", allow_zero=True)
        self._templates: list[tuple[str, FloatArray]] = []
        src = BUILTIN_TEMPLATES if templates is None else templates
        for k, v in src.items():
            self.add_template(k, v)

    @property
    def labels(self) -> tuple[str, ...]:
        """The labels known, in the order added."""
        return tuple(dict.fromkeys(k for k, _ in self._templates))

    def add_template(self, label: str, polyline: ArrayLike) -> None:
        """Add a template (several per label are allowed).

        Args:
            label: its label.
            polyline: (K, 2) points in drawing order, K ≥ 2, any scale and position.

        Raises:
            InputError: an empty label, a bad polyline (shape, NaN, no extent).
        """
        if not isinstance(label, str) or not label:
            raise InputError(f"label must be a non-empty string, got {label!r}", field="label")
        self._templates.append((label, self._normalize(polyline, "polyline")))

    def _normalize(self, pts: ArrayLike, name: str) -> FloatArray:
        P = as_float_array(pts, name, ndim=2)
        if P.shape[1] != 2 or len(P) < 2:
            raise InputError(f"{name} must have shape (K ≥ 2, 2), got {P.shape}", field=name)
        ext = np.ptp(P, axis=0)
        if float(ext.max()) <= 1e-12:
            raise InputError(f"{name} has no extent (all points equal)", field=name)
        Q = resample_by_length(P, None, self.n_points)
        if self.rotation_invariant:
            c = Q.mean(axis=0)
            a = -math.atan2(Q[0, 1] - c[1], Q[0, 0] - c[0])
            Q = (Q - c) @ _rot(a).T
            ext = np.ptp(Q, axis=0)
        lo, hi = float(ext.min()), float(ext.max())
        scale = np.array([hi, hi]) if lo < self.one_d_ratio * hi else ext
        Q = (Q - Q.min(axis=0)) / scale
        return Q - Q.mean(axis=0)

    def _distance(self, Q: FloatArray, T: FloatArray) -> float:
        if not self.rotation_invariant:
            return float(np.linalg.norm(Q - T, axis=1).mean())

        def d(a: float) -> float:
            return float(np.linalg.norm(Q @ _rot(a).T - T, axis=1).mean())

        lo, hi = -math.pi / 4, math.pi / 4
        x1, x2 = _PHI * lo + (1 - _PHI) * hi, (1 - _PHI) * lo + _PHI * hi
        f1, f2 = d(x1), d(x2)
        while hi - lo > math.radians(2.0):
            if f1 < f2:
                hi, x2, f2 = x2, x1, f1
                x1 = _PHI * lo + (1 - _PHI) * hi
                f1 = d(x1)
            else:
                lo, x1, f1 = x1, x2, f2
                x2 = (1 - _PHI) * lo + _PHI * hi
                f2 = d(x2)
        return min(f1, f2)

    def classify(self, stroke: SurfaceStroke | ArrayLike) -> StrokeMatch:
        """Classify a stroke (a :class:`SurfaceStroke` or (K, 2) points in drawing order).

        Raises:
            InputError: no templates; a bad or extent-less stroke.
        """
        if not self._templates:
            raise InputError("the classifier has no templates; add some", field="templates")
        uv = stroke.uv if isinstance(stroke, SurfaceStroke) else stroke
        self._normalize(uv, "stroke")  # validates
        best: dict[str, float] = {}
        for cut, piece in self._pieces(as_float_array(uv, "stroke", ndim=2)):
            try:
                Q = self._normalize(piece, "stroke")
            except InputError:  # a cut without extent
                continue
            extra = self.trim_penalty * cut
            for k, T in self._templates:
                best[k] = min(best.get(k, math.inf), self._distance(Q, T) + extra)
        ranking = tuple(sorted(best.items(), key=lambda kv: kv[1]))
        lab, dist = ranking[0]
        score = 1.0 - dist / (0.5 * math.sqrt(2.0))
        return StrokeMatch(lab if dist <= self.max_distance else None, dist, score, lab, ranking)

    def _pieces(self, uv: FloatArray) -> list[tuple[float, FloatArray]]:
        """(fraction cut, sub-polyline) for every pair of end cuts up to ``max_trim``."""
        if self.max_trim <= 0:
            return [(0.0, uv)]
        n = 8 * self.n_points
        P = resample_by_length(uv, None, n)
        cuts = np.arange(0.0, self.max_trim + 1e-9, self.trim_step)
        out = []
        for a in cuts:
            for b in cuts:
                i0, i1 = round(a * (n - 1)), round((1.0 - b) * (n - 1))
                if i1 - i0 >= 2:
                    out.append((float(a + b), P[i0 : i1 + 1]))
        return out


def _rot(a: float) -> FloatArray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s], [s, c]])

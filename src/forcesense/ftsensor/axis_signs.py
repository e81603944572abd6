"""Checking the signs of a sensor's axes against a reference wrench stream.

A sensor mounted with an axis reversed, a driver that reports the opposite sign convention (the
sensor's wrench on the environment instead of the environment's on the sensor) or a left-handed
frame shows up as a negative correlation between an axis and its nominal counterpart, or as a
best orthogonal fit with determinant −1 that no proper rotation explains. See
:func:`check_axis_signs` for what the data can and cannot tell apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, readonly
from forcesense.errors import InputError
from forcesense.ftsensor.wrench_pairs import (
    AXIS_NAMES,
    check_wrench_pairs,
    nominal_rotation,
    procrustes,
    rotation_angle,
)

__all__ = ["SignReport", "check_axis_signs"]

# ------------------------------------------------------------------------------- sign check


@dataclass(frozen=True, eq=False)
class SignReport:
    """Which sensor axes look reversed against a reference, and whether the frame is mirrored.

    Attributes:
        axis_names: the axes compared (``Fx .. Mz``, or ``Fx Fy Fz`` for forces only).
        correlation: (k,) Pearson correlation of each sensor axis with the reference component
            along the nominally corresponding axis [-]; NaN where either side does not vary.
        flipped_axes: axes whose correlation is below ``-threshold``.
        is_reflection: the best orthogonal fit of the forces has det −1 (significantly): a
            mirrored frame, or an odd number of reversed force axes, which no rotation explains.
        reflection_testable: the forces vary in three independent directions, so a reflection
            can be told from a rotation at all.
        reflected_axes: when ``is_reflection``, the force axes whose negation leaves the
            rotation closest to ``nominal_R`` (``("Fx", "Fy", "Fz")``: the whole force).
        torque_is_reflection: the same test on the torques (None for forces only or when they
            do not vary in 3-D). With mirrored forces, mirrored torques mean reversed channels
            or the opposite sign convention; torques that fit a rotation, a left-handed frame.
        message: a human-readable summary with the suggested fix.
    """

    axis_names: tuple[str, ...]
    correlation: FloatArray
    flipped_axes: tuple[str, ...]
    is_reflection: bool
    reflection_testable: bool
    reflected_axes: tuple[str, ...]
    torque_is_reflection: bool | None
    message: str

    @property
    def ok(self) -> bool:
        """No axis looks reversed and nothing is mirrored."""
        return not (self.flipped_axes or self.is_reflection or self.torque_is_reflection)


def _correlations(a: FloatArray, b: FloatArray) -> FloatArray:
    ac, bc = a - a.mean(axis=0), b - b.mean(axis=0)
    sa, sb = np.linalg.norm(ac, axis=0), np.linalg.norm(bc, axis=0)
    tiny = 1e-9 * np.sqrt(len(a))
    ok = (sa > tiny * (1 + np.abs(a).max(axis=0))) & (sb > tiny * (1 + np.abs(b).max(axis=0)))
    out = np.full(a.shape[1], np.nan)
    out[ok] = (ac[:, ok] * bc[:, ok]).sum(axis=0) / (sa[ok] * sb[ok])
    return out


def _reflection(a: FloatArray, b: FloatArray) -> tuple[bool, bool, FloatArray]:
    """Return (testable, is_reflection, Q) from the unconstrained fit of centred vectors."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    Q, s = procrustes(a, b, proper=False)
    var = max(float((a**2).sum() + (b**2).sum() - 2 * s.sum()), 0.0) / max(3 * len(a) - 9, 1)
    testable = bool(s[0] > 0 and 4 * s[2] > max(16 * var, 1e-9 * s[0]))  # 4·s₃ = ΔSSR
    return testable, testable and bool(np.linalg.det(Q) < 0), Q


def _sign_report(ws: FloatArray, wr: FloatArray, R0: FloatArray, threshold: float) -> SignReport:
    k = ws.shape[1]
    names = AXIS_NAMES[:k]
    corr = _correlations(ws, np.hstack([wr[:, j : j + 3] @ R0 for j in range(0, k, 3)]))
    flipped = tuple(n for n, c in zip(names, corr, strict=True) if c < -threshold)
    testable, reflection, Q = _reflection(ws[:, :3], wr[:, :3])
    t_testable, t_reflection, _ = _reflection(ws[:, 3:], wr[:, 3:]) if k == 6 else (False,) * 3
    reflected: tuple[str, ...] = ()
    parts = []
    if reflection:  # Q·D is proper for every reflection D: only nominal_R picks one
        cands: dict[tuple[str, ...], FloatArray] = {names[:3]: -np.eye(3)}
        for i in range(3):
            cands[(names[i],)] = np.diag(np.where(np.arange(3) == i, -1.0, 1.0))
        angles = {c: rotation_angle(R0.T @ Q @ D) for c, D in cands.items()}
        reflected = min(angles, key=lambda c: angles[c])
        parts.append(
            "the best orthogonal fit of the forces is a reflection (det −1), which no rotation "
            f"explains: negate {'Fx, Fy and Fz' if len(reflected) == 3 else reflected[0]} in "
            f"wrench_in_sensor, which leaves a rotation {np.degrees(angles[reflected]):.1f}° "
            "from nominal_R (which axis is only defined relative to nominal_R: one reversed "
            "axis plus a rotation fits the same)"
        )
        if t_testable:
            parts.append(
                "the torques are mirrored too: reversed channels or the opposite sign convention"
                if t_reflection
                else "the torques fit a rotation: a mirrored (left-handed) frame, where forces "
                "flip like vectors and torques like pseudo-vectors"
            )
    elif t_reflection:
        parts.append("the torques (not the forces) fit a reflection: a reversed torque channel")
    if flipped:
        listing = ", ".join(
            f"{n} ({c:+.2f})" for n, c in zip(names, corr, strict=True) if c < -threshold
        )
        parts.append(f"reversed relative to nominal_R (correlation): {listing}")
        if len(flipped) == k == 6:
            parts.append(
                "the whole wrench has the opposite sign: the source probably reports the wrench "
                "applied to the environment, forcesense the wrench applied to the sensor; "
                "negate it"
            )
        forces = [n for n in flipped if n.startswith("F")]
        if len(forces) == 2 and not reflection:
            axis = next(n for n in names[:3] if n not in forces)[1]
            parts.append(
                f"two reversed force axes are a rotation by 180° about {axis}: a mounting turned "
                "that way looks the same, and estimate_alignment absorbs it"
            )
    if not testable:
        parts.append(
            "the forces do not vary in three independent directions, so a mirrored axis cannot "
            "be told from a rotation; vary the load direction in 3-D to test it"
        )
    quiet = [n for n, c in zip(names, corr, strict=True) if np.isnan(c)]
    if quiet:
        parts.append(f"not excited, so not checked: {', '.join(quiet)}")
    if not (flipped or reflection or t_reflection):
        parts.insert(0, "no axis looks reversed relative to nominal_R")
    t_flag = t_reflection if t_testable else None
    corr_ro = readonly(corr, copy=True)
    message = "; ".join(parts)
    return SignReport(names, corr_ro, flipped, reflection, testable, reflected, t_flag, message)


def check_axis_signs(
    wrench_in_sensor: ArrayLike,
    wrench_in_ref: ArrayLike,
    *,
    nominal_R: ArrayLike | None = None,
    threshold: float = 0.5,
) -> SignReport:
    """Compare each sensor axis with the nominally corresponding reference axis.

    Args:
        wrench_in_sensor: (N, 6) or (N, 3) sensor readings [N, N·m].
        wrench_in_ref: (N, 6) or (N, 3) the same loads in the reference frame [N, N·m], torques
            about the sensor origin (move them there with ``shift_wrench`` when the origins
            differ, or the torque correlations mix in p × f).
        nominal_R: (3, 3) the ``R_ref_sensor`` the mounting should have; identity by default.
        threshold: an axis is reported reversed when its correlation is below ``-threshold``.

    Returns:
        A :class:`SignReport`. Correlations are centred, so a constant bias does not matter.
    """
    ws, wr, _ = check_wrench_pairs(wrench_in_sensor, wrench_in_ref)
    R0 = nominal_rotation(nominal_R)
    if not 0.0 < threshold < 1.0:
        raise InputError(f"threshold must lie in (0, 1), got {threshold}", field="threshold")
    return _sign_report(ws, wr, R0, threshold)


# ------------------------------------------------------------------------------- estimation

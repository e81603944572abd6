"""Choosing sensor orientations that identify a payload well.

:func:`suggest_poses` picks N orientations from random candidates by greedy D-optimal design:
each step adds the candidate that most increases log det of the information matrix of the
static payload model (mass, centre of mass, bias; see :mod:`.payload_fit`). A ``feasible``
predicate restricts candidates to what the robot can reach (joint limits, cables, workspace),
and ``max_tilt`` to orientations whose tool axis stays within an angle of pointing down.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from forcesense._validate import FloatArray
from forcesense.errors import InputError
from forcesense.ftsensor.payload import GRAVITY_IN_WORLD, gravity_in_sensor, payload_regressor

__all__ = ["PoseSuggestion", "suggest_poses"]


@dataclass(frozen=True)
class PoseSuggestion:
    """Suggested orientations of the sensor in the world frame.

    Attributes:
        R_world_sensor: (N, 3, 3) rotations.
        quaternions: (N, 4) the same as [x, y, z, w].
        condition_number: of the column-scaled static identification regressor.
    """

    R_world_sensor: FloatArray
    quaternions: FloatArray
    condition_number: float


def _information_rows(R: FloatArray, length_scale: float) -> FloatArray:
    Y = payload_regressor(gravity_in_sensor(R, GRAVITY_IN_WORLD))[:, :, :4]
    A = np.concatenate([Y, np.broadcast_to(np.eye(6), (len(R), 6, 6))], axis=2)
    # Scale so that mass [kg], first moment [kg·m] and bias are comparable for a tool of
    # about 1 kg at length_scale [m].
    scale = np.r_[9.81, [9.81 * length_scale] * 3, [1.0] * 3, [length_scale] * 3]
    A = A * scale
    A[:, 3:, :] /= length_scale  # torques in N·length_scale units
    return A


def suggest_poses(
    n: int,
    rng: np.random.Generator,
    *,
    max_tilt: float = np.pi,
    feasible: Callable[[FloatArray], bool] | None = None,
    n_candidates: int = 3000,
    length_scale: float = 0.1,
) -> PoseSuggestion:
    """Suggest ``n`` well-conditioned orientations for payload identification.

    Args:
        n: number of orientations (at least 4; 12–30 is typical).
        rng: random generator for the candidates (seed it).
        max_tilt: largest angle between the sensor's z axis and the downward vertical [rad]
            (π allows every orientation).
        feasible: optional predicate on R_world_sensor (3, 3) that says whether the robot can
            reach it.
        n_candidates: random candidates to choose from.
        length_scale: typical centre-of-mass distance used to balance the design [m].

    Raises:
        InputError: ``n`` too small or too few feasible candidates.
    """
    from scipy.spatial.transform import Rotation  # scipy.spatial loads only when needed

    if int(n) < 4:
        raise InputError(f"n must be at least 4 orientations, got {n}", field="n")
    cand = Rotation.random(int(n_candidates), random_state=rng).as_matrix()
    down = np.array([0.0, 0.0, -1.0])
    tilt = np.arccos(np.clip(cand[:, :, 2] @ down, -1.0, 1.0))
    keep = tilt <= max_tilt
    if feasible is not None:
        keep &= np.array([bool(feasible(R)) for R in cand])
    cand = cand[keep]
    if len(cand) < n:
        raise InputError(
            f"only {len(cand)} of {n_candidates} candidates are feasible, fewer than n = {n}; "
            "relax max_tilt or feasible, or raise n_candidates",
            field="feasible",
        )
    rows = _information_rows(cand, length_scale)  # (C, 6, 10)
    info = 1e-6 * np.eye(10)
    chosen: list[int] = []
    for _ in range(int(n)):
        inv = np.linalg.inv(info)
        # det(M + AᵀA) = det(M)·det(I + A M⁻¹ Aᵀ): pick the candidate with the largest gain.
        gain = np.linalg.slogdet(np.eye(6) + rows @ inv @ np.swapaxes(rows, 1, 2))[1]
        gain[chosen] = -np.inf
        k = int(np.argmax(gain))
        chosen.append(k)
        info = info + rows[k].T @ rows[k]
    R = cand[chosen]
    s = np.linalg.svd(rows[chosen].reshape(-1, 10), compute_uv=False)
    quats = Rotation.from_matrix(R).as_quat()
    return PoseSuggestion(R, quats, float(s[0] / s[-1]))

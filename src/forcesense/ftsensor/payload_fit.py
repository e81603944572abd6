"""Identifying a tool payload and the sensor bias from readings at many orientations.

The readings give ``wrench_in_sensor = Y·φ + b`` (see :mod:`.payload`). The static model has the
ten unknowns θ = [m, m·c, f0, τ0]; with accelerations given, the six inertia parameters join
(16 unknowns). The problem is solved by weighted least squares with one noise level for the
force rows and one for the torque rows, both estimated from the residuals (two passes), and the
parameters' covariance follows the GUM; the centre of mass c = (m·c)/m carries the propagated
uncertainty. A set of orientations that cannot separate mass, centre of mass and bias (all poses
about the vertical, too few distinct orientations) is refused with an error naming the
parameters that stay unresolved.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, as_float_array
from forcesense.errors import InputError, ObservabilityError, ShapeError
from forcesense.ftsensor.payload import (
    GRAVITY_IN_WORLD,
    PARAMETER_NAMES,
    Payload,
    gravity_in_sensor,
    orientations_to_rotations,
    payload_regressor,
)
from forcesense.ftsensor.validation import motion_arrays

__all__ = ["PayloadIdentification", "identify_payload"]

_REL_RANK_TOL = 1e-7


@dataclass(frozen=True)
class PayloadIdentification:
    """The identified tool and bias, with uncertainties (k = 1) and diagnostics.

    Attributes:
        payload: the identified :class:`Payload`.
        mass_std: standard uncertainty of the mass [kg].
        com_std: (3,) standard uncertainty of the centre of mass [m].
        bias_std: (6,) standard uncertainty of the bias [N, N·m].
        inertia_std: (6,) of [Ixx, Ixy, Ixz, Iyy, Iyz, Izz] about the sensor origin, or None.
        parameter_names: names of the estimated parameters θ.
        parameters: θ.
        covariance: covariance of θ.
        residuals: (N, 6) measured minus model [N, N·m].
        residual_rms: (6,) RMS residual per axis [N, N·m].
        noise_std: (force, torque) noise levels estimated from the residuals [N, N·m].
        condition_number: of the column-scaled regressor (how well the poses separate the
            parameters; large means some parameter is poorly determined).
        n_samples: number of readings.
    """

    payload: Payload
    mass_std: float
    com_std: FloatArray
    bias_std: FloatArray
    inertia_std: FloatArray | None
    parameter_names: tuple[str, ...]
    parameters: FloatArray
    covariance: FloatArray
    residuals: FloatArray
    residual_rms: FloatArray
    noise_std: tuple[float, float]
    condition_number: float
    n_samples: int

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-friendly dict (SI units)."""
        return {
            **self.payload.to_dict(),
            "mass_std": self.mass_std,
            "com_std": self.com_std.tolist(),
            "bias_std": self.bias_std.tolist(),
            "inertia_std": None if self.inertia_std is None else self.inertia_std.tolist(),
            "residual_rms": self.residual_rms.tolist(),
            "noise_std": list(self.noise_std),
            "condition_number": self.condition_number,
            "n_samples": self.n_samples,
        }


def _check_observable(x: FloatArray, names: tuple[str, ...]) -> float:
    _, s, vt = np.linalg.svd(x, full_matrices=False)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
    null = vt[s <= _REL_RANK_TOL * s[0]]
    if len(null):
        weight = np.sqrt(np.sum(null**2, axis=0))  # how much each parameter is in the null space
        involved = [names[i] for i in np.flatnonzero(weight > 0.2 * weight.max())]
        raise ObservabilityError(
            "these orientations cannot separate " + ", ".join(involved) + " (for example all "
            "poses about the vertical, or too few distinct orientations): tilt the sensor about "
            "at least two different horizontal axes, e.g. with suggest_poses()",
            unobservable=involved,
        )
    return cond


def identify_payload(
    wrench_in_sensor: ArrayLike,
    R_world_sensor: ArrayLike,
    *,
    gravity_in_world: ArrayLike = GRAVITY_IN_WORLD,
    acceleration: ArrayLike | None = None,
    angular_velocity: ArrayLike | None = None,
    angular_acceleration: ArrayLike | None = None,
    inertia: bool = False,
) -> PayloadIdentification:
    """Identify the tool's mass, centre of mass (and inertia) and the sensor's bias.

    Args:
        wrench_in_sensor: (N, 6) readings [N, N·m] with no contact.
        R_world_sensor: (N, 3, 3) rotations or (N, 4) quaternions [x, y, z, w] of the sensor in
            the world (base) frame.
        gravity_in_world: gravity in the world frame [m/s²].
        acceleration: (N, 3) linear acceleration of the sensor origin, sensor frame [m/s²].
        angular_velocity: (N, 3) angular velocity of the sensor, sensor frame [rad/s].
        angular_acceleration: (N, 3) angular acceleration, sensor frame [rad/s²].
        inertia: also identify the inertia (needs accelerations that excite it).

    Raises:
        ShapeError, NonFiniteError, InputError: malformed readings or orientations.
        ObservabilityError: the poses cannot separate the parameters.
    """
    w = as_float_array(wrench_in_sensor, "wrench_in_sensor", ndim=2)
    if w.shape[1] != 6:
        raise ShapeError(f"wrench_in_sensor must be (N, 6), got {w.shape}", field="wrench")
    R = orientations_to_rotations(R_world_sensor, "R_world_sensor")
    if len(R) != len(w):
        raise ShapeError(
            f"{len(w)} readings but {len(R)} orientations; give one orientation per reading",
            field="R_world_sensor",
        )
    dyn = motion_arrays(len(R), acceleration, angular_velocity, angular_acceleration)
    if inertia and all(d is None for d in dyn):
        raise InputError(
            "inertia=True needs accelerations or angular velocities; static poses only "
            "determine mass, centre of mass and bias",
            field="inertia",
        )
    n_par = 10 if inertia else 4
    n_unknown = n_par + 6
    if len(w) < 4 or 6 * len(w) < n_unknown + 2:
        raise InputError(
            f"too few readings: {len(w)} give {6 * len(w)} equations for {n_unknown} unknowns; "
            "record at least 4 orientations (24 or more recommended)",
            field="wrench_in_sensor",
        )
    Y = payload_regressor(gravity_in_sensor(R, gravity_in_world), *dyn)[:, :, :n_par]
    A = np.concatenate([Y, np.broadcast_to(np.eye(6), (len(w), 6, 6))], axis=2).reshape(
        -1, n_unknown
    )
    y = w.reshape(-1)
    names = PARAMETER_NAMES[:n_par] + PARAMETER_NAMES[10:]
    scale = np.linalg.norm(A, axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    is_force = np.tile([True] * 3 + [False] * 3, len(w))
    row_w = np.ones_like(y)
    for _ in range(2):  # estimate force and torque noise levels, then reweight
        sw = np.sqrt(row_w)
        xs = A / scale * sw[:, None]
        cond = _check_observable(xs, names)
        theta = np.linalg.lstsq(xs, y * sw, rcond=None)[0] / scale
        r = y - A @ theta
        dof_share = max(len(y) - n_unknown, 1) / len(y)
        var_f = max(np.mean(r[is_force] ** 2) / dof_share, 1e-30)
        var_t = max(np.mean(r[~is_force] ** 2) / dof_share, 1e-30)
        row_w = np.where(is_force, 1.0 / var_f, 1.0 / var_t)
    sw = np.sqrt(row_w)
    xs = A * sw[:, None]
    cov = np.linalg.pinv(xs.T @ xs)
    m = float(theta[0])
    if m <= 0:
        raise ObservabilityError(
            f"identified mass {m:.4g} kg is not positive: no tool load is visible in these "
            "readings (or the orientations or the gravity direction are wrong)",
            unobservable=["m"],
        )
    mc = theta[1:4]
    c = mc / m
    # c = mc/m: J = [−mc/m², I/m]
    J = np.hstack([-mc[:, None] / m**2, np.eye(3) / m])
    com_cov = J @ cov[:4, :4] @ J.T
    inertia_at_com = None
    if inertia:
        io = np.zeros((3, 3))
        io[np.triu_indices(3)] = theta[4:10]
        io = io + np.triu(io, 1).T
        inertia_at_com = io - m * (c @ c * np.eye(3) - np.outer(c, c))  # parallel axes
    payload = Payload(m, c, theta[n_par:], inertia_at_com)
    resid = r.reshape(-1, 6)
    return PayloadIdentification(
        payload=payload,
        mass_std=float(np.sqrt(cov[0, 0])),
        com_std=np.sqrt(np.diag(com_cov)),
        bias_std=np.sqrt(np.diag(cov)[n_par:]),
        inertia_std=np.sqrt(np.diag(cov)[4:10]) if inertia else None,
        parameter_names=names,
        parameters=theta,
        covariance=np.asarray(cov, dtype=np.float64),
        residuals=resid,
        residual_rms=np.sqrt(np.mean(resid**2, axis=0)),
        noise_std=(float(np.sqrt(var_f)), float(np.sqrt(var_t))),
        condition_number=cond,
        n_samples=len(w),
    )

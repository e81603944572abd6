"""The external wrench at the end effector, in base and tool axes (Franka's O_F_ext_hat_K).

:func:`end_effector_wrench` solves τ_ext = J_cᵀ·W for all six components at a tool frame with
:func:`~forcesense.sensorless.contact.wrench.estimate_contact_wrench` and rotates the result
into the base and tool axes; sign: the wrench the environment applies to the robot, opposite
to libfranka's ``O_F_ext_hat_K`` (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from forcesense._validate import FloatArray, readonly
from forcesense.errors import InputError
from forcesense.robot.model import RobotModel
from forcesense.sensorless.contact.observability import (
    DEFAULT_RTOL,
    BoolArray,
    observable_components,
)
from forcesense.sensorless.contact.solve import DEFAULT_DAMPING, ContactWrenchEstimate, Damping
from forcesense.sensorless.contact.wrench import estimate_contact_wrench
from forcesense.sensorless.estimation.samples import ExternalTorqueEstimate
from forcesense.spatial import Wrench, invert_transform

__all__ = ["EndEffectorWrench", "end_effector_wrench"]


def _blind_mask(est: ContactWrenchEstimate, R: FloatArray) -> BoolArray:
    """(6,) components observable in axes rotated by R (6-space X = diag(R, R))."""
    if est.is_observable:
        return np.ones(6, dtype=bool)
    X = np.kron(np.eye(2), R)
    return observable_components(est.report.unobservable_directions @ X.T)


@dataclass(frozen=True, eq=False)
class EndEffectorWrench:
    """The external wrench at a tool frame, in base and tool axes (moment about the tool origin).

    Attributes:
        frame: the tool frame. base: the base link (forcesense's O frame).
        T_base_tool: (4, 4) the tool pose in the base.
        vector_in_base, vector_in_tool: (6,) [f; m] [N, N·m], NaN where unobservable.
        covariance_in_base, covariance_in_tool: (6, 6) or None.
        estimate: the :class:`ContactWrenchEstimate` (world axes) they come from.
    """

    frame: str
    base: str
    T_base_tool: FloatArray
    vector_in_base: FloatArray
    vector_in_tool: FloatArray
    covariance_in_base: FloatArray | None
    covariance_in_tool: FloatArray | None
    estimate: ContactWrenchEstimate

    def _wrench(self, v: FloatArray, axes: str) -> Wrench:
        if not np.all(np.isfinite(v)):
            self.estimate.report.raise_if_unobservable()
        return Wrench(v[:3], v[3:], axes, self.frame)

    @property
    def wrench_in_base(self) -> Wrench:
        """:class:`Wrench` in base axes about the tool origin (Franka's O_F_ext_hat_K, negated).

        Raises:
            ObservabilityError: some component is unobservable (NaN in ``vector_in_base``).
        """
        return self._wrench(self.vector_in_base, self.base)

    @property
    def wrench_in_tool(self) -> Wrench:
        """:class:`Wrench` in tool axes about the tool origin (Franka's K_F_ext_hat_K, negated).

        Raises:
            ObservabilityError: some component is unobservable (NaN in ``vector_in_tool``).
        """
        return self._wrench(self.vector_in_tool, self.frame)


def end_effector_wrench(
    robot: RobotModel,
    q: ArrayLike,
    tau_ext: ArrayLike | ExternalTorqueEstimate,
    frame: str | None = None,
    *,
    torque_noise: ArrayLike | None = None,
    damping: Damping = DEFAULT_DAMPING,
    rtol: float = DEFAULT_RTOL,
    max_std: float | None = None,
) -> EndEffectorWrench:
    """The full external wrench at ``frame`` (default ``robot.end_effector``), base and tool axes.

    Solves τ_ext = J_cᵀ·W for all six components at the frame origin (the whole τ_ext is
    attributed to the tool), then rotates: W_base = diag(R_base_world, R_base_world)·W_world,
    W_tool = diag(R_tool_base, R_tool_base)·W_base (the reference point stays the tool origin).
    Sign: the wrench the environment applies to the robot, opposite to libfranka's
    ``O_F_ext_hat_K`` (docs/conventions.md).
    """
    name = frame or robot.end_effector
    if not name:
        raise InputError("the robot has no end_effector; pass frame=", field="frame")
    est = estimate_contact_wrench(
        robot, q, name, np.zeros(3), tau_ext, model="wrench", torque_noise=torque_noise,
        damping=damping, rtol=rtol, max_std=max_std,
    )  # fmt: skip
    base = robot.link_names[0]
    T_world_base = robot.frame_pose(q, base)
    T_base_tool = invert_transform(T_world_base) @ robot.frame_pose(q, name)
    vectors, covs = [], []
    for R in (T_world_base[:3, :3].T, T_base_tool[:3, :3].T @ T_world_base[:3, :3].T):
        X = np.kron(np.eye(2), R)  # R_axes_world on force and moment
        obs = _blind_mask(est, R)
        vectors.append(readonly(np.where(obs, X @ est.min_norm_vector, np.nan)))
        c = est.min_norm_covariance
        if c is not None:
            c = X @ c @ X.T
            c[~obs], c[:, ~obs] = np.nan, np.nan
            c = readonly(c)
        covs.append(c)
    return EndEffectorWrench(
        name, base, readonly(T_base_tool), vectors[0], vectors[1], covs[0], covs[1], est
    )

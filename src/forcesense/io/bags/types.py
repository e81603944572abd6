"""Message types of bags: the names forcesense reads, Franka's definitions, the typestore.

See :mod:`forcesense.io.bags.read`. This module holds

* the type names forcesense interprets (``sensor_msgs/msg/JointState``,
  ``geometry_msgs/msg/WrenchStamped`` and ``Wrench``, ``franka_msgs/msg/FrankaState``), always
  in the ROS 2 spelling ``pkg/msg/Type`` (:func:`normalize_type` turns ROS 1's ``pkg/Type``
  into it);
* :data:`FRANKA_STATE_MSG` and :data:`FRANKA_ERRORS_MSG`, the ``.msg`` definitions of
  ``franka_msgs/FrankaState`` and ``franka_msgs/Errors`` from frankaemika/franka_ros (commit
  5cf7c14; units as libfranka's ``franka::RobotState`` documents them: joint positions
  [rad], velocities [rad/s], torques [N·m], wrenches [N, N·m]), registered for ROS 1 bags
  that do not embed them, and
  :data:`PANDA_JOINTS`, franka_ros' joint names (FrankaState names none);
* :func:`typestore`, a rosbags typestore (``rosbags.typesys``: ROS 1 Noetic or ROS 2 Humble
  types) with those definitions and any given ones, and :func:`parse_msgdef`, which reads
  the definitions a bag embeds (``.msg`` text, or rosbag2's concatenated IDL).

rosbags is imported on first use (:mod:`forcesense.io.bags.backend`), so that forcesense
imports without it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from forcesense.io.bags.backend import import_rosbags
from forcesense.io.bags.errors import BagTypeError

__all__ = [
    "FRANKA_ERRORS",
    "FRANKA_ERRORS_MSG",
    "FRANKA_STATE",
    "FRANKA_STATE_MSG",
    "JOINT_STATE",
    "PANDA_JOINTS",
    "WRENCH",
    "WRENCH_STAMPED",
    "normalize_type",
    "parse_msgdef",
    "typestore",
]

JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
WRENCH = "geometry_msgs/msg/Wrench"
FRANKA_STATE = "franka_msgs/msg/FrankaState"
FRANKA_ERRORS = "franka_msgs/msg/Errors"

#: ``franka_msgs/msg/FrankaState.msg`` of frankaemika/franka_ros (commit 5cf7c14, with the
#: ``Errors.msg`` of the same commit): used for ROS 1 bags and writers that lack a definition.
FRANKA_STATE_MSG = """\
std_msgs/Header header
float64[6] cartesian_collision
float64[6] cartesian_contact
float64[7] q
float64[7] q_d
float64[7] dq
float64[7] dq_d
float64[7] theta
float64[7] dtheta
float64[7] tau_J
float64[7] dtau_J
float64[7] tau_J_d
float64[6] K_F_ext_hat_K
float64[2] elbow
float64[2] elbow_d
float64[7] joint_collision
float64[7] joint_contact
float64[6] O_F_ext_hat_K
float64[7] tau_ext_hat_filtered
float64 m_ee
float64[3] F_x_Cee
float64[9] I_ee
float64 m_load
float64[3] F_x_Cload
float64[9] I_load
float64 m_total
float64[3] F_x_Ctotal
float64[9] I_total
float64[16] O_T_EE
float64[16] O_T_EE_d
float64[16] F_T_EE
float64[16] EE_T_K
float64 time
franka_msgs/Errors current_errors
franka_msgs/Errors last_motion_errors
"""
#: ``franka_msgs/msg/Errors.msg`` of frankaemika/franka_ros (commit 5cf7c14).
FRANKA_ERRORS_MSG = "".join(
    f"bool {name}\n"
    for name in (
        "joint_position_limits_violation cartesian_position_limits_violation "
        "self_collision_avoidance_violation joint_velocity_violation "
        "cartesian_velocity_violation force_control_safety_violation joint_reflex "
        "cartesian_reflex max_goal_pose_deviation_violation max_path_pose_deviation_violation "
        "cartesian_velocity_profile_safety_violation "
        "joint_position_motion_generator_start_pose_invalid "
        "joint_motion_generator_position_limits_violation "
        "joint_motion_generator_velocity_limits_violation "
        "joint_motion_generator_velocity_discontinuity "
        "joint_motion_generator_acceleration_discontinuity "
        "cartesian_position_motion_generator_start_pose_invalid "
        "cartesian_motion_generator_elbow_limit_violation "
        "cartesian_motion_generator_velocity_limits_violation "
        "cartesian_motion_generator_velocity_discontinuity "
        "cartesian_motion_generator_acceleration_discontinuity "
        "cartesian_motion_generator_elbow_sign_inconsistent "
        "cartesian_motion_generator_start_elbow_invalid "
        "cartesian_motion_generator_joint_position_limits_violation "
        "cartesian_motion_generator_joint_velocity_limits_violation "
        "cartesian_motion_generator_joint_velocity_discontinuity "
        "cartesian_motion_generator_joint_acceleration_discontinuity "
        "cartesian_position_motion_generator_invalid_frame "
        "force_controller_desired_force_tolerance_violation controller_torque_discontinuity "
        "start_elbow_sign_inconsistent communication_constraints_violation "
        "power_limit_violation joint_p2p_insufficient_torque_for_planning "
        "tau_j_range_violation instability_detected"
    ).split()
)
PANDA_JOINTS = tuple(f"panda_joint{k}" for k in range(1, 8))


def typestore(ros: int = 2, extra_types: Mapping[str, str] | None = None) -> Any:
    """A rosbags typestore with the standard types, Franka's state (ROS 1) and ``extra_types``.

    Args:
        ros: 1 (ROS 1 Noetic types, for ``.bag``) or 2 (ROS 2 Humble types).
        extra_types: more definitions, ``{"pkg/msg/Type": ".msg text"}``.

    Raises:
        MissingDependencyError: rosbags is not installed.
        BagTypeError: a definition in ``extra_types`` does not parse.
    """
    typesys, _ = import_rosbags()
    store = typesys.get_typestore(
        typesys.Stores.ROS1_NOETIC if ros == 1 else typesys.Stores.ROS2_HUMBLE
    )
    defs: dict[str, str] = {}
    if ros == 1:
        defs = {FRANKA_ERRORS: FRANKA_ERRORS_MSG, FRANKA_STATE: FRANKA_STATE_MSG}
    defs.update({normalize_type(k): v for k, v in (extra_types or {}).items()})
    typs: dict[str, Any] = {}
    for name, text in defs.items():
        try:
            typs.update(typesys.get_types_from_msg(text, name))
        except Exception as exc:  # rosbags raises its own parser errors
            raise BagTypeError(
                f"cannot parse the definition of {name}: {exc}", msgtype=name, path=""
            ) from None
    store.register(typs)
    return store


def normalize_type(name: str) -> str:
    """A message type name in the ROS 2 spelling: ``pkg/Type`` (ROS 1) → ``pkg/msg/Type``."""
    parts = name.strip().split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else name.strip()


def parse_msgdef(typesys: Any, msgtype: str, text: str, enc: str) -> dict[str, Any]:
    """The type definitions a bag embeds for ``msgtype``, parsed by rosbags.

    Args:
        typesys: the ``rosbags.typesys`` module (from :mod:`forcesense.io.bags.backend`).
        msgtype: the type the definition is of (``pkg/msg/Type``).
        text: the definition: ``.msg`` text (with its dependencies), or rosbag2's concatenated
            IDL (parts separated by a line of 80 ``=`` and an ``IDL: `` line).
        enc: ``"msg"`` or ``"idl"``.

    Returns:
        ``{type name: rosbags definition}`` of the type and the types it uses.
    """
    if enc == "idl":
        sep = "=" * 80 + "\n"
        typs: dict[str, Any] = {}
        parts = text.split(sep)[1:] if text.startswith(sep + "IDL: ") else [text]
        for part in parts:
            body = part.split("\n", 1)[1] if part.startswith("IDL: ") else part
            typs.update(typesys.get_types_from_idl(body))
        return typs
    return dict(typesys.get_types_from_msg(text, msgtype))

"""Robots bundled with the installed ``example-robot-data`` wheel (nothing is downloaded)."""

from __future__ import annotations

import sysconfig
from dataclasses import dataclass
from pathlib import Path

from forcesense.errors import InputError

__all__ = ["ROBOTS", "BundledRobot", "bundled_robot", "bundled_urdf", "share_dir"]


@dataclass(frozen=True)
class BundledRobot:
    """A robot description shipped by ``example-robot-data``.

    Attributes:
        name: short name (``panda``, ``ur5``, ...).
        urdf: path of the URDF relative to the ``robots`` folder.
        locked_joints: joints locked by default (grippers).
        end_effector: the frame that carries the tool (flange or TCP).
        description: one line for ``forcesense robots``.
    """

    name: str
    urdf: str
    locked_joints: tuple[str, ...]
    end_effector: str
    description: str


ROBOTS: dict[str, BundledRobot] = {
    r.name: r
    for r in (
        BundledRobot("panda", "panda_description/urdf/panda.urdf",
                     ("panda_finger_joint1", "panda_finger_joint2"), "panda_hand_tcp",
                     "Franka Emika Panda, 7 joints (fingers locked)"),
        BundledRobot("ur3", "ur_description/urdf/ur3_robot.urdf", (), "tool0",
                     "Universal Robots UR3, 6 joints"),
        BundledRobot("ur5", "ur_description/urdf/ur5_robot.urdf", (), "tool0",
                     "Universal Robots UR5, 6 joints"),
        BundledRobot("ur10", "ur_description/urdf/ur10_robot.urdf", (), "tool0",
                     "Universal Robots UR10, 6 joints"),
        BundledRobot("kinova", "kinova_description/robots/kinova.urdf", (),
                     "j2s6s200_end_effector", "Kinova Jaco2 j2s6s200, 6 joints (fixed fingers)"),
        BundledRobot("xarm", "xarm_description/urdf/xarm7.urdf", (), "link_eef",
                     "UFACTORY xArm7, 7 joints"),
    )
}  # fmt: skip


def share_dir() -> Path:
    """Return the ``share`` folder of the installed ``example-robot-data`` wheel.

    Raises:
        InputError: the package is not installed.
    """
    candidates = [Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix" / "share"]
    try:
        import example_robot_data  # noqa: F401  (present in some builds of the wheel)
    except ImportError:
        pass
    for c in candidates:
        if (c / "example-robot-data" / "robots").is_dir():
            return c
    raise InputError(
        "the example-robot-data package is not installed (pip install example-robot-data); "
        "or load your own URDF with RobotModel.from_urdf",
        field="robot",
    )


def bundled_robot(name: str) -> BundledRobot:
    """Return the description of a bundled robot.

    Raises:
        InputError: unknown name; the message lists the valid ones.
    """
    key = name.lower()
    if key not in ROBOTS:
        raise InputError(
            f"unknown robot {name!r}; bundled robots are {', '.join(ROBOTS)} "
            "(or load any URDF with RobotModel.from_urdf)",
            field="robot",
        )
    return ROBOTS[key]


def bundled_urdf(name: str) -> Path:
    """Return the absolute URDF path of a bundled robot."""
    return share_dir() / "example-robot-data" / "robots" / bundled_robot(name).urdf

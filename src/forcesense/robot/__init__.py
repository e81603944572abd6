"""Robot models over Pinocchio (any URDF, bundled examples) and drive models."""

from forcesense.robot.bundled import ROBOTS, bundled_robot, bundled_urdf
from forcesense.robot.drive import DriveModel, smooth_sign
from forcesense.robot.identified_model import (
    InertialConsistency,
    identified_model,
    inertial_consistency,
)
from forcesense.robot.identify import DriveIdentification, identify_drive
from forcesense.robot.meshes import LinkMesh
from forcesense.robot.model import RobotModel, load_robot
from forcesense.robot.urdf import UrdfError, read_urdf

__all__ = [
    "ROBOTS",
    "DriveIdentification",
    "DriveModel",
    "InertialConsistency",
    "LinkMesh",
    "RobotModel",
    "UrdfError",
    "bundled_robot",
    "bundled_urdf",
    "identified_model",
    "identify_drive",
    "inertial_consistency",
    "load_robot",
    "read_urdf",
    "smooth_sign",
]

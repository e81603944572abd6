"""Robot models over Pinocchio (any URDF, bundled examples) and drive models."""

from forcesense.robot.bundled import ROBOTS, bundled_robot, bundled_urdf
from forcesense.robot.drive import DriveModel, smooth_sign
from forcesense.robot.identified_model import (
    InertialConsistency,
    LoadedDrive,
    identified_model,
    inertial_consistency,
    load_drive_file,
)
from forcesense.robot.identify import DriveIdentification, identify_drive
from forcesense.robot.meshes import LinkMesh
from forcesense.robot.model import RobotModel, load_robot
from forcesense.robot.priors import PriorIdentification, identify_with_priors
from forcesense.robot.urdf import UrdfError, read_urdf

__all__ = [
    "ROBOTS",
    "DriveIdentification",
    "DriveModel",
    "InertialConsistency",
    "LinkMesh",
    "LoadedDrive",
    "PriorIdentification",
    "RobotModel",
    "UrdfError",
    "bundled_robot",
    "bundled_urdf",
    "identified_model",
    "identify_drive",
    "identify_with_priors",
    "inertial_consistency",
    "load_drive_file",
    "load_robot",
    "read_urdf",
    "smooth_sign",
]

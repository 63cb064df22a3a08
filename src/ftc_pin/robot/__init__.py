"""A URDF becomes a robot model: the pre-check, the Pinocchio model, loading by name or path."""

from .loading import BUNDLED_ROBOTS, example_robot_data_dir, load_robot
from .meshes import MeshResolver
from .model import Robot
from .urdf_check import UrdfSummary, UrdfWarning, check_urdf

__all__ = [
    "BUNDLED_ROBOTS",
    "MeshResolver",
    "Robot",
    "UrdfSummary",
    "UrdfWarning",
    "check_urdf",
    "example_robot_data_dir",
    "load_robot",
]

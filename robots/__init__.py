"""Articulated models as data plus numpy kinematics: the kinematic tree and robot arms.

The human model in ``humans/`` is built on the same :class:`KinematicTree`.
"""

from robots.kinematics import Capsule, KinematicTree, Link, to_urdf
from robots.models import RobotModel, get_robot, robot_names

__all__ = [
    "Capsule",
    "KinematicTree",
    "Link",
    "RobotModel",
    "get_robot",
    "robot_names",
    "to_urdf",
]

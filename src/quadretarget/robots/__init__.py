"""Robot models from URDF: registry, one leg/joint convention, kinematics.

``get_robot(name)`` -> :class:`Robot`; leg kinematics in :mod:`.kinematics`.
"""

from quadretarget.robots.model import JOINT_NAMES_PER_LEG, LEG_NAMES, LegChain, Robot
from quadretarget.robots.registry import get_robot, robot_names

__all__ = ["JOINT_NAMES_PER_LEG", "LEG_NAMES", "LegChain", "Robot", "get_robot", "robot_names"]

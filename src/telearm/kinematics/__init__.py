"""Robot kinematics: arm chains, forward kinematics, inverse kinematics, robot models from robot files and URDF.

Frames, signs, zero poses and units are in docs/kinematics.md. Inside this package joint angles are radians and
directions unit vectors in the body frame (x from the left to the right shoulder, y up the spine, z = x cross y).
"""

from telearm.kinematics.chain import ArmChain, ArmSegments
from telearm.kinematics.ik import Continuity, IKResult, solve_path
from telearm.kinematics.model import RobotModel, load_robot_model, model_from_robot

__all__ = [
    "ArmChain",
    "ArmSegments",
    "Continuity",
    "IKResult",
    "RobotModel",
    "load_robot_model",
    "model_from_robot",
    "solve_path",
]

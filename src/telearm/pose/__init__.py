"""The operator side: the torso frame, the arm pose (segment directions in the body frame), and the gate that
keeps tracking failures away from the servos. Robot-agnostic: nothing here knows a robot."""

from telearm.pose.arm_pose import SEGMENTS, ArmPose, arm_pose, direction_columns, pose_from_joints
from telearm.pose.body_frame import BodyFrame, body_frame, shoulder_frame
from telearm.pose.gate import GateCounters, TrackingGate

__all__ = [
    "SEGMENTS", "ArmPose", "BodyFrame", "GateCounters", "TrackingGate", "arm_pose", "body_frame",
    "direction_columns", "pose_from_joints", "shoulder_frame",
]  # fmt: skip

"""The operator's arm pose: unit vectors of each arm's upper arm and forearm in the body frame, with confidences.

This is what the retargeters need from a skeleton, and the message between an operator and any robot: it is
robot-agnostic and free of the sensor's position and the person's heading. Segments, in this order
(:data:`SEGMENTS`): right upper arm (shoulder -> elbow), right forearm (elbow -> wrist), left upper arm, left
forearm. Sets with hands but no wrists (mocap: KERAAL Vicon, DHP19) end the forearm at the hand.

A segment's confidence is the lowest of its two joints' and the body frame's; where it is 0 the direction is
NaN. Column names in CSV files are ``<prefix>.<arm>.<upper|fore>.<x|y|z>`` (:func:`direction_columns`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from telearm.pose.body_frame import BodyFrame, body_frame, unit
from telearm.skeleton import JointSet, usable

FloatArray = NDArray[np.float64]

ARMS: tuple[str, ...] = ("right", "left")
PARTS: tuple[str, ...] = ("upper", "fore")
#: Segment names in array order: ("right.upper", "right.fore", "left.upper", "left.fore").
SEGMENTS: tuple[str, ...] = tuple(f"{a}.{p}" for a in ARMS for p in PARTS)
#: Joint chain per arm, shoulder -> elbow -> wrist, canonical names.
ARM_JOINTS: dict[str, tuple[str, str, str]] = {
    "right": ("ShoulderRight", "ElbowRight", "WristRight"),
    "left": ("ShoulderLeft", "ElbowLeft", "WristLeft"),
}
_HAND = {"WristRight": "HandRight", "WristLeft": "HandLeft"}


def direction_columns(prefix: str) -> list[str]:
    """``prefix.right.upper.x`` ... ``prefix.left.fore.z``: the 12 columns of one set of directions."""
    return [f"{prefix}.{s}.{c}" for s in SEGMENTS for c in "xyz"]


def arm_joint_columns(joint_set: JointSet) -> list[int | None]:
    """Column of each arm joint (right shoulder, elbow, wrist, left shoulder, elbow, wrist) in ``joint_set``;
    the hand where there is no wrist; None where the set has neither."""
    out: list[int | None] = []
    for arm in ARMS:
        for j in ARM_JOINTS[arm]:
            name = _HAND[j] if not joint_set.has(j) and j in _HAND else j
            out.append(joint_set.index(name) if joint_set.has(name) else None)
    return out


def arm_joints(
    positions: FloatArray, confidence: FloatArray, joint_set: JointSet
) -> tuple[FloatArray, FloatArray]:
    """The six arm joints ``(..., 6, 3)`` (right shoulder, elbow, wrist, left ...) and their confidences
    ``(..., 6)``; NaN and 0 where missing."""
    lead = positions.shape[:-2]
    pos = np.full((*lead, 6, 3), np.nan)
    conf = np.zeros((*lead, 6))
    for k, col in enumerate(arm_joint_columns(joint_set)):
        if col is not None:
            pos[..., k, :] = positions[..., col, :]
            conf[..., k] = confidence[..., col]
    ok = usable(pos, conf)
    return np.where(ok[..., None], pos, np.nan), np.where(ok, conf, 0.0)


#: Segment start and end among the six arm joints.
SEG_START = np.array([0, 1, 3, 4])
SEG_END = np.array([1, 2, 4, 5])


@dataclass(frozen=True)
class ArmPose:
    """Directions ``(..., 4, 3)`` (unit, body frame, :data:`SEGMENTS` order), confidences ``(..., 4)``, and
    segment lengths ``(..., 4)`` in metres."""

    directions: FloatArray
    confidence: FloatArray
    lengths: FloatArray

    def segment(self, name: str) -> FloatArray:
        return self.directions[..., SEGMENTS.index(name), :]

    def flat(self) -> FloatArray:
        """``(..., 12)`` in :func:`direction_columns` order."""
        return self.directions.reshape(*self.directions.shape[:-2], 12)


def pose_from_joints(joints: FloatArray, joint_conf: FloatArray, frame: BodyFrame) -> ArmPose:
    """The arm pose from the six arm joints (sensor frame) and a body frame."""
    segs = joints[..., SEG_END, :] - joints[..., SEG_START, :]
    lengths = np.sqrt(np.einsum("...si,...si->...s", segs, segs))
    dirs = unit(frame.to_body(segs))
    conf = np.minimum(joint_conf[..., SEG_START], joint_conf[..., SEG_END])
    conf = np.minimum(conf, frame.confidence[..., None])
    good = (conf > 0) & np.isfinite(dirs).all(axis=-1)
    return ArmPose(
        np.where(good[..., None], dirs, np.nan), np.where(good, conf, 0.0), np.where(good, lengths, np.nan)
    )


def arm_pose(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> ArmPose:
    """The arm pose of skeleton positions ``(..., J, 3)``, as tracked (no gate), vectorised over leading axes."""
    p = np.asarray(positions, dtype=np.float64)
    c = np.asarray(confidence, dtype=np.float64)
    joints, jconf = arm_joints(p, c, joint_set)
    return pose_from_joints(joints, jconf, body_frame(p, c, joint_set))

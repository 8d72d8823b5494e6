"""The operator's arm pose: unit vectors of each arm's upper arm and forearm in the body frame, with confidences.

This is what the retargeters need from a skeleton, and the message between an operator and any robot: it is
robot-agnostic and free of the sensor's position and the person's heading. Segments, in this order
(:data:`SEGMENTS`): right upper arm (shoulder -> elbow), right forearm (elbow -> wrist), left upper arm, left
forearm. Sets with hands but no wrists (mocap: KERAAL Vicon, DHP19) end the forearm at the hand.

A segment's confidence is the lowest of its two joints' and the body frame's; where it is 0 the direction is
NaN. Column names in CSV files are ``<prefix>.<arm>.<upper|fore>.<x|y|z>`` (:func:`direction_columns`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.elementwise import ARRAYS, FLOATS, NAN3
from telearm.pose.body_frame import BodyFrame, body_frame, frame_kernel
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
_SEGS: list[tuple[int, int]] = list(zip(SEG_START.tolist(), SEG_END.tolist(), strict=True))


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
    """The arm pose from the six arm joints (sensor frame) and a body frame: :func:`pose_kernel` on one array
    per component."""
    R = frame.rotation
    axes = [(R[..., 0, k], R[..., 1, k], R[..., 2, k]) for k in range(3)]
    jts = [(joints[..., k, 0], joints[..., k, 1], joints[..., k, 2]) for k in range(6)]
    dirs, conf, lengths = pose_kernel(ARRAYS, axes, frame.confidence, jts, [joint_conf[..., k] for k in range(6)])
    return ArmPose(
        np.stack([np.stack(d, axis=-1) for d in dirs], axis=-2),
        np.stack(conf, axis=-1),
        np.stack(lengths, axis=-1),
    )


def pose_kernel(
    ops: Any, axes: Any, frame_conf: Any, joints: list[Any], conf: list[Any]
) -> tuple[list[tuple[Any, Any, Any]], list[Any], list[Any]]:
    """The arm pose written once, for one frame (``ops = elementwise.FLOATS``) or a recording (``ARRAYS``): per
    segment its unit direction in the body frame (NaN where it has none), its confidence (0 there) and its
    length in metres (NaN there), from the body axes (``body_frame.frame_kernel``) and the six arm joints as
    (x, y, z) components (NaN where missing, confidence 0)."""
    (x0, x1, x2), (y0, y1, y2), (z0, z1, z2) = axes
    mn, where, fin, nan = ops.minimum, ops.where, ops.isfinite, math.nan
    dirs, confs, lengths = [], [], []
    for a, b in _SEGS:
        (a0, a1, a2), (b0, b1, b2) = joints[a], joints[b]
        v0, v1, v2 = b0 - a0, b1 - a1, b2 - a2
        length = ops.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        d0, d1, d2 = ops.unit(
            x0 * v0 + x1 * v1 + x2 * v2, y0 * v0 + y1 * v1 + y2 * v2, z0 * v0 + z1 * v1 + z2 * v2
        )
        c = mn(mn(conf[a], conf[b]), frame_conf)
        good = (c > 0) & fin(d0) & fin(d1) & fin(d2)
        dirs.append((where(good, d0, nan), where(good, d1, nan), where(good, d2, nan)))
        confs.append(where(good, c, 0.0))
        lengths.append(where(good, length, nan))
    return dirs, confs, lengths


def arm_pose(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> ArmPose:
    """The arm pose of skeleton positions ``(..., J, 3)``, as tracked (no gate), vectorised over leading axes."""
    p = np.asarray(positions, dtype=np.float64)
    c = np.asarray(confidence, dtype=np.float64)
    joints, jconf = arm_joints(p, c, joint_set)
    return pose_from_joints(joints, jconf, body_frame(p, c, joint_set))


# -- one frame, on floats ---------------------------------------------------------------------------------------
# The live loop's path: arm_pose()'s kernels (frame_kernel, pose_kernel) on Python floats. On one frame numpy's
# per-call cost is most of the work.

_FRAME_NAMES = ("SpineBase", "SpineShoulder", "HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight")


@dataclass(frozen=True)
class _FramePlan:
    gather: NDArray[np.intp]  # 6 frame joints, then the 6 arm joints (column 0 where absent)
    present: tuple[bool, ...]


_FRAME_PLANS: dict[JointSet, _FramePlan] = {}


def _frame_plan(joint_set: JointSet) -> _FramePlan:
    plan = _FRAME_PLANS.get(joint_set)
    if plan is None:
        cols = [joint_set.index(n) if joint_set.has(n) else None for n in _FRAME_NAMES]
        cols += arm_joint_columns(joint_set)
        plan = _FramePlan(np.array([c or 0 for c in cols], dtype=np.intp), tuple(c is not None for c in cols))
        _FRAME_PLANS[joint_set] = plan
    return plan


def arm_pose_frame(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> ArmPose:
    """:func:`arm_pose` of one frame ``(J, 3)``, computed on floats (the live path)."""
    dirs, conf, lengths = arm_pose_floats(positions, confidence, joint_set)
    return ArmPose(np.array([NAN3 if d is None else d for d in dirs]), np.array(conf), np.array(lengths))


def arm_pose_floats(
    positions: FloatArray, confidence: FloatArray, joint_set: JointSet
) -> tuple[list[Sequence[float] | None], list[float], list[float]]:
    """:func:`arm_pose_frame` as Python floats: per segment its direction (None where it has none), its
    confidence (0 there) and its length (NaN there)."""
    plan = _frame_plan(joint_set)
    rows = np.asarray(positions, dtype=np.float64)[plan.gather].tolist()
    cs = np.asarray(confidence, dtype=np.float64)[plan.gather].tolist()
    isfinite = math.isfinite
    joints: list[Any] = []
    conf: list[float] = []
    for (x, y, z), c, here in zip(rows, cs, plan.present, strict=True):
        # skeleton.usable, on floats: confident, finite, not all zero
        if here and c > 0.0 and isfinite(x) and isfinite(y) and isfinite(z) and (x != 0.0 or y != 0.0 or z != 0.0):
            joints.append((x, y, z))
            conf.append(c)
        else:
            joints.append(NAN3)
            conf.append(0.0)
    axes, frame_conf, _ = frame_kernel(FLOATS, joints[:6], conf[:6])
    dirs, seg_conf, lengths = pose_kernel(FLOATS, axes, frame_conf, joints[6:], conf[6:])
    return [d if c > 0.0 else None for d, c in zip(dirs, seg_conf, strict=True)], seg_conf, lengths

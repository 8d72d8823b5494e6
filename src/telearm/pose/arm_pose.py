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


# -- one frame, on floats ---------------------------------------------------------------------------------------
# The live loop's path: the same arithmetic as arm_pose() (body frame: y the spine, x the hip line made orthogonal
# to it, the shoulders as fallback), on Python floats. On one frame numpy's per-call cost is most of the work.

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


def _sub(a: list[float], b: list[float]) -> list[float]:
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _dot(a: list[float], b: list[float]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _unit(v: list[float]) -> list[float] | None:
    n = math.sqrt(_dot(v, v))
    return None if not n > 1e-9 or not math.isfinite(n) else [v[0] / n, v[1] / n, v[2] / n]


def arm_pose_frame(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> ArmPose:
    """:func:`arm_pose` of one frame ``(J, 3)``, computed on floats (the live path)."""
    plan = _frame_plan(joint_set)
    rows = np.asarray(positions, dtype=np.float64)[plan.gather].tolist()
    cs = np.asarray(confidence, dtype=np.float64)[plan.gather].tolist()
    ok = [
        plan.present[k] and cs[k] > 0.0 and all(math.isfinite(v) for v in r) and any(v != 0.0 for v in r)
        for k, r in enumerate(rows)
    ]
    c = [cs[k] if ok[k] else 0.0 for k in range(12)]
    base, top, hl, hr, sl, sr = rows[:6]
    frame_conf = 0.0
    axes = None
    if ok[0] and ok[1]:
        up: list[float] | None = _sub(top, base)
        up_conf = min(c[0], c[1])
    elif ok[2] and ok[3] and ok[4] and ok[5]:
        up = [0.5 * (sl[i] + sr[i]) - 0.5 * (hl[i] + hr[i]) for i in range(3)]
        up_conf = min(c[2], c[3], c[4], c[5])
    else:
        up, up_conf = None, 0.0
    if ok[2] and ok[3]:
        hint: list[float] | None = _sub(hr, hl)
        x_conf = min(c[2], c[3])
    elif ok[4] and ok[5]:
        hint = _sub(sr, sl)
        x_conf = min(c[4], c[5])
    else:
        hint, x_conf = None, 0.0
    if up is not None and hint is not None:
        y = _unit(up)
        if y is not None:
            d = _dot(hint, y)
            x = _unit([hint[0] - d * y[0], hint[1] - d * y[1], hint[2] - d * y[2]])
            if x is not None:
                z = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]
                axes = (x, y, z)
                frame_conf = min(up_conf, x_conf)
    dirs = np.full((4, 3), np.nan)
    conf = np.zeros(4)
    lengths = np.full(4, np.nan)
    if axes is None or frame_conf <= 0.0:
        return ArmPose(dirs, conf, lengths)
    x, y, z = axes
    for s, (a, b) in enumerate(zip(SEG_START.tolist(), SEG_END.tolist(), strict=True)):
        ia, ib = 6 + a, 6 + b
        if not (ok[ia] and ok[ib]):
            continue
        v = _sub(rows[ib], rows[ia])
        u = _unit([_dot(x, v), _dot(y, v), _dot(z, v)])
        if u is None:
            continue
        dirs[s] = u
        conf[s] = min(c[ia], c[ib], frame_conf)
        lengths[s] = math.sqrt(_dot(v, v))
    return ArmPose(dirs, conf, lengths)

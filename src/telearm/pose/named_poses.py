"""The operator's calibration capture: find a few named poses in a recording and measure the operator's arms.

A capture is about ten seconds in which the operator holds, in any order, arms down, a T-pose and arms
forward (and, optionally, elbows bent: upper arms down, forearms forward). A frame is a pose when all four
segments are confident and each points within :data:`TOLERANCE_DEG` of the pose's direction in the body frame
(x to the operator's right, y up, z away from the sensor, so "forward" is -z); the longest run of each pose
is its hold. Finding the poses by their directions and not by the clock means a user who is late or early
still calibrates.

The holds give the operator's bone lengths and shoulder width (the medians over every held frame: the arms
are still there, so tracking is at its best) and each pose's measured segment directions, which the sign check
compares the robot with.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from telearm.errors import TelearmError
from telearm.pose.arm_pose import SEGMENTS, arm_joints, arm_pose
from telearm.pose.body_frame import unit
from telearm.pose.gate import LENGTHS
from telearm.skeleton import SkeletonSequence

FloatArray = NDArray[np.float64]

_DOWN, _FORWARD = (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)
#: Each pose's segment directions in the body frame, :data:`SEGMENTS` order (right upper, right fore, left ...).
POSES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "arms_down": (_DOWN, _DOWN, _DOWN, _DOWN),
    "t_pose": ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)),
    "arms_forward": (_FORWARD, _FORWARD, _FORWARD, _FORWARD),
    "elbows_bent": (_DOWN, _FORWARD, _DOWN, _FORWARD),
}
#: Poses a capture must hold; the others are used when they are there.
REQUIRED: tuple[str, ...] = ("arms_down", "t_pose", "arms_forward")
LABELS = {
    "arms_down": "arms down",
    "t_pose": "T-pose (arms out to the sides)",
    "arms_forward": "arms straight forward",
    "elbows_bent": "elbows bent (upper arms down, forearms forward)",
}
#: How far (degrees) each segment may point from the pose's direction.
TOLERANCE_DEG = 30.0
#: The shortest hold that counts (seconds).
MIN_HOLD_S = 0.4


class CaptureError(TelearmError, ValueError):
    """A capture that does not hold the poses calibration needs: names the source and the missing poses."""


@dataclass(frozen=True)
class Hold:
    """The longest run of one pose: frames ``start`` (inclusive) to ``stop`` (exclusive), and its times."""

    pose: str
    start: int
    stop: int
    t0: float
    t1: float


@dataclass(frozen=True)
class OperatorCapture:
    """What a capture measured: the lengths the tracking gate learns (:data:`LENGTHS` order, metres), each
    held pose's median segment directions ``(4, 3)`` and the holds themselves."""

    lengths: tuple[float, ...]
    directions: dict[str, FloatArray]
    holds: dict[str, Hold]
    source: str = ""

    def lengths_by_name(self) -> dict[str, float]:
        return dict(zip(LENGTHS, self.lengths, strict=True))


def classify(seq: SkeletonSequence, tolerance_deg: float = TOLERANCE_DEG) -> list[str | None]:
    """Per frame, the pose it is in (a :data:`POSES` name) or None."""
    pose = arm_pose(seq.positions, seq.confidence, seq.joint_set)
    cos_tol = np.cos(np.radians(tolerance_deg))
    out: list[str | None] = [None] * len(seq)
    confident = (pose.confidence > 0).all(axis=-1)
    for name, target in POSES.items():
        with np.errstate(invalid="ignore"):
            dots = np.einsum("tsi,si->ts", pose.directions, np.array(target))
            inside = confident & (dots >= cos_tol).all(axis=-1)
        for i in np.flatnonzero(inside):
            out[i] = out[i] or name  # the poses' cones do not overlap at 30 degrees: first match is the only one
    return out


def find_holds(seq: SkeletonSequence, min_hold_s: float = MIN_HOLD_S) -> dict[str, Hold]:
    """The longest run of each pose in ``seq`` that lasts at least ``min_hold_s`` seconds."""
    labels = classify(seq)
    t = np.asarray(seq.timestamps, dtype=np.float64)
    best: dict[str, Hold] = {}
    i = 0
    while i < len(labels):
        name = labels[i]
        j = i + 1
        while j < len(labels) and labels[j] == name:
            j += 1
        if name is not None and t[j - 1] - t[i] >= min_hold_s:
            run = Hold(name, i, j, float(t[i]), float(t[j - 1]))
            if name not in best or (run.stop - run.start) > (best[name].stop - best[name].start):
                best[name] = run
        i = j
    return best


def capture(seq: SkeletonSequence, min_hold_s: float = MIN_HOLD_S) -> OperatorCapture:
    """The operator's lengths and pose directions from a capture; CaptureError when a required pose is missing."""
    holds = find_holds(seq, min_hold_s)
    missing = [p for p in REQUIRED if p not in holds]
    if missing:
        found = ", ".join(f"{LABELS[h]} {holds[h].t0:.1f}-{holds[h].t1:.1f} s" for h in holds) or "none"
        raise CaptureError(
            f"{seq.source or 'capture'}: no {', no '.join(LABELS[p] for p in missing)} held for {min_hold_s:g} s "
            f"(each segment within {TOLERANCE_DEG:g} deg); poses found: {found}"
        )
    pose = arm_pose(seq.positions, seq.confidence, seq.joint_set)
    directions = {
        name: unit(np.nanmedian(pose.directions[h.start : h.stop], axis=0)) for name, h in holds.items()
    }
    return OperatorCapture(held_lengths(seq, holds), directions, holds, seq.source)


def held_lengths(seq: SkeletonSequence, holds: dict[str, Hold]) -> tuple[float, ...]:
    """The median of each gate length (:data:`LENGTHS` order, metres) over every held frame."""
    frames = np.concatenate([np.arange(h.start, h.stop) for h in holds.values()])
    joints, conf = arm_joints(seq.positions[frames], seq.confidence[frames], seq.joint_set)
    pairs = ((0, 1), (1, 2), (3, 4), (4, 5), (0, 3))  # the gate's LENGTHS, among the six arm joints
    lengths = []
    for (a, b), name in zip(pairs, LENGTHS, strict=True):
        ok = (conf[:, a] > 0) & (conf[:, b] > 0)
        if not ok.any():
            raise CaptureError(f"{seq.source or 'capture'}: no confident frame measures {name}")
        lengths.append(float(np.median(np.linalg.norm(joints[ok, b] - joints[ok, a], axis=-1))))
    return tuple(lengths)


__all__ = [
    "LABELS", "MIN_HOLD_S", "POSES", "REQUIRED", "SEGMENTS", "TOLERANCE_DEG", "CaptureError", "Hold",
    "OperatorCapture", "capture", "classify", "find_holds", "held_lengths",
]  # fmt: skip

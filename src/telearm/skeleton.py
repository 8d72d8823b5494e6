"""Skeletons: joint positions over time, in one convention, with named joint sets.

Conventions (documented once, used everywhere):

* Positions are float64 metres in the sensor's frame, Kinect convention: x horizontal, y up, z away from
  the sensor (depth). Readers of other conventions (Vicon: millimetres, z up) convert on load.
* Confidence per joint is in [0, 1]: 1 tracked, 0.5 inferred, 0 not tracked (the Kinect SDK's three states).
  A joint with confidence 0 or a non-finite position is *missing*: stages downstream must not use it.
* Every joint set maps its own joint names onto one canonical set (:data:`CANONICAL_JOINTS`, the Kinect v2
  names). Stages ask for joints by canonical name, never by index, so any sensor works with any stage.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: The canonical joints: the Kinect v2 body's 25 joints, by their SDK names.
CANONICAL_JOINTS: tuple[str, ...] = (
    "SpineBase", "SpineMid", "Neck", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
    "SpineShoulder", "HandTipLeft", "ThumbLeft", "HandTipRight", "ThumbRight",
)  # fmt: skip

_CANONICAL_SET = frozenset(CANONICAL_JOINTS)


@dataclass(frozen=True)
class JointSet:
    """A sensor's joints in its own order, and which canonical joint each one is.

    ``names`` are the sensor's own names in file order; ``canonical`` maps some of them to canonical names
    (joints with no canonical meaning, such as BlazePose's eyes, are simply not mapped).
    """

    name: str
    names: tuple[str, ...]
    canonical: Mapping[str, str] = field(hash=False)
    _index: dict[str, int] = field(init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"joint set {self.name}: duplicate joint names")
        unknown = set(self.canonical) - set(self.names)
        if unknown:
            raise ValueError(f"joint set {self.name}: mapping names unknown joints {sorted(unknown)}")
        bad = set(self.canonical.values()) - _CANONICAL_SET
        if bad:
            raise ValueError(f"joint set {self.name}: not canonical joint names {sorted(bad)}")
        index = {own: i for i, own in enumerate(self.names)}
        by_canonical = {canon: index[own] for own, canon in self.canonical.items()}
        object.__setattr__(self, "_index", by_canonical)

    def __len__(self) -> int:
        return len(self.names)

    def has(self, joint: str) -> bool:
        """True if this set provides the canonical ``joint``."""
        return joint in self._index

    def index(self, joint: str) -> int:
        """Column of the canonical ``joint`` in this set's arrays."""
        try:
            return self._index[joint]
        except KeyError:
            raise KeyError(f"joint set {self.name} has no joint {joint!r}") from None

    def indices(self, joints: Sequence[str]) -> list[int]:
        return [self.index(j) for j in joints]


def _identity(name: str, names: Sequence[str]) -> JointSet:
    return JointSet(name, tuple(names), {n: n for n in names})


#: The canonical set itself (also what the generic CSV format and our MCAP recordings use).
CANONICAL = _identity("canonical", CANONICAL_JOINTS)

#: Kinect v2 SDK order (JointType 0..24): the canonical joints in the same order.
KINECT_V2 = _identity("kinect_v2", CANONICAL_JOINTS)

#: Kinect v1 SDK order (NUI_SKELETON_POSITION_INDEX 0..19), v1 names mapped onto the v2 names.
KINECT_V1_NAMES: tuple[str, ...] = (
    "HipCenter", "Spine", "ShoulderCenter", "Head",
    "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight",
    "HipLeft", "KneeLeft", "AnkleLeft", "FootLeft",
    "HipRight", "KneeRight", "AnkleRight", "FootRight",
)  # fmt: skip
_V1_TO_CANONICAL = {n: n for n in KINECT_V1_NAMES} | {
    "HipCenter": "SpineBase",
    "Spine": "SpineMid",
    "ShoulderCenter": "SpineShoulder",
}
KINECT_V1 = JointSet("kinect_v1", KINECT_V1_NAMES, _V1_TO_CANONICAL)

#: MSR Action3D's own order (1-based numbers in the dataset's bone table, here 0-based).
#: From the bone table 20-3 1-3 2-3 1-8 8-10 10-12 2-9 9-11 11-13 3-4 4-7 7-5 7-6 5-14 6-15 14-16 15-17
#: 16-18 17-19: 3 shoulder centre, 20 head, 4 spine, 7 hip centre, 5/6 hips, 14..19 legs, and two arm
#: chains 1-8-10-12 and 2-9-11-13. Which chain is the person's left is decided from the data: in Kinect
#: camera space a person facing the sensor has the left shoulder at smaller x (as the Kinect v2 and MSRC-12
#: recordings here show), and in MSR files joint 1 is at smaller x than joint 2, so chain 1 is the left arm
#: and the waving arm of "high arm wave" (chain 2) is the right. tests/formats checks this on the real files.
MSR_ACTION3D_NAMES: tuple[str, ...] = (
    "Shoulder1", "Shoulder2", "ShoulderCenter", "Spine", "Hip1", "Hip2", "HipCenter",
    "Elbow1", "Elbow2", "Wrist1", "Wrist2", "Hand1", "Hand2",
    "Knee1", "Knee2", "Ankle1", "Ankle2", "Foot1", "Foot2", "Head",
)  # fmt: skip
MSR_ACTION3D = JointSet(
    "msr_action3d",
    MSR_ACTION3D_NAMES,
    {
        "ShoulderCenter": "SpineShoulder", "Spine": "SpineMid", "HipCenter": "SpineBase", "Head": "Head",
        "Shoulder1": "ShoulderLeft", "Elbow1": "ElbowLeft", "Wrist1": "WristLeft", "Hand1": "HandLeft",
        "Shoulder2": "ShoulderRight", "Elbow2": "ElbowRight", "Wrist2": "WristRight", "Hand2": "HandRight",
        "Hip1": "HipLeft", "Knee1": "KneeLeft", "Ankle1": "AnkleLeft", "Foot1": "FootLeft",
        "Hip2": "HipRight", "Knee2": "KneeRight", "Ankle2": "AnkleRight", "Foot2": "FootRight",
    },
)  # fmt: skip

#: BlazePose / MediaPipe Pose 33 landmarks, in model order.
BLAZEPOSE_NAMES: tuple[str, ...] = (
    "Nose", "Left_eye_inner", "Left_eye", "Left_eye_outer", "Right_eye_inner", "Right_eye",
    "Right_eye_outer", "Left_ear", "Right_ear", "Mouth_left", "Mouth_right",
    "Left_shoulder", "Right_shoulder", "Left_elbow", "Right_elbow", "Left_wrist", "Right_wrist",
    "Left_pinky", "Right_pinky", "Left_index", "Right_index", "Left_thumb", "Right_thumb",
    "Left_hip", "Right_hip", "Left_knee", "Right_knee", "Left_ankle", "Right_ankle",
    "Left_heel", "Right_heel", "Left_foot_index", "Right_foot_index",
)  # fmt: skip
BLAZEPOSE = JointSet(
    "blazepose",
    BLAZEPOSE_NAMES,
    {
        "Nose": "Head",
        "Left_shoulder": "ShoulderLeft", "Right_shoulder": "ShoulderRight",
        "Left_elbow": "ElbowLeft", "Right_elbow": "ElbowRight",
        "Left_wrist": "WristLeft", "Right_wrist": "WristRight",
        "Left_index": "HandTipLeft", "Right_index": "HandTipRight",
        "Left_thumb": "ThumbLeft", "Right_thumb": "ThumbRight",
        "Left_hip": "HipLeft", "Right_hip": "HipRight",
        "Left_knee": "KneeLeft", "Right_knee": "KneeRight",
        "Left_ankle": "AnkleLeft", "Right_ankle": "AnkleRight",
        "Left_foot_index": "FootLeft", "Right_foot_index": "FootRight",
    },
)  # fmt: skip

#: KERAAL's Vicon (ART) rigid targets, ids 0..16 in file order (the dataset's readme_files_format.txt).
#: Targets sit on body segments, not on joint centres: "Right Arm" is the upper arm, "Right Forearm" the
#: forearm. Only the shoulder, hand, hip and head targets stand in for joints directly; arm angles from
#: Vicon are computed from the segment targets by the evaluation code, which knows that.
KERAAL_VICON_NAMES: tuple[str, ...] = (
    "RightForearm", "LeftForearm", "RightArm", "LeftArm", "Chest", "RightThigh", "LeftThigh",
    "RightShoulder", "LeftShoulder", "RightHand", "LeftHand", "RightFoot", "LeftFoot", "Hips", "Head",
    "RightTibia", "LeftTibia",
)  # fmt: skip
KERAAL_VICON = JointSet(
    "keraal_vicon",
    KERAAL_VICON_NAMES,
    {
        "RightShoulder": "ShoulderRight", "LeftShoulder": "ShoulderLeft",
        "RightHand": "HandRight", "LeftHand": "HandLeft",
        "Chest": "SpineShoulder", "Hips": "SpineBase", "Head": "Head",
        "RightFoot": "FootRight", "LeftFoot": "FootLeft",
    },
)  # fmt: skip

#: NiTE2's 15 joints (NiteJointType 0..14, OpenNI2/NiTE2's user tracker). NiTE's "hand" is the end of the
#: forearm at the palm: mapped to Hand, which the VA uses when a set has no wrist. No spine base: the VA
#: takes the body's axis from mid-shoulders over mid-hips, as for BlazePose.
NITE2_NAMES: tuple[str, ...] = (
    "HEAD", "NECK", "LEFT_SHOULDER", "RIGHT_SHOULDER", "LEFT_ELBOW", "RIGHT_ELBOW", "LEFT_HAND", "RIGHT_HAND",
    "TORSO", "LEFT_HIP", "RIGHT_HIP", "LEFT_KNEE", "RIGHT_KNEE", "LEFT_FOOT", "RIGHT_FOOT",
)  # fmt: skip
NITE2 = JointSet(
    "nite2",
    NITE2_NAMES,
    {
        "HEAD": "Head", "NECK": "Neck", "TORSO": "SpineMid",
        "LEFT_SHOULDER": "ShoulderLeft", "RIGHT_SHOULDER": "ShoulderRight",
        "LEFT_ELBOW": "ElbowLeft", "RIGHT_ELBOW": "ElbowRight", "LEFT_HAND": "HandLeft", "RIGHT_HAND": "HandRight",
        "LEFT_HIP": "HipLeft", "RIGHT_HIP": "HipRight", "LEFT_KNEE": "KneeLeft", "RIGHT_KNEE": "KneeRight",
        "LEFT_FOOT": "FootLeft", "RIGHT_FOOT": "FootRight",
    },
)  # fmt: skip

JOINT_SETS: dict[str, JointSet] = {
    js.name: js for js in (CANONICAL, KINECT_V2, KINECT_V1, MSR_ACTION3D, BLAZEPOSE, KERAAL_VICON, NITE2)
}


def _check_shapes(positions: FloatArray, confidence: FloatArray, joint_set: JointSet, lead: int) -> None:
    if positions.ndim != lead + 2 or positions.shape[-2:] != (len(joint_set), 3):
        raise ValueError(
            f"positions must have shape {'(T, ' if lead else '('}{len(joint_set)}, 3) for joint set "
            f"{joint_set.name}, got {positions.shape}"
        )
    if confidence.shape != positions.shape[:-1]:
        raise ValueError(f"confidence must have shape {positions.shape[:-1]}, got {confidence.shape}")


@dataclass(frozen=True)
class Skeleton:
    """One frame: ``positions`` (J, 3) metres, ``confidence`` (J,) in [0, 1], at ``timestamp`` seconds."""

    timestamp: float
    positions: FloatArray
    confidence: FloatArray
    joint_set: JointSet

    def __post_init__(self) -> None:
        _check_shapes(self.positions, self.confidence, self.joint_set, lead=0)

    def joint(self, name: str) -> FloatArray:
        """Position of canonical joint ``name`` (NaN where the set lacks it or it is missing)."""
        if not self.joint_set.has(name):
            return np.full(3, np.nan)
        row: FloatArray = self.positions[self.joint_set.index(name)]
        return row

    def joint_confidence(self, name: str) -> float:
        if not self.joint_set.has(name):
            return 0.0
        return float(self.confidence[self.joint_set.index(name)])

    @property
    def tracked(self) -> bool:
        """True if any joint is usable (finite and confident)."""
        return bool(np.any(usable(self.positions, self.confidence)))


@dataclass(frozen=True)
class SkeletonSequence:
    """A recording: ``timestamps`` (T,), ``positions`` (T, J, 3), ``confidence`` (T, J)."""

    timestamps: FloatArray
    positions: FloatArray
    confidence: FloatArray
    joint_set: JointSet
    source: str = ""

    def __post_init__(self) -> None:
        _check_shapes(self.positions, self.confidence, self.joint_set, lead=1)
        if self.timestamps.shape != self.positions.shape[:1]:
            raise ValueError(f"timestamps must have shape ({self.positions.shape[0]},)")

    def __len__(self) -> int:
        return int(self.timestamps.shape[0])

    def __getitem__(self, i: int) -> Skeleton:
        return Skeleton(float(self.timestamps[i]), self.positions[i], self.confidence[i], self.joint_set)

    def __iter__(self):  # type: ignore[no-untyped-def]
        for i in range(len(self)):
            yield self[i]

    def joint(self, name: str) -> FloatArray:
        """Positions (T, 3) of canonical joint ``name``; NaN where the set lacks it."""
        if not self.joint_set.has(name):
            return np.full((len(self), 3), np.nan)
        return self.positions[:, self.joint_set.index(name)]

    def joint_confidence(self, name: str) -> FloatArray:
        if not self.joint_set.has(name):
            return np.zeros(len(self))
        return self.confidence[:, self.joint_set.index(name)]

    @property
    def duration(self) -> float:
        return float(self.timestamps[-1] - self.timestamps[0]) if len(self) > 1 else 0.0

    def slice(self, start: int, stop: int) -> SkeletonSequence:
        return SkeletonSequence(
            self.timestamps[start:stop],
            self.positions[start:stop],
            self.confidence[start:stop],
            self.joint_set,
            self.source,
        )

    @classmethod
    def from_frames(cls, frames: Sequence[Skeleton], source: str = "") -> SkeletonSequence:
        if not frames:
            raise ValueError("no frames")
        js = frames[0].joint_set
        if any(f.joint_set != js for f in frames):
            raise ValueError("frames use different joint sets")
        return cls(
            np.array([f.timestamp for f in frames], dtype=np.float64),
            np.stack([f.positions for f in frames]).astype(np.float64),
            np.stack([f.confidence for f in frames]).astype(np.float64),
            js,
            source,
        )


def usable(positions: FloatArray, confidence: FloatArray) -> NDArray[np.bool_]:
    """Which joints may be used: confidence above zero and a finite, non-zero position.

    An all-zero position is how the Kinect SDK and the datasets write "not tracked"; it is never a pose.
    Works on any leading shape: positions (..., 3), confidence (...).
    """
    finite = np.all(np.isfinite(positions), axis=-1)
    nonzero = np.any(positions != 0.0, axis=-1)
    valid: NDArray[np.bool_] = finite & nonzero & (confidence > 0.0)
    return valid


def to_canonical(seq: SkeletonSequence) -> SkeletonSequence:
    """The same recording re-indexed onto :data:`CANONICAL` (absent joints NaN with confidence 0)."""
    t = len(seq)
    pos = np.full((t, len(CANONICAL_JOINTS), 3), np.nan)
    conf = np.zeros((t, len(CANONICAL_JOINTS)))
    for k, name in enumerate(CANONICAL_JOINTS):
        if seq.joint_set.has(name):
            i = seq.joint_set.index(name)
            pos[:, k] = seq.positions[:, i]
            conf[:, k] = seq.confidence[:, i]
    return SkeletonSequence(seq.timestamps.copy(), pos, conf, CANONICAL, seq.source)

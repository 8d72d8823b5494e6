"""What the live view is told about one frame, as one fixed-size record of float64s.

The pipeline hands the view a record per frame through a pipe (:mod:`telearm.view.handoff`); a record of fixed
size needs no framing, and one no larger than the pipe's atomic write size is either written whole or not at
all, so a full pipe drops a frame and never tears one. The layout (joint set, channels, servos, robot file)
is told to the view once, at start.
"""

from __future__ import annotations

import json
import select
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.pipeline import HOLDING, IDLE, RESTING, TRACKING, FrameResult
from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, JOINT_SETS, JointSet, Skeleton

FloatArray = NDArray[np.float64]

#: Servo states as numbers in a record, and back.
STATE_CODES = {TRACKING: 0.0, HOLDING: 1.0, RESTING: 2.0, IDLE: 3.0}
STATE_NAMES = {int(v): k for k, v in STATE_CODES.items()}
#: Writes up to this many bytes to a pipe are atomic (POSIX PIPE_BUF is at least 512; Linux's is 4096).
ATOMIC_WRITE = getattr(select, "PIPE_BUF", 512)

#: The bones drawn for an operator, as canonical joint pairs; a joint set draws those it has both ends of.
BONES: tuple[tuple[str, str], ...] = (
    ("SpineBase", "SpineMid"), ("SpineMid", "SpineShoulder"), ("SpineShoulder", "Neck"), ("Neck", "Head"),
    ("SpineShoulder", "ShoulderLeft"), ("SpineShoulder", "ShoulderRight"),
    ("ShoulderLeft", "ElbowLeft"), ("ElbowLeft", "WristLeft"), ("WristLeft", "HandLeft"),
    ("ShoulderRight", "ElbowRight"), ("ElbowRight", "WristRight"), ("WristRight", "HandRight"),
    ("SpineBase", "HipLeft"), ("HipLeft", "KneeLeft"), ("KneeLeft", "AnkleLeft"), ("AnkleLeft", "FootLeft"),
    ("SpineBase", "HipRight"), ("HipRight", "KneeRight"), ("KneeRight", "AnkleRight"), ("AnkleRight", "FootRight"),
    ("ShoulderLeft", "HipLeft"), ("ShoulderRight", "HipRight"),  # where a set has no spine (BlazePose, NiTE)
)  # fmt: skip
#: Which bones belong to which arm (coloured by that arm's state).
ARM_BONES = {
    "right": {("ShoulderRight", "ElbowRight"), ("ElbowRight", "WristRight"), ("WristRight", "HandRight")},
    "left": {("ShoulderLeft", "ElbowLeft"), ("ElbowLeft", "WristLeft"), ("WristLeft", "HandLeft")},
}


@dataclass(frozen=True)
class ViewLayout:
    """What every record holds: the operator's joint set, the pipeline's channels, the robot's servos."""

    joint_set: str
    channels: tuple[str, ...]
    servo_ids: tuple[int, ...]
    robot_file: str
    servo_names: tuple[str, ...] = ()

    @property
    def joints(self) -> JointSet:
        return JOINT_SETS[self.joint_set]

    @property
    def size(self) -> int:
        """Floats per record: time, positions and confidence per joint, raw and filtered per channel,
        sent angle and state per servo."""
        return 1 + 4 * len(self.joints) + 2 * len(self.channels) + 2 * len(self.servo_ids)

    @property
    def nbytes(self) -> int:
        return 8 * self.size

    def to_json(self) -> str:
        return json.dumps(
            {"joint_set": self.joint_set, "channels": list(self.channels), "servo_ids": list(self.servo_ids),
             "robot_file": self.robot_file, "servo_names": list(self.servo_names)}
        )  # fmt: skip

    @classmethod
    def from_json(cls, text: str) -> ViewLayout:
        d: dict[str, Any] = json.loads(text)
        if d["joint_set"] not in JOINT_SETS:
            raise ValueError(f"view layout: unknown joint set {d['joint_set']!r}")
        return cls(
            d["joint_set"], tuple(d["channels"]), tuple(int(i) for i in d["servo_ids"]), d["robot_file"],
            tuple(d.get("servo_names", ())),
        )  # fmt: skip

    def bones(self) -> list[tuple[int, int, str | None]]:
        """(joint index, joint index, arm side or None) of each bone this joint set can draw."""
        js = self.joints
        out = []
        for a, b in BONES:
            if a.startswith("Shoulder") and b.startswith("Hip") and js.has("SpineBase"):
                continue  # the torso's sides are for sets without a spine
            if js.has(a) and js.has(b):
                side = next((s for s, bones in ARM_BONES.items() if (a, b) in bones), None)
                out.append((js.index(a), js.index(b), side))
        return out


@dataclass(frozen=True)
class ViewFrame:
    """One frame as the view sees it."""

    t: float
    positions: FloatArray  # (J, 3) metres, the sensor's frame
    confidence: FloatArray  # (J,)
    raw: FloatArray  # (K,) degrees
    filtered: FloatArray  # (K,) degrees
    servo: FloatArray  # (S,) degrees sent, NaN: nothing sent
    states: tuple[str, ...]  # (S,) tracking / holding / resting / idle


def encode(
    t: float,
    positions: FloatArray,
    confidence: FloatArray,
    raw: FloatArray,
    filtered: FloatArray,
    servo: FloatArray,
    states: tuple[str, ...],
) -> bytes:
    """One record (see :class:`ViewLayout` for the order)."""
    codes = np.fromiter((STATE_CODES.get(s, 3.0) for s in states), dtype=np.float64, count=len(states))
    return np.concatenate(([t], positions.ravel(), confidence, raw, filtered, servo, codes)).tobytes()


def decode(layout: ViewLayout, record: bytes | bytearray | memoryview) -> ViewFrame:
    """A record back into a frame; raises ValueError on a record of the wrong size."""
    if len(record) != layout.nbytes:
        raise ValueError(f"view record: expected {layout.nbytes} bytes, got {len(record)}")
    v = np.frombuffer(record, dtype=np.float64)
    j, k, s = len(layout.joints), len(layout.channels), len(layout.servo_ids)
    i = 1
    positions = v[i : i + 3 * j].reshape(j, 3)
    i += 3 * j
    confidence = v[i : i + j]
    i += j
    raw, filtered = v[i : i + k], v[i + k : i + 2 * k]
    i += 2 * k
    servo, codes = v[i : i + s], v[i + s : i + 2 * s]
    states = tuple(STATE_NAMES.get(int(c), IDLE) if np.isfinite(c) else IDLE for c in codes)
    return ViewFrame(float(v[0]), positions, confidence, raw, filtered, servo, states)


def canonical_index(layout: ViewLayout) -> dict[str, int]:
    """Canonical joint name -> column in the layout's joint set, for the joints the set has."""
    js = layout.joints
    return {name: js.index(name) for name in CANONICAL_JOINTS if js.has(name)}


class CanonicalRecords:
    """Fills one preallocated record per frame, the skeleton put on the canonical joints (a joint its set
    lacks is NaN with confidence 0): this runs in the loop, once per frame, so it allocates little."""

    def __init__(self, layout: ViewLayout) -> None:
        if layout.joint_set != CANONICAL.name:
            raise ValueError(f"canonical records need the canonical joint set, got {layout.joint_set!r}")
        self.layout = layout
        self._record = np.zeros(layout.size)
        self._j, self._k, self._s = len(layout.joints), len(layout.channels), len(layout.servo_ids)
        j = self._j
        self._positions = self._record[1 : 1 + 3 * j].reshape(j, 3)  # views into the record
        self._confidence = self._record[1 + 3 * j : 1 + 4 * j]
        self._columns: dict[str, tuple[NDArray[np.intp], NDArray[np.intp]] | None] = {}
        self._filled_for: str | None = None

    def _columns_of(self, joint_set: JointSet) -> tuple[NDArray[np.intp], NDArray[np.intp]] | None:
        """For ``joint_set``: the canonical columns it has and, in the same order, their index in the set
        (None: it is the canonical order itself)."""
        if joint_set.name not in self._columns:
            have = [(c, joint_set.index(n)) for c, n in enumerate(CANONICAL_JOINTS) if joint_set.has(n)]
            dst = np.array([c for c, _ in have], dtype=np.intp)
            src = np.array([i for _, i in have], dtype=np.intp)
            identity = len(joint_set) == len(CANONICAL_JOINTS) == len(have) and bool(np.all(src == dst))
            self._columns[joint_set.name] = None if identity else (dst, src)
        return self._columns[joint_set.name]

    def fill(self, skeleton: Skeleton, result: FrameResult) -> memoryview:
        """The record of one frame of the pipeline (a view of a buffer reused by the next call)."""
        return self.fill_values(
            skeleton, result.timestamp, result.raw.values, result.filtered, result.servo, result.states
        )

    def fill_values(
        self,
        skeleton: Skeleton,
        t: float,
        raw: FloatArray,
        filtered: FloatArray,
        servo: FloatArray,
        states: tuple[str, ...],
    ) -> memoryview:
        """The record of one frame from its parts (the operator station has no pipeline of its own)."""
        rec = self._record
        cols = self._columns_of(skeleton.joint_set)
        if cols is None:
            self._positions[:] = skeleton.positions
            self._confidence[:] = skeleton.confidence
            self._filled_for = None
        else:
            if self._filled_for != skeleton.joint_set.name:  # the joints this set lacks: NaN, confidence 0
                self._positions[:] = np.nan
                self._confidence[:] = 0.0
                self._filled_for = skeleton.joint_set.name
            dst, src = cols
            self._positions[dst] = skeleton.positions[src]
            self._confidence[dst] = skeleton.confidence[src]
        j, k, n = self._j, self._k, self._s
        rec[0] = t
        i = 1 + 4 * j
        rec[i : i + k] = raw
        rec[i + k : i + 2 * k] = filtered
        i += 2 * k
        rec[i : i + n] = servo
        rec[i + n : i + 2 * n] = [STATE_CODES.get(st, 3.0) for st in states]
        return rec.data.cast("B")

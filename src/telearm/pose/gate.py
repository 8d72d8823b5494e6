"""The tracking-failure gate: arm joints that no human arm could have produced get confidence 0.

Depth sensors lose track of an arm in ways that look like data: a wrist snaps onto the other hand or the
thigh, a skeleton mirrors itself while the person bends (MSR Action3D ``a13_s01_e03``: the left wrist
jumps 1.1 m between two frames at 15 frames/s), a forearm collapses to 4 cm for a frame (KERAAL CTK, frame 80).
The gate learns, per operator and online, the lengths of both upper arms and forearms and the shoulder width
from confident frames, and rejects (confidence 0) a joint

* whose segments break those lengths by more than ``length_tolerance`` (relative), or
* that moved faster than a human arm can: farther from its last accepted position than ``max_speed`` times the
  time since then, plus ``slack`` for sensor noise. The allowance grows while a joint stays rejected, so a real
  fast move is accepted again as soon as an arm could have made it.

A rejected joint makes the segments that use it unconfident, so the servos that depend on them hold (the
pipeline's safety rules). Which joint a broken length blames: both segments of an arm broken -> the elbow;
the forearm alone -> the wrist; the upper arm alone -> the shoulder if the shoulder width is broken too,
else the elbow; the shoulder width alone -> the shoulder farther from its half of the width around
SpineShoulder (both where there is none).

Learning: a length's reference is the median of its first ``warmup`` confident samples (or, seeded from an
operator file, the calibrated length from the first frame on), then an exponential average (``learn_rate`` a
frame) of accepted confident samples only, so a failure never teaches the gate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from telearm.pose.arm_pose import arm_joint_columns
from telearm.skeleton import JointSet, SkeletonSequence

FloatArray = NDArray[np.float64]

#: Lengths the gate learns, by index: right upper arm, right forearm, left upper arm, left forearm, shoulders.
LENGTHS: tuple[str, ...] = ("right.upper", "right.fore", "left.upper", "left.fore", "shoulder_width")
_JOINTS = ("ShoulderRight", "ElbowRight", "WristRight", "ShoulderLeft", "ElbowLeft", "WristLeft")
#: Peak speeds of a human arm (m/s) by joint: a shoulder 3, an elbow 6, a wrist 10 (Kinect-tracked throwing and
#: punching in MSR Action3D stay below these; hand speeds of elite pitchers reach about 20 at release, an
#: operator driving a robot does not throw).
DEFAULT_MAX_SPEED = (3.0, 6.0, 10.0)


@dataclass
class GateCounters:
    """Rejected joint-frames (by reason) and frames with any rejection."""

    rejected: int = 0
    rejected_speed: int = 0
    rejected_length: int = 0
    rejected_frames: int = 0
    per_joint: dict[str, int] = field(default_factory=lambda: dict.fromkeys(_JOINTS, 0))


class TrackingGate:
    """Streaming gate over the six arm joints of any joint set (module docstring)."""

    def __init__(
        self,
        max_speed: tuple[float, float, float] = DEFAULT_MAX_SPEED,
        slack: float = 0.05,
        length_tolerance: float = 0.35,
        warmup: int = 10,
        learn_rate: float = 0.02,
        seed: tuple[float, ...] | None = None,
    ) -> None:
        if len(max_speed) != 3 or min(max_speed) <= 0:
            raise ValueError("max_speed must be three positive speeds (shoulder, elbow, wrist) in m/s")
        if slack < 0 or not 0 < length_tolerance < 1 or warmup < 1 or not 0 < learn_rate <= 1:
            raise ValueError("need slack >= 0, 0 < length_tolerance < 1, warmup >= 1, 0 < learn_rate <= 1")
        self.max_speed = tuple(float(s) for s in max_speed) * 2
        self.slack = float(slack)
        self.length_tolerance = float(length_tolerance)
        self.warmup = int(warmup)
        self.learn_rate = float(learn_rate)
        self._seed: tuple[float, ...] | None = None
        if seed is not None:
            self.seed(seed)
        self.reset()

    def seed(self, lengths: tuple[float, ...]) -> None:
        """Start from known lengths (an operator file, :data:`LENGTHS` order, metres) instead of learning them
        from the first frames; every reset starts from them again. They are still refined as the gate learns."""
        values = tuple(float(v) for v in lengths)
        if len(values) != len(LENGTHS) or not all(math.isfinite(v) and v > 0 for v in values):
            raise ValueError(f"seed must be {len(LENGTHS)} positive lengths in metres ({', '.join(LENGTHS)})")
        self._seed = values
        self.reset()

    def reset(self) -> None:
        #: learned lengths (m), NaN until warmed up (or the seed's)
        self.reference = list(self._seed) if self._seed is not None else [math.nan] * len(LENGTHS)
        self._first: list[list[float]] = [[] for _ in LENGTHS]
        self._last: list[list[float] | None] = [None] * 6  # last accepted position per arm joint
        self._last_t = [-math.inf] * 6
        self.counters = GateCounters()
        self.last_rejected = 0  #: joints rejected in the last frame

    # -- one frame -------------------------------------------------------------------------------------

    def step(self, t: float, positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> FloatArray:
        """The frame's confidences ``(J,)`` with rejected arm joints set to 0 (a new array). ``t`` NaN: no
        speed test (no time known). Scalar work on six joints: plain floats beat numpy's per-call cost."""
        plan = _plan(joint_set)
        conf = np.array(confidence, dtype=np.float64)
        pos = np.asarray(positions, dtype=np.float64)
        rows = pos[plan.gather].tolist()
        cs = conf[plan.gather].tolist()
        p: list[list[float] | None] = [None] * 6
        for k in range(6):
            if plan.present[k] and _usable(rows[k], cs[k]):
                p[k] = rows[k]
        spine = rows[6] if plan.present[6] and _usable(rows[6], cs[6]) else None
        reject = [False] * 6
        by_speed = [False] * 6
        for k in range(6):
            pk, last = p[k], self._last[k]
            if pk is None or last is None or not math.isfinite(self._last_t[k]):
                continue
            if math.dist(pk, last) > self.max_speed[k] * max(t - self._last_t[k], 0.0) + self.slack:
                reject[k] = by_speed[k] = True
        lengths = self._lengths(p, reject)
        bad = [self._broken(i, v) for i, v in enumerate(lengths)]
        by_length = self._blame(bad, p, reject, spine)
        n = 0
        cols = plan.gather.tolist()
        for k in range(6):
            if (reject[k] or by_length[k]) and plan.present[k]:
                conf[cols[k]] = 0.0
                n += 1
                self.counters.per_joint[_JOINTS[k]] += 1
                if by_speed[k]:
                    self.counters.rejected_speed += 1
                else:
                    self.counters.rejected_length += 1
                cs[k] = 0.0
            elif p[k] is not None and t == t:  # NaN time: nothing to compare the next frame with
                self._last[k] = p[k]
                self._last_t[k] = t
        self.counters.rejected += n
        self.counters.rejected_frames += int(n > 0)
        self.last_rejected = n
        self._learn(lengths, bad, [plan.present[k] and cs[k] >= 1.0 for k in range(6)])
        return conf

    def run(self, seq: SkeletonSequence, *, fresh: bool = True) -> tuple[SkeletonSequence, NDArray[np.int64]]:
        """A whole recording from a fresh state: the gated recording and the joints rejected per frame
        (``fresh=False``: continuing from the last call's state, for a recording taken in chunks)."""
        if fresh:
            self.reset()
        conf = np.empty_like(seq.confidence)
        per_frame = np.zeros(len(seq), dtype=np.int64)
        for i in range(len(seq)):
            conf[i] = self.step(float(seq.timestamps[i]), seq.positions[i], seq.confidence[i], seq.joint_set)
            per_frame[i] = self.last_rejected
        gated = SkeletonSequence(seq.timestamps, seq.positions, conf, seq.joint_set, seq.source)
        return gated, per_frame

    # -- the parts ----------------------------------------------------------------------------------------

    @staticmethod
    def _lengths(p: list[list[float] | None], reject: list[bool]) -> list[float]:
        out = []
        for a, b in _PAIRS:
            pa, pb = p[a], p[b]
            out.append(math.dist(pa, pb) if pa is not None and pb is not None and not reject[a] and not reject[b]
                       else math.nan)  # fmt: skip
        return out

    def _broken(self, i: int, length: float) -> bool:
        ref = self.reference[i]
        return math.isfinite(ref) and math.isfinite(length) and abs(length / ref - 1.0) > self.length_tolerance

    def _blame(
        self, bad: list[bool], p: list[list[float] | None], reject: list[bool], spine: list[float] | None
    ) -> list[bool]:
        out = [False] * 6
        width_bad = bad[4]
        blamed_shoulders = self._width_blame(p, spine) if width_bad else (False, False)
        for arm, (s, e, w) in enumerate(((0, 1, 2), (3, 4, 5))):
            up, fore = bad[2 * arm], bad[2 * arm + 1]
            if up and fore:
                out[e] = True
            elif fore:
                out[w] = True
            elif up:
                out[s if width_bad else e] = True
        if width_bad:
            out[0] = out[0] or blamed_shoulders[0]
            out[3] = out[3] or blamed_shoulders[1]
        return [o and not r for o, r in zip(out, reject, strict=True)]

    def _width_blame(self, p: list[list[float] | None], spine: list[float] | None) -> tuple[bool, bool]:
        """Which shoulder a broken width blames: the one farther from half the width around SpineShoulder."""
        right, left = p[0], p[3]
        if spine is not None and right is not None and left is not None:
            half = 0.5 * self.reference[4]
            err_r, err_l = abs(math.dist(right, spine) - half), abs(math.dist(left, spine) - half)
            return (err_r >= err_l, err_l > err_r)
        return (True, True)

    def _learn(self, lengths: list[float], bad: list[bool], confident: list[bool]) -> None:
        for i, (a, b) in enumerate(_PAIRS):
            v = lengths[i]
            if not (math.isfinite(v) and v > 0 and confident[a] and confident[b]) or bad[i]:
                continue
            if math.isfinite(self.reference[i]):
                self.reference[i] += self.learn_rate * (v - self.reference[i])
            else:
                first = self._first[i]
                first.append(v)
                if len(first) >= self.warmup:
                    self.reference[i] = float(np.median(first))


#: Joint pairs of the learned lengths, among the six arm joints (``LENGTHS`` order).
_PAIRS = ((0, 1), (1, 2), (3, 4), (4, 5), (0, 3))


def _usable(p: list[float], c: float) -> bool:
    """``skeleton.usable`` for one joint, on floats."""
    return c > 0.0 and all(math.isfinite(v) for v in p) and any(v != 0.0 for v in p)


@dataclass(frozen=True)
class _Plan:
    gather: NDArray[np.intp]  # the six arm joints and SpineShoulder (column 0 where absent)
    present: tuple[bool, ...]


_PLANS: dict[JointSet, _Plan] = {}


def _plan(joint_set: JointSet) -> _Plan:
    plan = _PLANS.get(joint_set)
    if plan is None:
        cols = [
            *arm_joint_columns(joint_set),
            joint_set.index("SpineShoulder") if joint_set.has("SpineShoulder") else None,
        ]
        plan = _Plan(np.array([c or 0 for c in cols], dtype=np.intp), tuple(c is not None for c in cols))
        _PLANS[joint_set] = plan
    return plan

"""The paper's Vectorization Algorithm (VA), as published (Waddell et al., Sections III.A and IV.A).

For each arm:

* the arm vector is ``elbow - shoulder``, the forearm vector ``wrist - elbow``, both expressed in the body's
  own frame: the body's rotation, estimated from the torso, is removed first ("Rotate(X, Y, Z) ... the
  rotation of the joint is compensated and eliminated by an equal and opposite -x degrees");
* Alpha (servo 1) is ``angleBetween(armYZ, axis)`` with ``armYZ = PVector(y, z)`` and ``axis = PVector(0, 100)``;
* Beta (servo 2) is ``angleBetween(armXY, axis)`` with ``armXY = PVector(x, y)``;
* Gamma (servo 3, the shoulder's third servo) and Delta (servo 4, the elbow) apply "the exact same method" to
  the forearm, in the XZ and YZ planes: ``PVector(x, z)`` and ``PVector(y, z)`` against the same axis.

Processing's ``PVector.angleBetween`` is the unsigned angle ``acos(a.b / |a||b|)`` in [0, 180] degrees, so the
paper's angles fold at 0 and 180 (where the paper's conclusion says noise peaks), and the left and right arms
give the same angles for mirrored poses without any mirroring step. Every reading we had to choose is
written down, with its reason, in docs/paper.md.

Body frame (Kinect convention, person facing the sensor): x from the left shoulder to the right shoulder,
y from the spine base up the spine, z = x cross y (away from the sensor). For a person squarely facing the
sensor this is the camera's own frame, so the compensation changes nothing there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from telearm.angles import PAPER_CHANNELS
from telearm.skeleton import JointSet, usable
from telearm.vectorize.base import Vectorizer

FloatArray = NDArray[np.float64]

#: Processing's ``new PVector(0, 100)``: the fixed virtual vector pinned to the joint (paper, Section 1).
PAPER_AXIS = np.array([0.0, 100.0])


def angle_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Processing's ``PVector.angleBetween`` in degrees, for 2-D vectors on the last axis.

    NaN where either vector has zero length (Processing returns 0 there, which would be a real-looking angle;
    we refuse to invent one).
    """
    dot = a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]
    norms = np.sqrt((a[..., 0] ** 2 + a[..., 1] ** 2) * (b[..., 0] ** 2 + b[..., 1] ** 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.where(norms > 0.0, dot / norms, np.nan)
    deg: FloatArray = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return deg


def _unit(v: FloatArray) -> FloatArray:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-9, v / n, np.nan)


def body_rotation(
    shoulder_left: FloatArray, shoulder_right: FloatArray, spine_top: FloatArray, spine_base: FloatArray
) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` whose columns are the body's axes in sensor coordinates.

    ``R.T @ v`` expresses a sensor-frame vector in the body's frame: that is the paper's "equal and opposite"
    rotation. (The paper computes it with quaternions; a rotation matrix is the same rotation.)
    """
    x = _unit(shoulder_right - shoulder_left)
    up = spine_top - spine_base
    y = _unit(up - np.sum(up * x, axis=-1, keepdims=True) * x)
    z = np.stack(
        [
            x[..., 1] * y[..., 2] - x[..., 2] * y[..., 1],
            x[..., 2] * y[..., 0] - x[..., 0] * y[..., 2],
            x[..., 0] * y[..., 1] - x[..., 1] * y[..., 0],
        ],
        axis=-1,
    )  # x cross y, without np.cross's per-call overhead on one frame
    return np.stack([x, y, z], axis=-1)


@dataclass(frozen=True)
class PaperVectorizer(Vectorizer):
    """Alpha, Beta, Gamma, Delta for both arms, exactly as the paper computes them.

    ``compensate_rotation`` (default True, as in the paper) removes the body's rotation first; turning it off
    gives the raw sensor-frame projections, useful to show what the compensation buys.

    ``geometric_confidence`` (default False: the paper's VA, confidences = the joints' tracking state) also
    multiplies each channel's confidence by its geometric precision weight
    ``w = clip((L_proj / L) ** 2, geometric_floor, 1)``: ``L_proj`` is the length of the 2-D projection the
    angle is measured on, ``L`` the segment's 3-D length. A joint error ``sigma`` across the projection moves
    the angle by about ``sigma / L_proj`` radians, so the angle's variance grows as ``1 / L_proj ** 2``; with
    the filters' ``R = r / confidence`` this weight is inverse-variance weighting, normalised so that a
    segment lying in its plane keeps its tracking confidence. The angles themselves are unchanged.
    The floor (default 0.02, ``L_proj / L`` about 0.14: 4 cm of a 28 cm forearm) keeps every finite angle's
    confidence above 0, which the pipeline reads as "valid", and stops where ``sigma / L_proj`` stops being a
    small angle for Kinect-sized joint noise (1-3 cm): below it the angle is close to random, and a smaller
    weight would only make the filters' covariance (and their recovery time) grow without bound.
    Off by default, and not only to keep the paper's VA: on real arm motion a short projection also makes
    the true angle move faster (the same ``1 / L_proj``), so a smaller weight with an unchanged process noise
    mostly adds lag exactly where the angle moves most. ``bench/filters.py --vectorizer paper-geo`` scores
    filters on this input (docs/filters.md).
    """

    compensate_rotation: bool = True
    geometric_confidence: bool = False
    geometric_floor: float = 0.02

    channels: tuple[str, ...] = PAPER_CHANNELS

    @property
    def inputs(self) -> tuple[str, ...]:  # type: ignore[override]
        return _GATHER + tuple(_FALLBACK.values())

    def __post_init__(self) -> None:
        if not 0.0 < self.geometric_floor <= 1.0:
            raise ValueError(f"geometric_floor must be in (0, 1], got {self.geometric_floor}")

    def compute(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray]:
        first, second, segs, c = self._projections(positions, confidence, joint_set)
        values = angle_between(np.stack([first, second], axis=-1), PAPER_AXIS)
        if self.geometric_confidence:
            c = c * np.clip(_ratio2(first, second, segs), self.geometric_floor, 1.0)
        bad = ~np.isfinite(values)
        return np.where(bad, np.nan, values), np.where(bad, 0.0, c)

    def projection_ratios(self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> FloatArray:
        """``L_proj / L`` per channel: how much of its segment each angle's 2-D projection keeps (0..1; NaN where
        the segment is missing). Near 0 the angle is undefined (Gamma with the forearm hanging straight down):
        any joint error turns it anywhere, which is why ground truth is scored only where this is large."""
        vec, _ = self.projection_vectors(positions, confidence, joint_set)
        return np.hypot(vec[..., 0], vec[..., 1])

    def projection_vectors(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray]:
        """Per channel the 2-D vector its angle is measured on, divided by its segment's 3-D length, (..., 8, 2),
        and the channel's confidence: ``angle_between(v, PAPER_AXIS)`` of it is ``compute``'s angle. Unlike the
        angle it is continuous where the projection passes through zero (the angle flips there by up to 180
        degrees) and at the folds, so it can be smoothed there; NaN where the segment is missing."""
        first, second, segs, c = self._projections(positions, confidence, joint_set)
        length = np.sqrt(np.einsum("...si,...si->...s", segs, segs))[..., _CHANNEL_SEG]
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.stack([first, second], axis=-1) / length[..., None]
        bad = ~np.isfinite(v).all(axis=-1)
        return np.where(bad[..., None], np.nan, v), np.where(bad, 0.0, c)

    def _projections(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Per channel the two components its angle is measured on, the segments (body frame) and the
        channel's tracking confidence."""
        plan = _plan(joint_set)
        pos = np.asarray(positions, dtype=np.float64)[..., plan.columns, :]
        conf = np.asarray(confidence, dtype=np.float64)[..., plan.columns]
        conf = np.where(usable(pos, conf) & plan.present, conf, 0.0)
        pos = np.where(conf[..., None] > 0.0, pos, np.nan)

        sl, sr = pos[..., _SL, :], pos[..., _SR, :]
        torso = np.minimum(conf[..., _SL], conf[..., _SR])
        if self.compensate_rotation:
            if plan.has_spine:
                top, base = pos[..., _TOP, :], pos[..., _BASE, :]
                torso = np.minimum(torso, np.minimum(conf[..., _TOP], conf[..., _BASE]))
            else:
                # Sets without a spine (BlazePose): mid-shoulders over mid-hips is the same torso axis.
                top = 0.5 * (sl + sr)
                base = 0.5 * (pos[..., _HL, :] + pos[..., _HR, :])
                torso = np.minimum(torso, np.minimum(conf[..., _HL], conf[..., _HR]))
            to_body = np.swapaxes(body_rotation(sl, sr, top, base), -1, -2)
            # Arm and forearm vectors of both arms, (..., 4, 3), expressed in the body frame.
            segs = pos[..., _SEG_END, :] - pos[..., _SEG_START, :]
            segs = np.einsum("...ij,...sj->...si", to_body, segs)
        else:
            torso = np.ones_like(torso)
            segs = pos[..., _SEG_END, :] - pos[..., _SEG_START, :]
        x, y, z = segs[..., 0], segs[..., 1], segs[..., 2]
        # Per segment: arm -> (alpha: (y, z), beta: (x, y)); forearm -> (gamma: (x, z), delta: (y, z)).
        first = np.stack(
            [y[..., 0], x[..., 0], x[..., 1], y[..., 1], y[..., 2], x[..., 2], x[..., 3], y[..., 3]], -1
        )
        second = np.stack(
            [z[..., 0], y[..., 0], z[..., 1], z[..., 1], z[..., 2], y[..., 2], z[..., 3], z[..., 3]], -1
        )
        seg_conf = np.minimum(conf[..., _SEG_START], conf[..., _SEG_END])
        seg_conf = np.minimum(seg_conf, torso[..., None])
        return first, second, segs, seg_conf[..., _CHANNEL_SEG]


def _ratio2(first: FloatArray, second: FloatArray, segs: FloatArray) -> FloatArray:
    """``(L_proj / L) ** 2`` per channel; NaN where the segment is missing."""
    proj2 = first * first + second * second
    seg2 = np.einsum("...si,...si->...s", segs, segs)[..., _CHANNEL_SEG]
    with np.errstate(invalid="ignore", divide="ignore"):
        return proj2 / seg2  # type: ignore[no-any-return]


# Joint columns gathered per frame, in this order (absent joints are gathered as column 0 and masked).
_GATHER = ("ShoulderLeft", "ShoulderRight", "SpineShoulder", "SpineBase", "HipLeft", "HipRight",
           "ElbowRight", "WristRight", "ElbowLeft", "WristLeft")  # fmt: skip
_FALLBACK = {"WristRight": "HandRight", "WristLeft": "HandLeft"}
_SL, _SR, _TOP, _BASE, _HL, _HR, _ER, _WR, _EL, _WL = range(len(_GATHER))
# Segments: right arm, right forearm, left arm, left forearm (start joint -> end joint).
_SEG_START = np.array([_SR, _ER, _SL, _EL])
_SEG_END = np.array([_ER, _WR, _EL, _WL])
# Which segment each output channel comes from (right alpha, beta, gamma, delta, left ...).
_CHANNEL_SEG = np.array([0, 0, 1, 1, 2, 2, 3, 3])


@dataclass(frozen=True)
class _Plan:
    columns: NDArray[np.intp]
    present: NDArray[np.bool_]
    has_spine: bool


_PLANS: dict[JointSet, _Plan] = {}


def _plan(joint_set: JointSet) -> _Plan:
    """Where this joint set keeps the joints the VA needs, computed once per joint set."""
    plan = _PLANS.get(joint_set)
    if plan is None:
        # Sets with hand markers but no wrist (mocap: KERAAL Vicon, DHP19) end the forearm at the hand.
        names = [_FALLBACK[j] if not joint_set.has(j) and j in _FALLBACK else j for j in _GATHER]
        present = np.array([joint_set.has(j) for j in names])
        columns = np.array([joint_set.index(j) if joint_set.has(j) else 0 for j in names], dtype=np.intp)
        plan = _Plan(columns, present, joint_set.has("SpineShoulder") and joint_set.has("SpineBase"))
        _PLANS[joint_set] = plan
    return plan

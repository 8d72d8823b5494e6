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

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.angles import PAPER_CHANNELS
from telearm.elementwise import ARRAYS, FLOATS, NAN3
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
        if np.ndim(positions) == 2 and not self.geometric_confidence:
            return self._compute_frame(positions, confidence, joint_set)
        first_k, second_k, segs_k, c_k = self._kernel_on_arrays(positions, confidence, joint_set)
        cos = _cos_to_axis(ARRAYS, first_k, second_k)
        with np.errstate(invalid="ignore"):
            values: FloatArray = np.degrees(np.arccos(cos))
        c = np.stack(c_k, axis=-1)
        if self.geometric_confidence:
            first, second, segs = _stack(first_k, second_k, segs_k)
            c = c * np.clip(_ratio2(first, second, segs), self.geometric_floor, 1.0)
        bad = ~np.isfinite(values)
        return np.where(bad, np.nan, values), np.where(bad, 0.0, c)

    def _compute_frame(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray]:
        """``compute`` of one frame (J, 3): the same kernel (:func:`_va_kernel`) on Python floats, and one
        numpy call for the eight arc cosines (numpy's differ from ``math.acos`` in the last bit: this keeps live
        and batch bit-identical)."""
        plan = _plan(joint_set)
        rows = np.asarray(positions, dtype=np.float64)[plan.columns].tolist()
        cs = np.asarray(confidence, dtype=np.float64)[plan.columns].tolist()
        isfinite = math.isfinite
        joints: list[tuple[float, float, float]] = []
        conf: list[float] = []
        for (x, y, z), c, here in zip(rows, cs, plan.present_list, strict=True):
            # skeleton.usable, on floats: confident, finite, not all zero
            if (
                here
                and c > 0.0
                and isfinite(x)
                and isfinite(y)
                and isfinite(z)
                and (x != 0.0 or y != 0.0 or z != 0.0)
            ):
                joints.append((x, y, z))
                conf.append(c)
            else:
                joints.append(NAN3)
                conf.append(0.0)
        first, second, _, chan_conf = _va_kernel(FLOATS, joints, conf, plan.has_spine, self.compensate_rotation)
        # In place on one array: the cosines are clipped to [-1, 1] or NaN (a zero-length projection), so each
        # arc cosine is finite or NaN, and NaN raises no floating-point flag.
        values = np.array(_cos_to_axis(FLOATS, first, second))
        np.arccos(values, out=values)
        np.degrees(values, out=values)
        return values, np.array([c if v == v else 0.0 for v, c in zip(values.tolist(), chan_conf, strict=True)])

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
        """Per channel (..., 8) the two components its angle is measured on, the segments (..., 4, 3) in the
        body frame, and the channel's tracking confidence (..., 8)."""
        first, second, segs, c = self._kernel_on_arrays(positions, confidence, joint_set)
        return (*_stack(first, second, segs), np.stack(c, axis=-1))

    def _kernel_on_arrays(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[list[Any], list[Any], list[tuple[Any, Any, Any]], list[Any]]:
        """:func:`_va_kernel` on arrays over the leading axes (a recording: one array per component)."""
        plan = _plan(joint_set)
        pos = np.asarray(positions, dtype=np.float64)[..., plan.columns, :]
        conf = np.asarray(confidence, dtype=np.float64)[..., plan.columns]
        conf = np.where(usable(pos, conf) & plan.present, conf, 0.0)
        pos = np.where(conf[..., None] > 0.0, pos, np.nan)
        joints = [(pos[..., k, 0], pos[..., k, 1], pos[..., k, 2]) for k in range(len(_GATHER))]
        cols = [conf[..., k] for k in range(len(_GATHER))]
        return _va_kernel(ARRAYS, joints, cols, plan.has_spine, self.compensate_rotation)


def _stack(first: list[Any], second: list[Any], segs: list[tuple[Any, Any, Any]]) -> tuple[
    FloatArray, FloatArray, FloatArray
]:  # fmt: skip
    """The kernel's per-channel arrays as (..., 8), (..., 8) and the segments as (..., 4, 3)."""
    return (
        np.stack(first, axis=-1),
        np.stack(second, axis=-1),
        np.stack([np.stack(v, axis=-1) for v in segs], axis=-2),
    )


def _va_kernel(ops: Any, joints: list[Any], conf: list[Any], has_spine: bool, compensate: bool) -> tuple[
    list[Any], list[Any], list[tuple[Any, Any, Any]], list[Any]
]:  # fmt: skip
    """The VA, written once for one frame (Python floats, ``ops = FLOATS``) or a recording (arrays over its
    frames, ``ARRAYS``): per channel the two components its angle is measured on, the four segments in the
    body frame, and per channel its confidence.

    ``joints`` are the :data:`_GATHER` joints as (x, y, z) components, NaN where missing, ``conf`` their
    confidences (0 where missing). Only ``+ - *`` and ``ops`` appear here, so both paths do the same
    operations in the same order."""
    sl, sr = joints[_SL], joints[_SR]
    mn = ops.minimum
    torso = mn(conf[_SL], conf[_SR])
    segs = []
    for a, b in ((_SR, _ER), (_ER, _WR), (_SL, _EL), (_EL, _WL)):
        (a0, a1, a2), (b0, b1, b2) = joints[a], joints[b]
        segs.append((b0 - a0, b1 - a1, b2 - a2))
    if compensate:
        if has_spine:
            top, base = joints[_TOP], joints[_BASE]
            torso = mn(torso, mn(conf[_TOP], conf[_BASE]))
        else:
            # Sets without a spine (BlazePose): mid-shoulders over mid-hips is the same torso axis.
            hl, hr = joints[_HL], joints[_HR]
            top = (0.5 * (sl[0] + sr[0]), 0.5 * (sl[1] + sr[1]), 0.5 * (sl[2] + sr[2]))
            base = (0.5 * (hl[0] + hr[0]), 0.5 * (hl[1] + hr[1]), 0.5 * (hl[2] + hr[2]))
            torso = mn(torso, mn(conf[_HL], conf[_HR]))
        # The body's axes (vectorize.paper.body_rotation): x along the shoulders, y the spine made orthogonal
        # to it, z = x cross y; each segment expressed in them is the paper's "equal and opposite" rotation.
        x0, x1, x2 = ops.unit(sr[0] - sl[0], sr[1] - sl[1], sr[2] - sl[2])
        u0, u1, u2 = top[0] - base[0], top[1] - base[1], top[2] - base[2]
        d = u0 * x0 + u1 * x1 + u2 * x2
        y0, y1, y2 = ops.unit(u0 - d * x0, u1 - d * x1, u2 - d * x2)
        z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
        segs = [
            (x0 * v0 + x1 * v1 + x2 * v2, y0 * v0 + y1 * v1 + y2 * v2, z0 * v0 + z1 * v1 + z2 * v2)
            for v0, v1, v2 in segs
        ]
    else:
        torso = 1.0 if not isinstance(torso, np.ndarray) else np.ones_like(torso)
    (ax, ay, az), (fx, fy, fz), (bx, by, bz), (gx, gy, gz) = segs
    # Per segment: arm -> (alpha: (y, z), beta: (x, y)); forearm -> (gamma: (x, z), delta: (y, z)).
    first = [ay, ax, fx, fy, by, bx, gx, gy]
    second = [az, ay, fz, fz, bz, by, gz, gz]
    seg_conf = [mn(mn(conf[a], conf[b]), torso) for a, b in ((_SR, _ER), (_ER, _WR), (_SL, _EL), (_EL, _WL))]
    return first, second, segs, [seg_conf[k] for k in _CHANNEL_SEG_LIST]


def _cos_to_axis(ops: Any, first: list[Any], second: list[Any]) -> Any:
    """Per channel the cosine of the angle between (first, second) and the paper's axis (0, 100), clipped to
    [-1, 1] (NaN for a zero-length projection): ``angle_between``'s arithmetic before its arc cosine."""
    b0, b1 = float(PAPER_AXIS[0]), float(PAPER_AXIS[1])
    bb = b0 * b0 + b1 * b1
    out = [
        ops.clip1(ops.ratio(a0 * b0 + a1 * b1, ops.sqrt((a0 * a0 + a1 * a1) * bb)))
        for a0, a1 in zip(first, second, strict=True)
    ]
    return np.stack(out, axis=-1) if isinstance(out[0], np.ndarray) else out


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
_CHANNEL_SEG_LIST: list[int] = _CHANNEL_SEG.tolist()


@dataclass(frozen=True)
class _Plan:
    columns: NDArray[np.intp]
    present: NDArray[np.bool_]
    has_spine: bool
    present_list: tuple[bool, ...] = ()


_PLANS: dict[JointSet, _Plan] = {}


def _plan(joint_set: JointSet) -> _Plan:
    """Where this joint set keeps the joints the VA needs, computed once per joint set."""
    plan = _PLANS.get(joint_set)
    if plan is None:
        # Sets with hand markers but no wrist (mocap: KERAAL Vicon, DHP19) end the forearm at the hand.
        names = [_FALLBACK[j] if not joint_set.has(j) and j in _FALLBACK else j for j in _GATHER]
        present = np.array([joint_set.has(j) for j in names])
        columns = np.array([joint_set.index(j) if joint_set.has(j) else 0 for j in names], dtype=np.intp)
        has_spine = joint_set.has("SpineShoulder") and joint_set.has("SpineBase")
        plan = _Plan(columns, present, has_spine, tuple(present.tolist()))
        _PLANS[joint_set] = plan
    return plan

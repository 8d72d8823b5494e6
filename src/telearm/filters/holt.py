"""The Kinect SDK's joint smoothing: Holt double exponential smoothing with jitter and deviation radii.

What ``NuiTransformSmooth`` does (Kinect for Windows SDK 1.x, ``NUI_TRANSFORM_SMOOTH_PARAMETERS``), as
described in the SDK's "Joint Filtering" page (learn.microsoft.com, Kinect 1.8, jj131024) and as written in
Microsoft's ``KinectJointFilter`` sample for the Kinect v2 SDK (``FilterDoubleExponential``). Per joint,
with ``X`` the raw position, ``F`` the filtered one, ``B`` the trend, ``n`` the frames seen since (re)start:

    n = 0:  F = X,  B = 0
    n = 1:  F = (X + X_prev) / 2,  B = c (F - F_prev) + (1 - c) B_prev
    n >= 2: d = |X - F_prev|
            X' = X d / j + F_prev (1 - d / j)   if d <= j  (jitter radius: small moves are damped)
            X' = X                              otherwise
            F = (1 - s) X' + s (F_prev + B_prev)
            B = c (F - F_prev) + (1 - c) B_prev
    output: P = F + p B;   if |P - X| > m:  P = X + (P - X) m / |P - X|   (max deviation radius)

s smoothing, c correction, p prediction (frames), j jitter radius, m max deviation radius. A joint whose
position is invalid (not tracked) restarts its filter (n = 0). An *inferred* joint is smoothed with both
radii doubled. The SDK clamps j to at least 0.0001 m to avoid dividing by zero.

Time: the SDK counts frames. Here the trend is kept per second and multiplied by the step ``dt``, so at a
constant frame rate the outputs are exactly the SDK's, and at a varying one the trend and the prediction
(``p`` frames of the current step) stay in proportion to real time.

Two front ends share one vectorised core:

* :class:`HoltJointSmoother` smooths joint positions (3-vectors, radii in metres) of a
  :class:`~telearm.skeleton.Skeleton` stream or a whole :class:`~telearm.skeleton.SkeletonSequence`, which
  is what the SDK does, before any vectorizer sees the skeleton.
* :class:`HoltFilter` (registry name ``holt``) smooths angle channels through the :class:`Filter`
  interface, radii in degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from telearm.filters.base import Filter, FloatArray
from telearm.skeleton import JointSet, Skeleton, SkeletonSequence, usable


@dataclass(frozen=True)
class HoltParams:
    """The five ``NUI_TRANSFORM_SMOOTH_PARAMETERS``; radii in the smoothed quantity's unit."""

    smoothing: float
    correction: float
    prediction: float
    jitter_radius: float
    max_deviation_radius: float

    def __post_init__(self) -> None:
        if not (0.0 <= self.smoothing <= 1.0 and 0.0 <= self.correction <= 1.0):
            raise ValueError("smoothing and correction must be in [0, 1]")
        if self.prediction < 0 or self.jitter_radius < 0 or self.max_deviation_radius < 0:
            raise ValueError("prediction and the radii must be >= 0")


#: Published parameter sets (radii in metres). Sources:
#: * "default" / "some": the NUI_TRANSFORM_SMOOTH_PARAMETERS reference page (Kinect for Windows SDK 1.8,
#:   learn.microsoft.com hh855623) lists {0.5, 0.5, 0.5, 0.05, 0.04} as "Some smoothing with little latency
#:   (defaults). Only filters out small jitters. Good for gesture recognition." Its field list gives the
#:   same defaults except fPrediction, which it says defaults to 0.0; we follow the example (labelled
#:   "defaults" there, and copied as such by the Kinect sample code we read).
#: * "moderate": same page, {0.5, 0.1, 0.5, 0.1, 0.1}, "Smoothed with some latency. Filters out medium
#:   jitters. Good for a menu system ...".
#: * "heavy": same page, {0.7, 0.3, 1.0, 1.0, 1.0}, "Very smooth, but with a lot of latency. Filters out
#:   large jitters ...".
#: * "kinect2-sample": the defaults of Init() in Microsoft's Kinect v2 KinectJointFilter.h sample,
#:   {0.25, 0.25, 0.25, 0.03, 0.05}.
PRESETS: dict[str, HoltParams] = {
    "default": HoltParams(0.5, 0.5, 0.5, 0.05, 0.04),
    "some": HoltParams(0.5, 0.5, 0.5, 0.05, 0.04),
    "moderate": HoltParams(0.5, 0.1, 0.5, 0.1, 0.1),
    "heavy": HoltParams(0.7, 0.3, 1.0, 1.0, 1.0),
    "kinect2-sample": HoltParams(0.25, 0.25, 0.25, 0.03, 0.05),
}

#: The SDK's lower bound on the jitter radius ("an epsilon of a 10th of a millimeter", KinectJointFilter.cpp).
MIN_JITTER_RADIUS_M = 0.0001
#: Factor on both radii for inferred joints (KinectJointFilter.cpp: "If inferred, we smooth a bit more by
#: using a bigger jitter radius").
INFERRED_RADIUS_FACTOR = 2.0
#: Frame period assumed when two samples share a timestamp (the Kinect's 30 frames/s).
_NOMINAL_DT = 1.0 / 30.0


class _HoltCore:
    """Vectorised SDK filter over K items of dimension D (D = 3 for joints, 1 for angles)."""

    def __init__(self, params: HoltParams, min_jitter: float) -> None:
        self.p = params
        self.jitter = max(params.jitter_radius, min_jitter)
        self.reset()

    def reset(self) -> None:
        self.k = -1
        self.t: float | None = None
        self.dt = _NOMINAL_DT
        self._steady = False

    def _allocate(self, k: int, d: int) -> None:
        self.k = k
        self.raw = np.zeros((k, d))
        self.filt = np.zeros((k, d))
        self.trend = np.zeros((k, d))  # per second
        self.count = np.zeros(k, dtype=np.int64)
        self._steady = False

    def step(self, t: float, x: FloatArray, valid: np.ndarray, inferred: np.ndarray) -> FloatArray:
        """Filter ``x`` (K, D); invalid items restart (count 0) and their output row is meaningless."""
        k, d = x.shape
        if self.k != k:
            self._allocate(k, d)
        if self.t is not None and t > self.t:
            self.dt = t - self.t
        self.t = t if self.t is None else max(self.t, t)
        dt = self.dt
        p = self.p
        if self._steady and valid.all():
            if inferred.any():
                scale = np.where(inferred, INFERRED_RADIUS_FACTOR, 1.0)
                return self._step_steady(x, dt, self.jitter * scale, p.max_deviation_radius * scale)
            return self._step_steady(x, dt, self.jitter, p.max_deviation_radius)
        xs = np.where(valid[:, None], x, 0.0)
        scale = np.where(inferred, INFERRED_RADIUS_FACTOR, 1.0)
        jr = self.jitter * scale
        mr = p.max_deviation_radius * scale
        count = np.where(valid, self.count, 0)
        prev_f, prev_b = self.filt, self.trend
        # n >= 2: jitter radius, then double exponential smoothing.
        diff = xs - prev_f
        dist = np.abs(diff[:, 0]) if d == 1 else np.sqrt(np.einsum("kd,kd->k", diff, diff))
        w = np.minimum(dist / jr, 1.0)  # d/j inside the radius, 1 (raw) outside
        xj = prev_f + w[:, None] * diff
        f = (1.0 - p.smoothing) * xj + p.smoothing * (prev_f + prev_b * dt)
        # n == 1: average of the two raw samples; n == 0: the raw sample.
        one = (count == 1)[:, None]
        zero = (count == 0)[:, None]
        f = np.where(one, 0.5 * (xs + self.raw), f)
        f = np.where(zero, xs, f)
        b = p.correction * (f - prev_f) / dt + (1.0 - p.correction) * prev_b
        b = np.where(zero, 0.0, b)
        pred = f + b * (p.prediction * dt)
        dev = pred - xs
        dd = np.abs(dev[:, 0]) if d == 1 else np.sqrt(np.einsum("kd,kd->k", dev, dev))
        over = dd > mr
        if over.any():
            shrink = np.where(over, mr / np.where(over, dd, 1.0), 1.0)
            pred = xs + shrink[:, None] * dev
        self.raw = xs
        self.filt = f
        self.trend = b
        self.count = np.where(valid, np.minimum(count + 1, 2), 0)
        self._steady = bool((self.count == 2).all())
        return pred

    def _step_steady(self, x: FloatArray, dt: float, jr: FloatArray | float, mr: FloatArray | float) -> FloatArray:
        """The n >= 2 branch alone, for the common frame (all tracked, all past their first two samples);
        ``jr``, ``mr`` the jitter and deviation radii, per item where some are inferred."""
        p = self.p
        prev_f = self.filt
        diff = x - prev_f
        d = x.shape[1]
        dist = np.abs(diff[:, 0]) if d == 1 else np.sqrt(np.einsum("kd,kd->k", diff, diff))
        xj = prev_f + np.minimum(dist / jr, 1.0)[:, None] * diff
        f = (1.0 - p.smoothing) * xj + p.smoothing * (prev_f + self.trend * dt)
        self.trend = p.correction * (f - prev_f) / dt + (1.0 - p.correction) * self.trend
        pred = f + self.trend * (p.prediction * dt)
        dev = pred - x
        dd = np.abs(dev[:, 0]) if d == 1 else np.sqrt(np.einsum("kd,kd->k", dev, dev))
        if (dd > mr).any():
            pred = x + (mr / np.maximum(dd, mr))[:, None] * dev
        self.raw = x
        self.filt = f
        return pred


def resolve_params(preset: str | None, **overrides: float | None) -> HoltParams:
    """A preset's parameters with any non-None overrides applied."""
    if preset is None:
        base = PRESETS["default"]
    else:
        try:
            base = PRESETS[preset]
        except KeyError:
            raise ValueError(f"unknown Holt preset {preset!r}; known: {', '.join(PRESETS)}") from None
    vals = {
        "smoothing": base.smoothing,
        "correction": base.correction,
        "prediction": base.prediction,
        "jitter_radius": base.jitter_radius,
        "max_deviation_radius": base.max_deviation_radius,
    }
    vals.update({key: float(v) for key, v in overrides.items() if v is not None})
    return HoltParams(**vals)


class HoltJointSmoother:
    """The SDK's smoothing on joint positions (metres), joint by joint, before vectorization.

    Untracked joints (confidence 0, non-finite or all-zero position, see :func:`telearm.skeleton.usable`)
    restart their filter and pass through unchanged (still missing). Inferred joints (0 < confidence < 1,
    the Kinect's 0.5) are smoothed with doubled radii, as the SDK does. Confidences are passed through.
    ``joints`` (canonical names) restricts the smoothing to those joints, the others pass unchanged: the same
    result for a vectorizer that reads only those, for less work and fewer untracked joints in the way.
    """

    def __init__(
        self, preset: str = "default", joints: Sequence[str] | None = None, **overrides: float | None
    ) -> None:
        self.params = resolve_params(preset, **overrides)
        self.joints = None if joints is None else tuple(joints)
        self._core = _HoltCore(self.params, MIN_JITTER_RADIUS_M)
        self._cols: dict[JointSet, NDArray[np.intp] | None] = {}

    def reset(self) -> None:
        self._core.reset()

    def _columns(self, joint_set: JointSet) -> NDArray[np.intp] | None:
        """The rows to smooth in this joint set (None: all of them)."""
        if joint_set not in self._cols:
            js = self.joints
            rows = None if js is None else [joint_set.index(j) for j in js if joint_set.has(j)]
            self._cols[joint_set] = None if rows is None else np.array(rows, dtype=np.intp)
        return self._cols[joint_set]

    def step(self, skeleton: Skeleton) -> Skeleton:
        cols = self._columns(skeleton.joint_set)
        pos = skeleton.positions if cols is None else skeleton.positions[cols]
        conf = skeleton.confidence if cols is None else skeleton.confidence[cols]
        valid = usable(pos, conf)
        inferred = valid & (conf < 1.0)
        out = self._core.step(skeleton.timestamp, pos, valid, inferred)
        smoothed = np.where(valid[:, None], out, pos)
        if cols is not None:
            full = skeleton.positions.copy()
            full[cols] = smoothed
            smoothed = full
        return Skeleton(skeleton.timestamp, smoothed, skeleton.confidence.copy(), skeleton.joint_set)

    def run(self, seq: SkeletonSequence, *, fresh: bool = True) -> SkeletonSequence:
        """Smooth a whole recording from a fresh state (``fresh=False``: from where the last call stopped)."""
        if fresh:
            self.reset()
        out = np.empty_like(seq.positions)
        for i in range(len(seq)):
            out[i] = self.step(seq[i]).positions
        return SkeletonSequence(seq.timestamps, out, seq.confidence.copy(), seq.joint_set, seq.source)


class HoltFilter(Filter):
    """The SDK's smoothing applied to angle channels (radii in degrees), through the Filter interface.

    A channel with confidence 0 restarts, as an untracked joint does in the SDK, and outputs its last value
    (NaN if it never had one); 0 < confidence < 1 counts as inferred (radii doubled).
    """

    name = "holt"

    def __init__(
        self,
        preset: str = "default",
        smoothing: float | None = None,
        correction: float | None = None,
        prediction: float | None = None,
        jitter_radius: float | None = None,
        max_deviation_radius: float | None = None,
        lever_arm: float = 0.30,
    ) -> None:
        """Presets carry radii in metres; for angles they are converted to the angle that distance subtends
        at ``lever_arm`` metres (arc length / radius). 0.30 m is roughly an adult's upper-arm length (a
        rough anthropometric figure, not a published SDK number), so the default preset's 0.05 m jitter
        radius becomes 9.5 degrees. Radii given explicitly are in degrees and are used as they are.
        """
        if lever_arm <= 0:
            raise ValueError("lever_arm must be > 0 metres")
        base = resolve_params(preset)
        to_deg = math.degrees(1.0 / lever_arm)
        self.params = resolve_params(
            preset,
            smoothing=smoothing,
            correction=correction,
            prediction=prediction,
            jitter_radius=base.jitter_radius * to_deg if jitter_radius is None else jitter_radius,
            max_deviation_radius=(
                base.max_deviation_radius * to_deg if max_deviation_radius is None else max_deviation_radius
            ),
        )
        # The SDK's 0.1 mm floor, expressed at the same lever arm.
        self._core = _HoltCore(self.params, MIN_JITTER_RADIUS_M * to_deg)
        self._last: FloatArray | None = None

    def reset(self) -> None:
        self._core.reset()
        self._last = None

    def step(self, t: float, values: FloatArray, confidence: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=np.float64)
        valid = (confidence > 0) & np.isfinite(x)
        out = self._core.step(t, x[:, None], valid, valid & (confidence < 1.0))[:, 0]
        if self._last is None:
            self._last = np.full(x.shape, np.nan)
        self._last = np.where(valid, out, self._last)
        return self._last.copy()

"""A Kinect v1 skeleton noise model, applied to clean joint positions (metres, Kinect camera frame).

Terms, each with its source or marked as our modelling choice:

* Axial (depth) noise of the depth map, growing with distance: ``sigma_z = 0.0012 + 0.0019 (z - 0.4)^2`` m
  (Nguyen, Izadi & Lovell, "Modeling Kinect sensor noise for improved 3D reconstruction and tracking",
  3DIMPVT 2012, eq. for the axial noise at 10-60 degrees of surface angle).
* Lateral noise: ``sigma_L = 0.8 px`` at small surface angles (same paper), converted to metres by
  ``z / f`` with the Kinect v1 depth focal length f = 575.8 px (the OpenNI / ROS openni_camera default).
* Per-joint jitter of the skeleton fit, isotropic, ``joint_sigma`` m, optionally AR(1)-correlated in time
  (``jitter_corr``). The skeleton tracker's own error dominates the depth noise; its size is not a published
  constant, so it is the model's main free parameter (our choice; the ``paper`` preset calibrates it).
* Outliers: with probability ``outlier_prob`` per joint and frame the displacement is drawn from a uniform
  cube of half-width ``outlier_range`` instead of the Gaussian (a Gaussian + uniform mixture, the usual
  robust-estimation model of gross errors).
* Bursts of inferred joints on the arms (elbow, wrist, hand): a burst starts with probability ``burst_rate``
  per joint and frame and lasts a geometric number of frames of mean ``burst_frames``; meanwhile the joint's
  confidence is 0.5 (the Kinect SDK's "inferred") and it carries an extra error ``inferred_sigma`` m, held
  for the burst (the tracker's guess drifts rather than jitters).
* Sensor latency: the skeleton shows the pose ``latency_frames`` frames old.
* Timestamps: reported at the true instants plus white jitter of ``timestamp_jitter`` s.

``level`` scales every Gaussian term (depth, lateral, jitter, inferred error); probabilities are left alone.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from numpy.typing import NDArray

from telearm.skeleton import SkeletonSequence

FloatArray = NDArray[np.float64]

#: Kinect v1 depth focal length in pixels (OpenNI / ROS openni_camera default intrinsics).
KINECT_V1_FOCAL_PX = 575.8
#: Joints that go "inferred" in bursts (occlusion of the distal arm is the common case).
BURST_JOINTS = ("ElbowLeft", "WristLeft", "HandLeft", "ElbowRight", "WristRight", "HandRight")


def sigma_axial(z: FloatArray) -> FloatArray:
    """Nguyen, Izadi & Lovell (2012) axial noise (m) at depth ``z`` (m)."""
    return 0.0012 + 0.0019 * (np.asarray(z) - 0.4) ** 2


@dataclass(frozen=True)
class KinectNoise:
    """Noise parameters (metres, frames, seconds); see the module docstring for each term's source."""

    level: float = 1.0
    lateral_px: float = 0.8  # Nguyen et al. 2012, lateral noise at small angles
    joint_sigma: float = 0.01
    jitter_corr: float = 0.0
    outlier_prob: float = 0.0
    outlier_range: float = 0.25
    burst_rate: float = 0.0
    burst_frames: float = 10.0
    inferred_sigma: float = 0.03
    latency_frames: int = 0
    timestamp_jitter: float = 0.0

    def with_level(self, level: float) -> KinectNoise:
        return replace(self, level=float(level))

    def sigmas_cm(self, z: float = 2.0) -> dict[str, float]:
        """The Gaussian terms at depth ``z`` in centimetres, after ``level``."""
        lat = self.level * self.lateral_px * z / KINECT_V1_FOCAL_PX
        return {
            "depth_sigma_cm": 100 * self.level * float(sigma_axial(np.array(z))),
            "lateral_sigma_cm": 100 * lat,
            "joint_sigma_cm": 100 * self.level * self.joint_sigma,
            "inferred_sigma_cm": 100 * self.level * self.inferred_sigma,
            "outlier_range_cm": 100 * self.outlier_range,
        }

    def as_dict(self) -> dict[str, float]:
        return {k: float(v) for k, v in asdict(self).items()}

    def apply(self, seq: SkeletonSequence, rng: np.random.Generator | int = 0) -> SkeletonSequence:
        """A noisy copy of ``seq`` (missing joints stay missing)."""
        rng = np.random.default_rng(rng)
        pos = np.array(seq.positions, dtype=np.float64)
        conf = np.array(seq.confidence, dtype=np.float64)
        t, j = pos.shape[:2]
        z = np.where(np.isfinite(pos[..., 2]), pos[..., 2], 2.0)
        lev = self.level
        noise = np.zeros_like(pos)
        # Depth-map noise: axial on z, lateral on x and y, white (new depth frame every frame).
        noise[..., 2] += rng.normal(size=(t, j)) * lev * sigma_axial(z)
        lat = lev * self.lateral_px * z / KINECT_V1_FOCAL_PX
        noise[..., :2] += rng.normal(size=(t, j, 2)) * lat[..., None]
        # Skeleton-fit jitter, AR(1) with unit stationary variance times joint_sigma.
        w = rng.normal(size=(t, j, 3))
        if self.jitter_corr > 0:
            r = self.jitter_corr
            for i in range(1, t):
                w[i] = r * w[i - 1] + np.sqrt(1 - r * r) * w[i]
        noise += lev * self.joint_sigma * w
        # Gross outliers: replace the Gaussian displacement by a uniform one.
        if self.outlier_prob > 0:
            hit = rng.random((t, j)) < self.outlier_prob
            uni = rng.uniform(-self.outlier_range, self.outlier_range, size=(t, j, 3))
            noise = np.where(hit[..., None], uni, noise)
        # Inferred bursts on the arm joints.
        if self.burst_rate > 0:
            for name in BURST_JOINTS:
                if not seq.joint_set.has(name):
                    continue
                k = seq.joint_set.index(name)
                i = 0
                starts = np.flatnonzero(rng.random(t) < self.burst_rate)
                for s in starts:
                    if s < i:
                        continue
                    n = int(rng.geometric(1.0 / max(self.burst_frames, 1.0)))
                    i = min(t, s + n)
                    conf[s:i, k] = np.minimum(conf[s:i, k], 0.5)
                    noise[s:i, k] += rng.normal(size=3) * lev * self.inferred_sigma
        out = pos + noise
        if self.latency_frames > 0:
            d = int(self.latency_frames)
            out = np.concatenate([np.repeat(out[:1], d, axis=0), out[:-d]])[:t]
            conf = np.concatenate([np.repeat(conf[:1], d, axis=0), conf[:-d]])[:t]
        missing = ~np.isfinite(pos).all(axis=-1) | (seq.confidence <= 0)
        out[missing] = np.nan
        conf[missing] = 0.0
        ts = np.array(seq.timestamps, dtype=np.float64)
        if self.timestamp_jitter > 0:
            ts = np.maximum.accumulate(ts + rng.normal(0.0, self.timestamp_jitter, t))
        return SkeletonSequence(ts, out, conf, seq.joint_set, seq.source + " + kinect noise")


#: Level that makes the paper's VA, unfiltered, score the paper's raw 73.6 % (V) on Fig. 6 Alpha under
#: ``paper_accuracy`` (the L1 reading, docs/metrics.md) averaged over calibration seeds 0-4.
#: Calibrated by ``telearm eval calibrate noise`` (docs/paper.md).
#: Source of the target: Waddell et al., Section V, raw accuracy 73.6 %.
PAPER_LEVEL = 4.884

#: Realistic Kinect v1 skeleton (our choice of the free terms, documented in the module docstring).
KINECT_V1 = KinectNoise(
    level=1.0,
    joint_sigma=0.015,
    jitter_corr=0.3,
    outlier_prob=0.002,
    burst_rate=0.003,
    burst_frames=10.0,
    inferred_sigma=0.03,
    latency_frames=2,
    timestamp_jitter=0.002,
)

PRESETS: dict[str, KinectNoise] = {
    "none": KinectNoise(level=0.0, lateral_px=0.0),
    "kinect-v1": KINECT_V1,
    "paper": KINECT_V1.with_level(PAPER_LEVEL),
}


def preset(name: str) -> KinectNoise:
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown noise preset {name!r}; known: {', '.join(PRESETS)}") from None

"""A synthetic operator: a human-proportioned skeleton posed by commanded paper angles (exact ground truth).

The forward kinematics here is the exact inverse of the paper's VA (telearm.vectorize.paper): for a noise-free
skeleton the VA returns the commanded Alpha, Beta, Gamma, Delta (tests/evaluation/test_operator.py checks it).

Body frame (the VA's): x from the left to the right shoulder, y up the spine, z = x cross y (away from the
sensor). The operator faces the sensor squarely, so the body frame is the sensor frame.

Inverting unsigned projection angles (why each segment needs a little more than its two angles):

* Upper arm u = (x, y, z): Alpha = angle of (y, z) from +z, Beta = angle of (x, y) from +y. For
  Alpha in (0, 180) and Beta != 90 the direction is unique up to the sign of x
  (outward by default; ``upper_sx`` = -1 points it across the body):
  ``u ~ (s_x sin(Beta) sin(Alpha), cos(Beta) sin(Alpha), |cos(Beta)| cos(Alpha))``. Alpha in {0, 180}
  forces y = 0, hence Beta = 90, and the direction inside the XZ plane is free: ``upper_tilt`` (degrees from
  the z axis towards x) fixes it. Any other pair (e.g. Alpha = 0 with Beta = 30) is unreachable by any
  direction and raises ValueError.
* Forearm f = (x, y, z): Gamma = angle of (x, z) from +z, Delta = angle of (y, z) from +z. Both depend on the
  sign of z, so both are < 90 or both > 90 (or both = 90). The direction is
  ``f ~ (s_x sin(Gamma) |cos(Delta)|, s_y sin(Delta) |cos(Gamma)|, cos(Gamma) |cos(Delta)|)``, unique up to the
  signs of x and y: ``s_x`` is the arm's outward side, ``s_y`` is ``fore_sy`` (-1 forearm below the elbow).
  Gamma = Delta = 90 puts the forearm in the XY plane with a free direction: ``fore_tilt`` (degrees from
  the vertical) fixes it.

The scenarios (telearm.evaluation.scenarios) sweep one angle along a path whose companion angles stay
reachable, and pass the tilts that their paths take at the singular points.

Proportions are the Drillis & Contini segment fractions of stature H reported in Winter, "Biomechanics and
Motor Control of Human Movement" (4th ed., Fig. 4.1): shoulder height 0.818 H, shoulder width 0.259 H, upper
arm 0.186 H, forearm 0.146 H, hand 0.108 H, hip height 0.530 H, hip width 0.191 H, knee 0.285 H,
ankle 0.039 H.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, SkeletonSequence

FloatArray = NDArray[np.float64]

#: Tolerance (degrees) for deciding that a commanded angle sits exactly on a singular value.
_SINGULAR = 1e-9


@dataclass(frozen=True)
class Operator:
    """Body dimensions (metres) and placement: ``distance`` from the sensor, ``height`` its stature."""

    height: float = 1.75
    distance: float = 2.0
    #: Sensor height above the floor (Kinect on a table, about 0.8 m): y = 0 is at that height.
    sensor_height: float = 0.8

    @property
    def upper_arm(self) -> float:
        return 0.186 * self.height  # Winter, Drillis & Contini fractions (module docstring)

    @property
    def forearm(self) -> float:
        return 0.146 * self.height

    @property
    def hand(self) -> float:
        return 0.108 * self.height

    def rest_positions(self) -> FloatArray:
        """Canonical joint positions (25, 3) of the standing body; the arms are placed later."""
        h = self.height
        y0 = -self.sensor_height
        z = self.distance
        p = np.full((len(CANONICAL_JOINTS), 3), np.nan)

        def put(name: str, x: float, y: float, dz: float = 0.0) -> None:
            p[CANONICAL.index(name)] = (x, y0 + y, z + dz)

        shoulder_y, half_width = 0.818 * h, 0.5 * 0.259 * h
        hip_y, hip_half = 0.530 * h, 0.5 * 0.191 * h
        put("SpineBase", 0.0, hip_y)
        put("SpineMid", 0.0, 0.5 * (hip_y + shoulder_y))
        put("SpineShoulder", 0.0, shoulder_y + 0.01 * h)
        put("Neck", 0.0, shoulder_y + 0.05 * h)
        put("Head", 0.0, shoulder_y + 0.12 * h)
        put("ShoulderLeft", -half_width, shoulder_y)
        put("ShoulderRight", half_width, shoulder_y)
        for side, sx in (("Left", -1.0), ("Right", 1.0)):
            put(f"Hip{side}", sx * hip_half, hip_y)
            put(f"Knee{side}", sx * hip_half, 0.285 * h)
            put(f"Ankle{side}", sx * hip_half, 0.039 * h)
            put(f"Foot{side}", sx * hip_half, 0.0, -0.08 * h)
        return p


def upper_arm_direction(alpha: ArrayLike, beta: ArrayLike, side: ArrayLike, tilt: ArrayLike = 45.0) -> FloatArray:
    """Unit upper-arm vectors (..., 3) whose VA Alpha and Beta are the commanded ones (module docstring)."""
    a = np.radians(np.asarray(alpha, dtype=np.float64))
    b = np.radians(np.asarray(beta, dtype=np.float64))
    a, b, t, side = np.broadcast_arrays(a, b, np.radians(np.asarray(tilt, dtype=np.float64)), np.sign(side))
    sa, ca, sb, cb = np.sin(a), np.cos(a), np.sin(b), np.cos(b)
    v = np.stack([side * sb * sa, cb * sa, np.abs(cb) * ca], axis=-1)
    on_fold = np.abs(sa) < np.radians(_SINGULAR)
    level = np.abs(cb) < np.radians(_SINGULAR)
    if np.any(on_fold != level):
        raise ValueError("unreachable upper-arm angles: Alpha is 0 or 180 exactly when Beta is 90")
    singular = on_fold & level
    fold = np.stack([side * np.sin(t), np.zeros_like(t), np.sign(ca) * np.cos(t)], axis=-1)
    v = np.where(singular[..., None], fold, v)
    unit: FloatArray = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return unit


def forearm_direction(
    gamma: ArrayLike, delta: ArrayLike, side: ArrayLike, sy: ArrayLike = -1.0, tilt: ArrayLike = 30.0
) -> FloatArray:
    """Unit forearm vectors (..., 3) whose VA Gamma and Delta are the commanded ones (module docstring)."""
    g = np.radians(np.asarray(gamma, dtype=np.float64))
    d = np.radians(np.asarray(delta, dtype=np.float64))
    g, d, s, t, side = np.broadcast_arrays(
        g,
        d,
        np.sign(np.asarray(sy, dtype=np.float64)),
        np.radians(np.asarray(tilt, dtype=np.float64)),
        np.sign(side),
    )
    sg, cg, sd, cd = np.sin(g), np.cos(g), np.sin(d), np.cos(d)
    flat_g = np.abs(cg) < np.radians(_SINGULAR)
    flat_d = np.abs(cd) < np.radians(_SINGULAR)
    if np.any(flat_g != flat_d) or np.any((np.sign(cg) != np.sign(cd)) & ~flat_g):
        raise ValueError("unreachable forearm angles: Gamma and Delta must lie on the same side of 90")
    v = np.stack([side * sg * np.abs(cd), s * sd * np.abs(cg), cg * np.abs(cd)], axis=-1)
    flat = np.stack([side * np.sin(t), s * np.cos(t), np.zeros_like(t)], axis=-1)
    v = np.where(flat_g[..., None], flat, v)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-15):
        raise ValueError("degenerate forearm direction (Gamma and Delta both 0 or 180 with y sign 0)")
    unit: FloatArray = v / n
    return unit


@dataclass(frozen=True)
class ArmCommand:
    """Commanded angles over time for one arm (degrees, shape (T,)) and the sign choices of its path."""

    alpha: FloatArray
    beta: FloatArray
    gamma: FloatArray
    delta: FloatArray
    upper_tilt: FloatArray | float = 45.0
    fore_sy: FloatArray | float = -1.0
    fore_tilt: FloatArray | float = 30.0
    #: +1 where the segment's x points outward (away from the body's midline), -1 inward (across the body).
    upper_sx: FloatArray | float = 1.0
    fore_sx: FloatArray | float = 1.0


def pose_sequence(
    timestamps: FloatArray, right: ArmCommand, left: ArmCommand, operator: Operator | None = None
) -> SkeletonSequence:
    """The clean canonical skeleton sequence of ``operator`` performing the two arm commands."""
    op = operator or Operator()
    t = np.asarray(timestamps, dtype=np.float64)
    rest = op.rest_positions()
    pos = np.repeat(rest[None], len(t), axis=0)
    for cmd, side, name in ((right, 1.0, "Right"), (left, -1.0, "Left")):
        u = upper_arm_direction(cmd.alpha, cmd.beta, side * np.asarray(cmd.upper_sx), cmd.upper_tilt)
        f = forearm_direction(cmd.gamma, cmd.delta, side * np.asarray(cmd.fore_sx), cmd.fore_sy, cmd.fore_tilt)
        shoulder = rest[CANONICAL.index(f"Shoulder{name}")]
        elbow = shoulder + op.upper_arm * u
        wrist = elbow + op.forearm * f
        hand = wrist + 0.5 * op.hand * f
        pos[:, CANONICAL.index(f"Elbow{name}")] = elbow
        pos[:, CANONICAL.index(f"Wrist{name}")] = wrist
        pos[:, CANONICAL.index(f"Hand{name}")] = hand
        pos[:, CANONICAL.index(f"HandTip{name}")] = wrist + op.hand * f
        pos[:, CANONICAL.index(f"Thumb{name}")] = hand + 0.02 * np.array([0.0, 1.0, 0.0])
    conf = np.ones(pos.shape[:2])
    return SkeletonSequence(t, pos, conf, CANONICAL, source="synthetic operator")

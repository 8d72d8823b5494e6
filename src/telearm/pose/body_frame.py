"""The operator's torso frame: a rotation that follows the trunk and not the arms.

Axes (docs/paper.md's convention): x from the operator's left to their right, y up the spine, z = x cross y
(for a person facing the sensor, z points away from it). Directions expressed in this frame (``R.T v``) do not
change when the whole person turns or leans.

Why not the paper's shoulder line: the shoulders move with the arms (raising one arm lifts and turns its
shoulder; on the KERAAL CTK take, where the subject raises the hands to the face, the shoulder line turns by
up to 40 degrees against the mocap's chest target while the hip line stays within 14). So:

* y is the spine, SpineBase -> SpineShoulder (sets without a spine: mid-hips -> mid-shoulders);
* x is the hip line, HipLeft -> HipRight, made orthogonal to y; the shoulder line only where the hips are
  missing (the shoulder line is the fallback, not the other way round).

The frame's confidence is the lowest confidence of the joints it used (0: no frame, the rotation is NaN).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.elementwise import ARRAYS
from telearm.skeleton import JointSet, usable

FloatArray = NDArray[np.float64]

#: Joints the frame may read, in gather order.
FRAME_JOINTS: tuple[str, ...] = (
    "SpineBase", "SpineShoulder", "HipLeft", "HipRight", "ShoulderLeft", "ShoulderRight",
)  # fmt: skip
_BASE, _TOP, _HL, _HR, _SL, _SR = range(len(FRAME_JOINTS))


def unit(v: FloatArray) -> FloatArray:
    """``v / |v|`` on the last axis; NaN where ``|v|`` is (nearly) zero or not finite."""
    n = np.sqrt(np.einsum("...i,...i->...", v, v))[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-9, v / n, np.nan)


def frame_from_axes(x_hint: FloatArray, up: FloatArray, primary: str = "y") -> FloatArray:
    """Rotation matrices ``(..., 3, 3)``, columns = body axes in sensor coordinates, z = x cross y. ``primary``
    "y": y along ``up``, x along ``x_hint`` made orthogonal to it; "x" (the paper's): the other way round.
    NaN where either is degenerate."""
    if primary == "y":
        y = unit(up)
        x = unit(x_hint - np.sum(x_hint * y, axis=-1, keepdims=True) * y)
    else:
        x = unit(x_hint)
        y = unit(up - np.sum(up * x, axis=-1, keepdims=True) * x)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


@dataclass(frozen=True)
class BodyFrame:
    """Rotation ``(..., 3, 3)`` (columns: body axes in sensor coordinates), its confidence ``(...)``, and
    per frame whether the x axis came from the hips (True) or the shoulder fallback (False)."""

    rotation: FloatArray
    confidence: FloatArray
    from_hips: NDArray[np.bool_]

    def to_body(self, v: FloatArray) -> FloatArray:
        """Sensor-frame vectors ``(..., N, 3)`` expressed in the body frame."""
        return np.einsum("...ji,...nj->...ni", self.rotation, v)  # type: ignore[no-any-return]


def _gather(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> tuple[FloatArray, FloatArray]:
    lead = positions.shape[:-2]
    pos = np.full((*lead, len(FRAME_JOINTS), 3), np.nan)
    conf = np.zeros((*lead, len(FRAME_JOINTS)))
    for k, name in enumerate(FRAME_JOINTS):
        if joint_set.has(name):
            i = joint_set.index(name)
            pos[..., k, :] = positions[..., i, :]
            conf[..., k] = confidence[..., i]
    ok = usable(pos, conf)
    return np.where(ok[..., None], pos, np.nan), np.where(ok, conf, 0.0)


def body_frame(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> BodyFrame:
    """The torso frame of skeleton positions ``(..., J, 3)`` (module docstring), vectorised over leading axes:
    :func:`frame_kernel` on one array per component."""
    pos, conf = _gather(
        np.asarray(positions, dtype=np.float64), np.asarray(confidence, dtype=np.float64), joint_set
    )
    joints = [(pos[..., k, 0], pos[..., k, 1], pos[..., k, 2]) for k in range(len(FRAME_JOINTS))]
    axes, c, from_hips = frame_kernel(ARRAYS, joints, [conf[..., k] for k in range(len(FRAME_JOINTS))])
    rot = np.stack([np.stack(a, axis=-1) for a in axes], axis=-1)
    good = c > 0
    return BodyFrame(np.where(good[..., None, None], rot, np.nan), c, from_hips)


def frame_kernel(ops: Any, joints: list[Any], conf: list[Any]) -> tuple[tuple[Any, Any, Any], Any, Any]:
    """The torso frame written once, for one frame (``ops = elementwise.FLOATS``) or a recording (``ARRAYS``).

    ``joints`` are the :data:`FRAME_JOINTS` as (x, y, z) components (NaN where missing), ``conf`` their
    confidences (0 there). Returns the axes (x, y, z), each (x, y, z) components in sensor coordinates, the
    frame's confidence (0: no frame; then the axes mean nothing) and whether x came from the hips."""
    base, top, hl, hr, sl, sr = joints
    cb, ct, chl, chr_, csl, csr = conf
    mn, where = ops.minimum, ops.where
    spine_ok = (cb > 0) & (ct > 0)
    up = [where(spine_ok, top[i] - base[i], 0.5 * (sl[i] + sr[i]) - 0.5 * (hl[i] + hr[i])) for i in range(3)]
    up_conf = where(spine_ok, mn(cb, ct), mn(mn(chl, chr_), mn(csl, csr)))
    hips_conf = mn(chl, chr_)
    from_hips = hips_conf > 0
    hint = [where(from_hips, hr[i] - hl[i], sr[i] - sl[i]) for i in range(3)]
    x_conf = where(from_hips, hips_conf, mn(csl, csr))
    # y along the spine, x the hint made orthogonal to it, z = x cross y (frame_from_axes, primary "y")
    y0, y1, y2 = ops.unit(up[0], up[1], up[2])
    d = hint[0] * y0 + hint[1] * y1 + hint[2] * y2
    x0, x1, x2 = ops.unit(hint[0] - d * y0, hint[1] - d * y1, hint[2] - d * y2)
    z0, z1, z2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    c = mn(up_conf, x_conf)
    fin = ops.isfinite
    good = fin(x0) & fin(x1) & fin(x2) & fin(y0) & fin(y1) & fin(y2) & (c > 0)
    return ((x0, x1, x2), (y0, y1, y2), (z0, z1, z2)), where(good, c, 0.0), from_hips & good


def shoulder_frame(positions: FloatArray, confidence: FloatArray, joint_set: JointSet) -> BodyFrame:
    """The paper's frame (x along the shoulder line, y the spine made orthogonal to it, as
    ``vectorize.paper.body_rotation``): kept to show, and test, what the hip line buys."""
    pos, conf = _gather(
        np.asarray(positions, dtype=np.float64), np.asarray(confidence, dtype=np.float64), joint_set
    )
    rot = frame_from_axes(pos[..., _SR, :] - pos[..., _SL, :], pos[..., _TOP, :] - pos[..., _BASE, :], "x")
    c = np.min(conf[..., [_BASE, _TOP, _SL, _SR]], axis=-1)
    good = np.isfinite(rot).all(axis=(-1, -2)) & (c > 0)
    return BodyFrame(np.where(good[..., None, None], rot, np.nan), np.where(good, c, 0.0), np.zeros(c.shape, bool))

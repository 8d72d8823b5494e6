"""Rotations about unit axes (Rodrigues' formula), vectorised over leading axes.

Every joint of a chain is a rotation about an axis fixed in its parent link; kinematics composes them. Angles
are radians, axes unit 3-vectors on the last axis.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a x b`` on the last axis (broadcasting), without np.cross's per-call overhead on small arrays."""
    return np.stack(
        [
            a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1],
            a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
            a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
        ],
        axis=-1,
    )


def dot(a: FloatArray, b: FloatArray) -> FloatArray:
    """``a . b`` on the last axis (broadcasting)."""
    out: FloatArray = np.sum(a * b, axis=-1)
    return out


def unit(v: FloatArray) -> FloatArray:
    """``v / |v|`` on the last axis; NaN where ``v`` has no length."""
    n = np.sqrt(dot(v, v))[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 1e-12, v / n, np.nan)


def axis_angle_matrix(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """Rotation matrices ``(..., 3, 3)`` about unit ``axis`` (..., 3) by ``angle`` (...) radians."""
    axis = np.asarray(axis, dtype=np.float64)
    angle = np.asarray(angle, dtype=np.float64)
    x, y, z = axis[..., 0], axis[..., 1], axis[..., 2]
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    rows = [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]
    shape = np.broadcast_shapes(x.shape, angle.shape)
    return np.stack([np.stack([np.broadcast_to(e, shape) for e in r], axis=-1) for r in rows], axis=-2)


def rotate(axis: FloatArray, angle: FloatArray, v: FloatArray) -> FloatArray:
    """``v`` rotated about unit ``axis`` by ``angle`` radians (Rodrigues), all broadcasting over leading axes."""
    c = np.cos(angle)[..., None]
    s = np.sin(angle)[..., None]
    return v * c + cross(axis, v) * s + axis * (dot(axis, v)[..., None] * (1.0 - c))


def apply(R: FloatArray, v: FloatArray) -> FloatArray:
    """``R @ v`` for stacks of matrices (..., 3, 3) and vectors (..., 3)."""
    out: FloatArray = np.einsum("...ij,...j->...i", R, v)
    return out

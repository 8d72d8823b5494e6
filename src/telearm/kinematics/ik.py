"""Inverse kinematics of an arm chain: joint angles that put the upper arm and forearm along given directions.

Two solvers, one entry point (:func:`solve_arm`, i.e. ``ArmChain.solve``):

* closed form, for the paper's layout (two shoulder joints, an upper-arm rotation about the upper arm's own
  axis, an elbow): two Paden-Kahan "subproblem 2" solves, the shoulder pair from the upper arm's direction,
  then the rotation/elbow pair from the forearm's direction in the upper arm's frame. Each has two branches, so
  a pose has up to four exact solutions; every angle is taken modulo 2 pi nearest to the previous solution,
  and the candidate nearest to the previous pose inside the limits wins. That is what keeps the output
  signed and continuous: no fold at 0/180, no branch flip.
* damped least squares on the two directions, for any other chain (a URDF's offsets), seeded by the closed
  form when the chain is close to the paper's layout, with the limits enforced at every step.

Singular poses: where a joint's angle does not change the pose (straight elbow: the upper-arm rotation;
upper arm along the first shoulder axis: gimbal lock), that angle keeps its previous value and the other one
of its pair is solved for it; within ``singular_tol`` radians of the singular pose too, since the exact
solution swings there faster than any servo can follow. The direction error this costs is at most
``singular_tol``.

Limits: when no exact solution is inside the limits, the nearest reachable pose (smallest direction error)
is returned and flagged ``reachable = False``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from telearm.kinematics.rotation import apply, axis_angle_matrix, cross, dot, rotate, unit

if TYPE_CHECKING:
    from telearm.kinematics.chain import ArmChain

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class IKResult:
    """``q`` (..., J) radians; ``reachable`` (...,) whether the pose was reached within the tolerance inside
    the limits; ``error`` (...,) the larger of the two segments' angle errors (radians) of ``q``."""

    q: FloatArray
    reachable: BoolArray
    error: FloatArray


def subproblem1(axis: FloatArray, p: FloatArray, q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The angle about ``axis`` that turns ``p`` closest to ``q``, and how well defined it is.

    The second value is the smaller of the two vectors' lengths perpendicular to the axis: near 0 any angle
    fits equally well.
    """
    pp = p - axis * dot(axis, p)[..., None]
    qp = q - axis * dot(axis, q)[..., None]
    theta = np.arctan2(dot(axis, cross(pp, qp)), dot(pp, qp))
    return theta, np.minimum(np.linalg.norm(pp, axis=-1), np.linalg.norm(qp, axis=-1))


def subproblem2(
    a1: FloatArray, a2: FloatArray, p: FloatArray, q: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Both solutions of ``R(a1, t1) R(a2, t2) p = q`` for unit vectors (a1 not parallel to a2).

    Returns ``t1`` and ``t2`` (..., 2) for the two branches, and how well ``t1`` is defined (the length of
    ``q`` perpendicular to ``a1``: 0 at the singular pose, where ``t1`` is free). When ``q`` is out of the
    pair's reach, the two branches meet at the closest pose.
    """
    a12 = dot(a1, a2)
    denom = a12 * a12 - 1.0
    a2p = dot(a2, p)[..., None]
    a1q = dot(a1, q)[..., None]
    alpha = (a12 * a2p - a1q) / denom
    beta = (a12 * a1q - a2p) / denom
    n = cross(a1, a2)
    g2 = (1.0 - alpha**2 - beta**2 - 2.0 * alpha * beta * a12) / dot(n, n)
    g = np.sqrt(np.maximum(g2, 0.0))
    t1 = []
    t2 = []
    for sign in (1.0, -1.0):
        c = alpha * a1 + beta * a2 + sign * g * n
        t2.append(subproblem1(a2, p, c)[0])
        t1.append(subproblem1(a1, c, q)[0])
    qperp = q - a1 * dot(a1, q)[..., None]
    return np.stack(t1, axis=-1), np.stack(t2, axis=-1), np.linalg.norm(qperp, axis=-1)


@dataclass(frozen=True)
class _Layout:
    """What the closed form needs from a 4-joint chain, and whether it is exact for it."""

    a: FloatArray  # (4, 3) axes
    u0: FloatArray  # upper arm direction at the zero pose
    f0: FloatArray  # forearm direction at the zero pose
    exact: bool


def _distance_to_line(x: FloatArray, point: FloatArray, axis: FloatArray) -> float:
    d = x - point
    return float(np.linalg.norm(d - axis * float(np.dot(axis, d))))


def layout(chain: ArmChain) -> _Layout | None:
    """The closed form's view of ``chain``, or None when its joints are not the paper's layout.

    The layout: four joints, three before the elbow, the third turning about the upper arm's own axis (within
    a few degrees). It is exact when the three shoulder axes pass through the shoulder point and the elbow's
    through the elbow point; otherwise it only seeds the least-squares solver.
    """
    if chain.n_joints != 4 or chain.n_upper != 3:
        return None
    u0 = unit(chain.elbow - chain.shoulder)
    f0 = unit(chain.wrist - chain.elbow)
    a = chain.axes
    if abs(float(np.dot(a[2], u0))) < np.cos(np.radians(10.0)):
        return None
    if abs(float(np.dot(a[0], a[1]))) > 0.999 or abs(float(np.dot(a[2], a[3]))) > 0.999:
        return None
    tol = 1e-9 * max(1.0, chain.upper_length)
    exact = (
        all(_distance_to_line(chain.shoulder, chain.points[i], a[i]) < tol for i in range(3))
        and _distance_to_line(chain.elbow, chain.points[3], a[3]) < tol
        and abs(abs(float(np.dot(a[2], u0))) - 1.0) < 1e-12
    )
    return _Layout(a=a, u0=u0, f0=f0, exact=exact)


def _closed_form(lay: _Layout, u: FloatArray, f: FloatArray, prev: FloatArray, tol: float) -> FloatArray:
    """Up to four exact solutions (..., 4, 4), singular angles held at ``prev``."""
    a = lay.a
    # Shoulder pair from the upper arm's direction.
    t0, t1, defined = subproblem2(a[0], a[1], lay.u0, u)
    lock = defined < tol
    held0 = prev[..., 0]
    t1_held = subproblem1(a[1], lay.u0, rotate(a[0], -held0, u))[0]
    t0 = np.where(lock[..., None], held0[..., None], t0)
    t1 = np.where(lock[..., None], t1_held[..., None], t1)
    out = []
    for b in range(2):
        R01 = axis_angle_matrix(a[0], t0[..., b]) @ axis_angle_matrix(a[1], t1[..., b])
        f_loc = apply(np.swapaxes(R01, -1, -2), f)
        t2, t3, defined_e = subproblem2(a[2], a[3], lay.f0, f_loc)
        straight = defined_e < tol
        held2 = prev[..., 2]
        t3_held = subproblem1(a[3], lay.f0, rotate(a[2], -held2, f_loc))[0]
        t2 = np.where(straight[..., None], held2[..., None], t2)
        t3 = np.where(straight[..., None], t3_held[..., None], t3)
        for e in range(2):
            out.append(np.stack([t0[..., b], t1[..., b], t2[..., e], t3[..., e]], axis=-1))
    return np.stack(out, axis=-2)


def _wrap_near(theta: FloatArray, ref: FloatArray, lower: FloatArray, upper: FloatArray) -> FloatArray:
    """``theta`` plus the multiple of 2 pi that is nearest to ``ref`` while inside [lower, upper], or nearest
    to ``ref`` when no turn of it is inside."""
    near = theta + TWO_PI * np.round((ref - theta) / TWO_PI)
    options = near[..., None] + TWO_PI * np.array([0.0, -1.0, 1.0, -2.0, 2.0])
    inside = (options >= lower[..., None] - 1e-12) & (options <= upper[..., None] + 1e-12)
    cost = np.abs(options - ref[..., None]) + np.where(inside, 0.0, 1e3)
    pick = np.argmin(cost, axis=-1)
    return np.take_along_axis(options, pick[..., None], axis=-1)[..., 0]


def _angle(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle between unit vectors, stable near 0 and pi."""
    return np.arctan2(np.linalg.norm(cross(a, b), axis=-1), dot(a, b))  # type: ignore[no-any-return]


def segment_error(chain: ArmChain, q: FloatArray, u: FloatArray, f: FloatArray) -> FloatArray:
    """The larger of the upper arm's and forearm's angle errors (radians) of poses ``q``."""
    seg = chain.fk(q)
    return np.maximum(_angle(seg.upper, u), _angle(seg.fore, f))  # type: ignore[no-any-return]


def refine(
    chain: ArmChain, q: FloatArray, u: FloatArray, f: FloatArray, iterations: int = 8, damping: float = 0.02
) -> FloatArray:
    """Damped least squares on the two segment directions, kept inside the limits at every step."""
    J = chain.n_joints
    eye = np.eye(J) * damping**2
    for _ in range(iterations):
        seg, jac = chain.jacobian(q)
        err = np.concatenate([u - seg.upper, f - seg.fore], axis=-1)
        jt = np.swapaxes(jac, -1, -2)
        step = np.linalg.solve(jt @ jac + eye, (jt @ err[..., None]))[..., 0]
        q = np.clip(q + step, chain.lower, chain.upper)
    return q


def solve_arm(
    chain: ArmChain,
    upper_dir: FloatArray,
    fore_dir: FloatArray,
    q_prev: FloatArray | None = None,
    *,
    singular_tol: float = 0.05,
    reach_tol: float = 0.05,
) -> IKResult:
    """See ``ArmChain.solve``. Frames whose directions are not finite keep ``q_prev`` and are unreachable."""
    u_in = np.asarray(upper_dir, dtype=np.float64)
    f_in = np.asarray(fore_dir, dtype=np.float64)
    lead = np.broadcast_shapes(u_in.shape[:-1], f_in.shape[:-1])
    prev = chain.zero if q_prev is None else np.asarray(q_prev, dtype=np.float64)
    prev = np.broadcast_to(prev, (*lead, chain.n_joints))
    u = unit(np.broadcast_to(u_in, (*lead, 3)))
    f = unit(np.broadcast_to(f_in, (*lead, 3)))
    valid = np.isfinite(u).all(axis=-1) & np.isfinite(f).all(axis=-1)
    if not valid.all():
        u = np.where(valid[..., None], u, chain.fk(prev).upper)
        f = np.where(valid[..., None], f, chain.fk(prev).fore)
    lo, hi = chain.lower, chain.upper

    lay = layout(chain)
    if lay is None:  # any other chain: least squares from the previous pose
        q = refine(chain, np.clip(prev, lo, hi), u, f, iterations=30)
    else:
        cands = _closed_form(lay, u, f, prev, singular_tol)
        cands = _wrap_near(cands, prev[..., None, :], lo, hi)
        inside = chain.within_limits(cands)
        dist = np.sum((cands - prev[..., None, :]) ** 2, axis=-1)
        clipped = np.clip(cands, lo, hi)
        # Inside the limits: nearest to the previous pose. Otherwise: the clipped candidate nearest the target.
        miss = segment_error(chain, clipped, u[..., None, :], f[..., None, :])
        cost = np.where(inside, dist, 1e6 + miss)
        best = np.argmin(cost, axis=-1)
        q = np.take_along_axis(clipped, best[..., None, None], axis=-2)[..., 0, :]
        needs = ~np.take_along_axis(inside, best[..., None], axis=-1)[..., 0]
        if not lay.exact:
            q = refine(chain, q, u, f)
        elif needs.any():
            q = np.where(needs[..., None], refine(chain, q, u, f, iterations=20), q)
    q = np.where(valid[..., None], q, prev)
    error = segment_error(chain, q, u, f)
    error = np.where(valid, error, np.nan)
    reachable = valid & (error <= reach_tol)
    return IKResult(q=q, reachable=reachable, error=error)


def solve_path(
    chain: ArmChain, upper_dirs: FloatArray, fore_dirs: FloatArray, q0: FloatArray | None = None, **kw: float
) -> IKResult:
    """Solve a sequence (T, 3) frame by frame, each frame's previous pose being the last solution."""
    T = upper_dirs.shape[0]
    qs = np.empty((T, chain.n_joints))
    ok = np.empty(T, dtype=bool)
    err = np.empty(T)
    prev = chain.zero if q0 is None else np.asarray(q0, dtype=np.float64)
    for t in range(T):
        r = solve_arm(chain, upper_dirs[t], fore_dirs[t], prev, **kw)
        qs[t], ok[t], err[t] = r.q, r.reachable, r.error
        prev = r.q
    return IKResult(q=qs, reachable=ok, error=err)

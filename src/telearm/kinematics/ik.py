"""Inverse kinematics of an arm chain: joint angles that put the upper arm and forearm along given directions.

Two solvers, one entry point (:func:`solve_arm`, i.e. ``ArmChain.solve``):

* closed form, for the paper's layout (two shoulder joints, an upper-arm rotation about the upper arm's own
  axis, an elbow): two Paden-Kahan "subproblem 2" solves, the shoulder pair from the upper arm's direction,
  then the rotation/elbow pair from the forearm's direction in the upper arm's frame. Each has two branches, so
  a pose has up to four exact solutions; every angle is taken modulo 2 pi nearest to the previous solution,
  and the candidate nearest to the previous pose inside the limits wins. That is what keeps the output
  signed and continuous: no fold at 0/180, no branch flip.
* damped least squares on the two directions, for any other chain (a URDF's offsets), seeded by the closed
  form when the chain is close to the paper's layout; a joint at a limit that a step would push further out
  stays there while the others are solved (an active set).

Singular poses: where a joint's angle does not change the pose (straight elbow: the upper-arm rotation;
upper arm along the first shoulder axis: gimbal lock), that angle keeps its previous value and the other one
of its pair is solved for it; within ``singular_tol`` radians of the singular pose too, since the exact
solution swings there faster than any servo can follow. The direction error this costs is at most
``singular_tol`` (plus the chain's own offset of its rotation axis from its upper arm, 0 in the paper's layout).

Limits: when no exact solution is inside the limits, the nearest reachable pose is returned and flagged
``reachable = False``; of poses that miss about equally, the one nearest the previous pose, so a target out of
reach does not flip the arm between branches.

Continuity in joint space (:class:`Continuity`): picking the candidate nearest the previous pose keeps the
segments continuous, but where the limits cut a branch off (a pose out of reach, then back in reach only on
another branch) the nearest candidate can be half a turn away, and the servos would swing the whole arm through
it in one frame. So a solution more than ``max_step`` from the previous pose in any joint is first replaced by
the previous branch's own nearest pose (least squares from the previous pose, inside the limits), kept while
it misses the target by at most ``hold_error``; only a branch that much better is switched to, and then at
most ``max_step`` a joint a frame (the frames of the move count as out of reach). It applies only where the
previous pose is where the arm is (``continuous``: the pipeline, ``solve_path(continuous=True)``), never to a
one-shot solve.

The solver works one pose at a time on plain floats: the pipeline solves one frame at a time, where numpy's
per-call overhead would cost more than the arithmetic. Poses on leading axes are solved one after another.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Vec = tuple[float, float, float]

TWO_PI = 2.0 * math.pi
_NO_LIMIT = 1e3  # the cost added to a candidate outside the limits (radians squared are far below it)


class ArmChain(Protocol):
    """What the solver reads from a chain (``telearm.kinematics.chain.ArmChain``, which builds on this module)."""

    @property
    def axes(self) -> FloatArray: ...
    @property
    def points(self) -> FloatArray: ...
    @property
    def shoulder(self) -> FloatArray: ...
    @property
    def elbow(self) -> FloatArray: ...
    @property
    def wrist(self) -> FloatArray: ...
    @property
    def lower(self) -> FloatArray: ...
    @property
    def upper(self) -> FloatArray: ...
    @property
    def n_upper(self) -> int: ...
    @property
    def n_joints(self) -> int: ...
    @property
    def zero(self) -> FloatArray: ...
    @property
    def solver(self) -> ArmSolver: ...


@dataclass(frozen=True)
class Continuity:
    """How far the solver may move a joint in one solve, and how much pose error it accepts to stay on the
    previous branch rather than jump (radians; module doc)."""

    max_step: float = math.radians(45.0)
    hold_error: float = math.radians(10.0)


#: The rule a chain's solver starts with (None: the nearest candidate, however far). Off by default: on the
#: KERAAL CTK take the frames of a branch switch cost more pose fidelity than issue 12's goals allow
#: (docs/kinematics.md); set ``ArmSolver.continuity`` to use it.
DEFAULT_CONTINUITY: Continuity | None = None


@dataclass(frozen=True)
class IKResult:
    """``q`` (..., J) radians; ``reachable`` (...,) whether the pose was reached within the tolerance inside
    the limits; ``error`` (...,) the larger of the two segments' angle errors (radians) of ``q``."""

    q: FloatArray
    reachable: BoolArray
    error: FloatArray


def _dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: Vec, b: Vec) -> Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(a: Vec, b: Vec, s: float = 1.0) -> Vec:
    return (a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2])


def _unit(a: Vec) -> Vec:
    n = math.sqrt(_dot(a, a))
    return (a[0] / n, a[1] / n, a[2] / n) if n > 1e-12 else (math.nan, math.nan, math.nan)


def _rot(axis: Vec, t: float, v: Vec) -> Vec:
    """Rodrigues: ``v`` turned about unit ``axis`` by ``t`` radians."""
    c, s = math.cos(t), math.sin(t)
    a0, a1, a2 = axis
    v0, v1, v2 = v
    k = (a0 * v0 + a1 * v1 + a2 * v2) * (1.0 - c)
    return (
        v0 * c + (a1 * v2 - a2 * v1) * s + a0 * k,
        v1 * c + (a2 * v0 - a0 * v2) * s + a1 * k,
        v2 * c + (a0 * v1 - a1 * v0) * s + a2 * k,
    )


Mat = tuple[float, float, float, float, float, float, float, float, float]
_EYE: Mat = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def _rot_mat(axis: Vec, t: float) -> Mat:
    c, s = math.cos(t), math.sin(t)
    C = 1.0 - c
    x, y, z = axis
    return (c + x * x * C, x * y * C - z * s, x * z * C + y * s,
            y * x * C + z * s, c + y * y * C, y * z * C - x * s,
            z * x * C - y * s, z * y * C + x * s, c + z * z * C)  # fmt: skip


def _mul(A: Mat, B: Mat) -> Mat:
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8],
            A[3] * B[0] + A[4] * B[3] + A[5] * B[6], A[3] * B[1] + A[4] * B[4] + A[5] * B[7],
            A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])  # fmt: skip


def _mv(A: Mat, v: Vec) -> Vec:
    return (A[0] * v[0] + A[1] * v[1] + A[2] * v[2], A[3] * v[0] + A[4] * v[1] + A[5] * v[2],
            A[6] * v[0] + A[7] * v[1] + A[8] * v[2])  # fmt: skip


def _angle(a: Vec, b: Vec) -> float:
    """Angle between unit vectors, stable near 0 and pi."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    x0, x1, x2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    return math.atan2(math.sqrt(x0 * x0 + x1 * x1 + x2 * x2), a0 * b0 + a1 * b1 + a2 * b2)


def subproblem1(axis: Vec, p: Vec, q: Vec) -> tuple[float, float]:
    """The angle about ``axis`` that turns ``p`` closest to ``q``, and how well defined it is: the smaller of
    the two vectors' lengths perpendicular to the axis (near 0 any angle fits equally well)."""
    a0, a1, a2 = axis
    sp = -(a0 * p[0] + a1 * p[1] + a2 * p[2])
    sq = -(a0 * q[0] + a1 * q[1] + a2 * q[2])
    p0, p1, p2 = p[0] + sp * a0, p[1] + sp * a1, p[2] + sp * a2
    q0, q1, q2 = q[0] + sq * a0, q[1] + sq * a1, q[2] + sq * a2
    theta = math.atan2(
        a0 * (p1 * q2 - p2 * q1) + a1 * (p2 * q0 - p0 * q2) + a2 * (p0 * q1 - p1 * q0), p0 * q0 + p1 * q1 + p2 * q2
    )
    return theta, min(math.sqrt(p0 * p0 + p1 * p1 + p2 * p2), math.sqrt(q0 * q0 + q1 * q1 + q2 * q2))


def subproblem2(a1: Vec, a2: Vec, p: Vec, q: Vec) -> tuple[list[tuple[float, float]], float]:
    """Both solutions ``(t1, t2)`` of ``R(a1, t1) R(a2, t2) p = q`` for unit vectors (a1 not parallel to a2),
    and how well ``t1`` is defined (the length of ``q`` perpendicular to ``a1``: 0 at the singular pose, where
    ``t1`` is free). When ``q`` is out of the pair's reach the two branches meet at the closest pose."""
    out, defined, _ = _subproblem2(a1, a2, p, q)
    return out, defined


def _subproblem2(a1: Vec, a2: Vec, p: Vec, q: Vec) -> tuple[list[tuple[float, float]], float, bool]:
    """:func:`subproblem2`, and whether ``q`` is within the pair's reach (then both branches solve it exactly)."""
    x0, x1, x2 = a1
    y0, y1, y2 = a2
    a12 = x0 * y0 + x1 * y1 + x2 * y2
    denom = a12 * a12 - 1.0
    a2p, a1q = y0 * p[0] + y1 * p[1] + y2 * p[2], x0 * q[0] + x1 * q[1] + x2 * q[2]
    alpha = (a12 * a2p - a1q) / denom
    beta = (a12 * a1q - a2p) / denom
    n0, n1, n2 = x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0
    nn = n0 * n0 + n1 * n1 + n2 * n2
    g2 = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * a12) / nn
    g = math.sqrt(max(g2, 0.0))
    b0, b1, b2 = alpha * x0 + beta * y0, alpha * x1 + beta * y1, alpha * x2 + beta * y2
    out = []
    for sg in (g, -g):  # sign * g, for the signs +1 and -1
        c = (b0 + sg * n0, b1 + sg * n1, b2 + sg * n2)
        out.append((subproblem1(a1, c, q)[0], subproblem1(a2, p, c)[0]))
    r0, r1, r2 = q[0] - a1q * x0, q[1] - a1q * x1, q[2] - a1q * x2
    return out, math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), g2 >= 0.0


def _wrap_near(theta: float, ref: float, lo: float, hi: float) -> tuple[float, bool]:
    """``theta`` plus the multiple of 2 pi nearest to ``ref`` inside [lo, hi], or nearest to ``ref`` (and
    False) when no turn of it is inside."""
    near = theta + TWO_PI * round((ref - theta) / TWO_PI)
    if lo - 1e-12 <= near <= hi + 1e-12:
        return near, True  # the turn nearest to ref is inside: nothing can beat it
    best, best_cost, inside = near, math.inf, False
    for k in (0.0, -1.0, 1.0, -2.0, 2.0):
        t = near + k * TWO_PI
        ok = lo - 1e-12 <= t <= hi + 1e-12
        cost = abs(t - ref) + (0.0 if ok else _NO_LIMIT)
        if cost < best_cost:
            best, best_cost, inside = t, cost, ok
    return best, inside


def _solve_spd(A: list[list[float]]) -> list[float]:
    """Solve the augmented symmetric positive definite system ``A = [M | b]`` (no pivoting needed)."""
    n = len(A)
    for i in range(n):
        piv = A[i][i]
        for r in range(i + 1, n):
            m = A[r][i] / piv
            if m:
                row_i, row_r = A[i], A[r]
                for c in range(i, n + 1):
                    row_r[c] -= m * row_i[c]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        x[i] = (A[i][n] - sum(A[i][c] * x[c] for c in range(i + 1, n))) / A[i][i]
    return x


def _vec(v: FloatArray) -> Vec:
    return (float(v[0]), float(v[1]), float(v[2]))


def _distance_to_line(x: Vec, point: Vec, axis: Vec) -> float:
    d = _add(x, point, -1.0)
    r = _add(d, axis, -_dot(axis, d))
    return math.sqrt(_dot(r, r))


class ArmSolver:
    """One chain's inverse kinematics on plain floats (built once per chain, see ``ArmChain.solve``)."""

    def __init__(self, chain: ArmChain) -> None:
        #: the joint-space continuity rule (module doc); None: the nearest candidate, however far
        self.continuity: Continuity | None = DEFAULT_CONTINUITY
        self.J = chain.n_joints
        self.n_upper = chain.n_upper
        self.axes = [_vec(a) for a in chain.axes]
        self.points = [_vec(p) for p in chain.points]
        self.shoulder, self.elbow, self.wrist = _vec(chain.shoulder), _vec(chain.elbow), _vec(chain.wrist)
        self.lower = [float(x) for x in chain.lower]
        self.upper = [float(x) for x in chain.upper]
        self.zero = [min(max(0.0, lo), hi) for lo, hi in zip(self.lower, self.upper, strict=True)]
        self.u0 = _unit(_add(self.elbow, self.shoulder, -1.0))
        self.f0 = _unit(_add(self.wrist, self.elbow, -1.0))
        self.closed_form, self.exact = self._layout()
        #: How far the upper-arm rotation's axis is from the upper arm itself (0 in the paper's layout), radians.
        self.offset = _angle(self.axes[2], self.u0) if self.closed_form else 0.0
        if self.offset > math.pi / 2:
            self.offset = math.pi - self.offset

    def _layout(self) -> tuple[bool, bool]:
        """Whether the closed form applies (the paper's layout: four joints, three before the elbow, the third
        about the upper arm's own axis within 10 degrees), and whether it is exact (the shoulder axes through
        the shoulder point, the elbow's through the elbow point); otherwise it only seeds least squares."""
        if self.J != 4 or self.n_upper != 3 or not math.isfinite(self.u0[0]) or not math.isfinite(self.f0[0]):
            return False, False
        a = self.axes
        if abs(_dot(a[2], self.u0)) < math.cos(math.radians(10.0)):
            return False, False
        if abs(_dot(a[0], a[1])) > 0.999 or abs(_dot(a[2], a[3])) > 0.999:
            return False, False
        d = _add(self.elbow, self.shoulder, -1.0)
        tol = 1e-9 * max(1.0, math.sqrt(_dot(d, d)))
        exact = (
            all(_distance_to_line(self.shoulder, self.points[i], a[i]) < tol for i in range(3))
            and _distance_to_line(self.elbow, self.points[3], a[3]) < tol
            and abs(abs(_dot(a[2], self.u0)) - 1.0) < 1e-12
        )
        return True, exact

    def _nearest(self, prev: list[float], tries: list[tuple[float, list[float]]]) -> list[float]:
        """Of poses that miss the target, one with the smallest miss; of those within 0.02 rad plus a quarter of
        it, the one nearest the previous pose (a target out of reach must not flip the arm between branches that
        miss it about equally)."""
        least = min(e for e, _ in tries)
        margin = 0.02 + 0.25 * least
        return min((c for e, c in tries if e <= least + margin), key=lambda c: self._distance(c, prev))

    def _distance(self, q: list[float], prev: list[float]) -> float:
        total = 0.0  # sum() of the squares, written out
        for a, b in zip(q, prev, strict=False):
            total += (a - b) ** 2
        return total

    def _clip(self, q: list[float]) -> list[float]:
        return [min(max(x, lo), hi) for x, lo, hi in zip(q, self.lower, self.upper, strict=True)]

    # -- forward kinematics on floats --------------------------------------------------------------------
    def _frames(self, q: list[float]) -> list[tuple[Mat, Vec]]:
        """Cumulative rigid motions ``x -> R x + t`` of joints ``0..k-1``, for k = 0..J."""
        # _rot_mat, _mv and _mul written out (the same expressions): this runs several times a frame
        A0, A1, A2, A3, A4, A5, A6, A7, A8 = R = _EYE
        t0 = t1 = t2 = 0.0
        out: list[tuple[Mat, Vec]] = [(R, (t0, t1, t2))]
        cos, sin = math.cos, math.sin
        for (x, y, z), (p0, p1, p2), qk in zip(self.axes, self.points, q, strict=False):
            c, sn = cos(qk), sin(qk)
            C = 1.0 - c
            B0, B1, B2 = c + x * x * C, x * y * C - z * sn, x * z * C + y * sn
            B3, B4, B5 = y * x * C + z * sn, c + y * y * C, y * z * C - x * sn
            B6, B7, B8 = z * x * C - y * sn, z * y * C + x * sn, c + z * z * C
            d0 = p0 - (B0 * p0 + B1 * p1 + B2 * p2)
            d1 = p1 - (B3 * p0 + B4 * p1 + B5 * p2)
            d2 = p2 - (B6 * p0 + B7 * p1 + B8 * p2)
            t0, t1, t2 = (A0 * d0 + A1 * d1 + A2 * d2 + t0, A3 * d0 + A4 * d1 + A5 * d2 + t1,
                          A6 * d0 + A7 * d1 + A8 * d2 + t2)  # fmt: skip
            A0, A1, A2, A3, A4, A5, A6, A7, A8 = R = (
                A0 * B0 + A1 * B3 + A2 * B6, A0 * B1 + A1 * B4 + A2 * B7, A0 * B2 + A1 * B5 + A2 * B8,
                A3 * B0 + A4 * B3 + A5 * B6, A3 * B1 + A4 * B4 + A5 * B7, A3 * B2 + A4 * B5 + A5 * B8,
                A6 * B0 + A7 * B3 + A8 * B6, A6 * B1 + A7 * B4 + A8 * B7, A6 * B2 + A7 * B5 + A8 * B8,
            )  # fmt: skip
            out.append((R, (t0, t1, t2)))
        return out

    def _positions(self, frames: list[tuple[Mat, Vec]]) -> tuple[Vec, Vec]:
        Re, te = frames[self.n_upper]
        Rw, tw = frames[-1]
        e0, e1, e2 = self.elbow
        w0, w1, w2 = self.wrist
        return (
            (Re[0] * e0 + Re[1] * e1 + Re[2] * e2 + te[0], Re[3] * e0 + Re[4] * e1 + Re[5] * e2 + te[1],
             Re[6] * e0 + Re[7] * e1 + Re[8] * e2 + te[2]),
            (Rw[0] * w0 + Rw[1] * w1 + Rw[2] * w2 + tw[0], Rw[3] * w0 + Rw[4] * w1 + Rw[5] * w2 + tw[1],
             Rw[6] * w0 + Rw[7] * w1 + Rw[8] * w2 + tw[2]),
        )  # fmt: skip

    def directions(self, q: list[float]) -> tuple[Vec, Vec, Vec, Vec]:
        elbow, wrist = self._positions(self._frames(q))
        return _unit(_add(elbow, self.shoulder, -1.0)), _unit(_add(wrist, elbow, -1.0)), elbow, wrist

    def error(self, q: list[float], u: Vec, f: Vec) -> float:
        uu, ff, _, _ = self.directions(q)
        return max(_angle(uu, u), _angle(ff, f))

    def _dls_step(
        self, cols: list[tuple[float, float, float, float, float, float]], err: list[float], lam: float,
        fixed: set[int],
    ) -> list[float]:
        """``(J^T J + lam I) step = J^T err`` over the joints not ``fixed`` (their steps are 0), by Gaussian
        elimination: J is 4 or so, where numpy would cost more than the arithmetic."""
        free = [i for i in range(self.J) if i not in fixed]
        e0, e1, e2, e3, e4, e5 = err
        A = []
        for r in free:  # the sums written out, from 0.0 as sum() starts (its int 0 is 0.0 here)
            a0, a1, a2, a3, a4, a5 = cols[r]
            row = []
            for c in free:
                b0, b1, b2, b3, b4, b5 = cols[c]
                dot = 0.0 + a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3 + a4 * b4 + a5 * b5
                row.append(dot + (lam if r == c else 0.0))
            row.append(0.0 + a0 * e0 + a1 * e1 + a2 * e2 + a3 * e3 + a4 * e4 + a5 * e5)
            A.append(row)
        x = _solve_spd(A) if free else []
        step = [0.0] * self.J
        for i, v in zip(free, x, strict=True):
            step[i] = v
        return step

    def refine(
        self, q: list[float], u: Vec, f: Vec, iterations: int, damping: float = 0.02, held: set[int] | None = None
    ) -> list[float]:
        """Damped least squares on the two segment directions, inside the limits at every step; the ``held``
        joints keep their values."""
        J = self.J
        lam = damping * damping
        for _ in range(iterations):
            frames = self._frames(q)
            elbow, wrist = self._positions(frames)
            du, dw = _add(elbow, self.shoulder, -1.0), _add(wrist, elbow, -1.0)
            lu, lf = math.sqrt(_dot(du, du)), math.sqrt(_dot(dw, dw))
            uu = (du[0] / lu, du[1] / lu, du[2] / lu)
            ff = (dw[0] / lf, dw[1] / lf, dw[2] / lf)
            err = [u[0] - uu[0], u[1] - uu[1], u[2] - uu[2], f[0] - ff[0], f[1] - ff[1], f[2] - ff[2]]
            if max(abs(e) for e in err) < 1e-10:
                break
            cols = []
            u0, u1, u2 = uu
            f0, f1, f2 = ff
            E0, E1, E2 = elbow
            W0, W1, W2 = wrist
            for i in range(J):  # _mv, _add, _cross and _dot written out (the same expressions)
                R, (t0, t1, t2) = frames[i]
                x, y, z = self.axes[i]
                w0 = R[0] * x + R[1] * y + R[2] * z
                w1 = R[3] * x + R[4] * y + R[5] * z
                w2 = R[6] * x + R[7] * y + R[8] * z
                x, y, z = self.points[i]  # joint i's axis now (w), and a point on it (p)
                p0 = R[0] * x + R[1] * y + R[2] * z + t0
                p1 = R[3] * x + R[4] * y + R[5] * z + t1
                p2 = R[6] * x + R[7] * y + R[8] * z + t2
                x, y, z = W0 - p0, W1 - p1, W2 - p2
                dw0, dw1, dw2 = w1 * z - w2 * y, w2 * x - w0 * z, w0 * y - w1 * x
                if i < self.n_upper:
                    x, y, z = E0 - p0, E1 - p1, E2 - p2
                    de0, de1, de2 = w1 * z - w2 * y, w2 * x - w0 * z, w0 * y - w1 * x
                else:
                    de0 = de1 = de2 = 0.0
                k = -(u0 * de0 + u1 * de1 + u2 * de2)
                x, y, z = dw0 - de0, dw1 - de1, dw2 - de2
                m = -(f0 * x + f1 * y + f2 * z)
                cols.append(((de0 + k * u0) / lu, (de1 + k * u1) / lu, (de2 + k * u2) / lu,
                             (x + m * f0) / lf, (y + m * f1) / lf, (z + m * f2) / lf))  # fmt: skip
            fixed = set(held) if held else set()
            step = self._dls_step(cols, err, lam, fixed)
            # A joint at a limit that the step pushes further out stays there; the others are solved without it.
            pinned = {
                i for i in range(J)
                if i not in fixed
                and ((q[i] <= self.lower[i] and step[i] < 0.0) or (q[i] >= self.upper[i] and step[i] > 0.0))
            }  # fmt: skip
            if pinned:
                step = self._dls_step(cols, err, lam, fixed | pinned)
            moved = [min(max(q[i] + step[i], self.lower[i]), self.upper[i]) for i in range(J)]
            if max(abs(moved[i] - q[i]) for i in range(J)) < 1e-9:  # converged, or pinned at the limits
                return moved
            q = moved
        return q

    # -- the closed form ----------------------------------------------------------------------------------
    def _candidates(
        self, u: Vec, f: Vec, prev: list[float], tol: float
    ) -> tuple[list[list[float]], set[int], bool]:
        """The closed form's solutions, which joints it held at their previous values (singular poses), and
        whether every subproblem was within its pair's reach (then every candidate is an exact solution)."""
        a = self.axes
        held: set[int] = set()
        shoulder, defined, exact = _subproblem2(a[0], a[1], self.u0, u)
        if defined < tol:  # gimbal lock: the first shoulder angle is free; keep it
            t1 = subproblem1(a[1], self.u0, _rot(a[0], -prev[0], u))[0]
            shoulder = [(prev[0], t1)]
            held.add(0)
        # Straight (or folded) elbow, judged on the target itself: the upper-arm rotation is free; keep it. A
        # chain whose rotation axis is off its upper arm (Poppy) is singular that much further out.
        zone = math.sin(min(tol + 2.0 * self.offset, math.pi / 2))
        uf = _cross(u, f)
        straight = math.sqrt(_dot(uf, uf)) < zone
        if straight:
            held.add(2)
        out: list[list[float]] = []
        for t0, t1 in shoulder:
            f_loc = _rot(a[1], -t1, _rot(a[0], -t0, f))  # the forearm in the upper arm's zero-pose frame
            if straight:
                elbow = [(prev[2], subproblem1(a[3], self.f0, _rot(a[2], -prev[2], f_loc))[0])]
            else:
                elbow, _, reached = _subproblem2(a[2], a[3], self.f0, f_loc)
                exact = exact and reached
            out.extend([t0, t1, t2, t3] for t2, t3 in elbow)
        return out, held, exact

    def _from_seeds(
        self, inside: list[list[float]], outside: list[list[float]], held: set[int], u: Vec, f: Vec,
        prev: list[float],
    ) -> list[float]:
        """The pose the closed form's candidates lead to: exact ones as they are, seeds refined."""
        if self.exact:
            if inside:
                return min(inside, key=lambda c: self._distance(c, prev))
            return self._out_of_reach(outside, held, u, f, prev)
        # the closed form only seeds: refine the seeds nearest the previous pose first, take the first that lands
        refined: list[tuple[float, list[float]]] = []
        for c in sorted(inside, key=lambda c: self._distance(c, prev)) + outside:
            q = self.refine(self._clip(c), u, f, iterations=12, held=held)
            e = self.error(q, u, f)
            if e < 1e-6:
                return q
            refined.append((e, q))
        return self._nearest(prev, refined)

    def _out_of_reach(
        self, outside: list[list[float]], held: set[int], u: Vec, f: Vec, prev: list[float]
    ) -> list[float]:
        """Nothing inside the limits: the nearest reachable pose, refined from the two candidates that miss least
        once pulled inside the limits, and from the previous pose (which keeps a pose held at a limit there)."""
        seeds = sorted((self._clip(c) for c in outside), key=lambda c: self.error(c, u, f))[:2]
        tries = [self.refine(c, u, f, iterations=10, held=held) for c in [*seeds, self._clip(prev)]]
        return self._nearest(prev, [(self.error(c, u, f), c) for c in tries])

    def solve_one(
        self, u: Vec, f: Vec, prev: list[float], singular_tol: float, reach_tol: float, need_error: bool = True,
        continuous: bool = False,
    ) -> tuple[list[float], bool, float]:  # fmt: skip
        """``q``, whether the pose was reached, and its error. ``need_error`` False: a pose the exact closed
        form solved inside the limits with nothing held is reached by construction, and its error (a forward
        kinematics pass) is not computed (NaN); everything else is the same. ``continuous``: ``prev`` is the
        pose the arm is at (the last frame's solution), so the continuity rule applies (module doc)."""
        q, reached, err = self._solve_nearest(u, f, prev, singular_tol, reach_tol, need_error)
        rule = self.continuity
        if not continuous or rule is None or self._step(q, prev) <= rule.max_step:
            return q, reached, err
        return self._continue(q, u, f, prev, reach_tol, rule)

    def _step(self, q: list[float], prev: list[float]) -> float:
        return max(abs(a - b) for a, b in zip(q, prev, strict=False))

    def _continue(
        self, q: list[float], u: Vec, f: Vec, prev: list[float], reach_tol: float, rule: Continuity
    ) -> tuple[list[float], bool, float]:
        """``q`` is more than ``rule.max_step`` from ``prev``: stay on the previous branch while it misses by at
        most ``rule.hold_error``, else move towards ``q`` by ``rule.max_step`` (module doc)."""
        start = self._clip(prev)
        stay = self.refine(start, u, f, iterations=10)
        step_stay = self._step(stay, prev)
        if step_stay > rule.max_step:  # least squares went far too: the part of its way a frame allows
            stay = self._towards(start, stay, rule.max_step)
        err_stay = self.error(stay, u, f)
        if err_stay <= rule.hold_error:
            return stay, err_stay <= reach_tol, err_stay
        moved = self._towards(start, q, rule.max_step)
        err = self.error(moved, u, f)
        # the joints that reached their goal may do better for the pose while the others travel
        travelling = {i for i in range(self.J) if abs(q[i] - start[i]) > rule.max_step}
        if len(travelling) < self.J:
            best = self._towards(start, self.refine(moved, u, f, iterations=6, held=travelling), rule.max_step)
            err_best = self.error(best, u, f)
            if err_best < err:
                moved, err = best, err_best
        return moved, err <= reach_tol, err

    def _towards(self, start: list[float], goal: list[float], step: float) -> list[float]:
        """From ``start`` towards ``goal``, each joint by at most ``step``."""
        return self._clip([a + min(max(b - a, -step), step) for a, b in zip(start, goal, strict=True)])

    def _solve_nearest(
        self, u: Vec, f: Vec, prev: list[float], singular_tol: float, reach_tol: float, need_error: bool
    ) -> tuple[list[float], bool, float]:
        """The candidate nearest the previous pose (module doc), however far it is from it."""
        if not self.closed_form:  # any other chain: least squares from the previous pose
            q = self.refine(self._clip(prev), u, f, iterations=30)
        else:
            inside: list[list[float]] = []
            outside: list[list[float]] = []
            cands, held, exact = self._candidates(u, f, prev, singular_tol)
            limits = list(zip(prev, self.lower, self.upper, strict=True))
            for cand in cands:
                q_c = []
                all_in = True
                for theta, (ref, lo, hi) in zip(cand, limits, strict=True):
                    near = theta + TWO_PI * round((ref - theta) / TWO_PI)  # _wrap_near's first answer, inline
                    if not lo - 1e-12 <= near <= hi + 1e-12:
                        near, ok = _wrap_near(theta, ref, lo, hi)
                        all_in = all_in and ok
                    q_c.append(near)
                (inside if all_in else outside).append(q_c)
            q = self._from_seeds(inside, outside, held, u, f, prev)
            if not need_error and self.exact and inside and exact and not held:
                return q, True, math.nan  # an exact solution inside the limits: its error is rounding
            if held:  # a held angle costs up to the tolerance, plus the chain's own elbow offset
                reach_tol = max(reach_tol, singular_tol + 3.0 * self.offset)
                err = self.error(q, u, f)
                if err > reach_tol:  # holding made it unreachable: let the angle go
                    free = self._from_seeds([], [self._clip(c) for c in inside + outside], set(), u, f, prev)
                    err_free = self.error(free, u, f)
                    if err_free < err:
                        q, err = free, err_free
                return q, err <= reach_tol, err
        err = self.error(q, u, f)
        return q, err <= reach_tol, err


def solve_arm(
    chain: ArmChain,
    upper_dir: FloatArray,
    fore_dir: FloatArray,
    q_prev: FloatArray | None = None,
    *,
    singular_tol: float = 0.05,
    reach_tol: float = 0.05,
    continuous: bool = False,
) -> IKResult:
    """See ``ArmChain.solve``. Poses whose directions are not finite keep ``q_prev`` and are unreachable.
    ``continuous``: ``q_prev`` is where the arm is, and the solver's continuity rule applies (module doc)."""
    solver = chain.solver
    if q_prev is not None and np.ndim(upper_dir) == np.ndim(fore_dir) == np.ndim(q_prev) == 1:
        return _solve_single(solver, upper_dir, fore_dir, q_prev, singular_tol, reach_tol, continuous)
    u_in = np.asarray(upper_dir, dtype=np.float64)
    f_in = np.asarray(fore_dir, dtype=np.float64)
    prev_in = np.asarray(chain.zero if q_prev is None else q_prev, dtype=np.float64)
    lead = np.broadcast_shapes(u_in.shape[:-1], f_in.shape[:-1], prev_in.shape[:-1])
    U = np.broadcast_to(u_in, (*lead, 3)).reshape(-1, 3).tolist()
    F = np.broadcast_to(f_in, (*lead, 3)).reshape(-1, 3).tolist()
    P = np.broadcast_to(prev_in, (*lead, chain.n_joints)).reshape(-1, chain.n_joints).tolist()
    qs, ok, errs = [], [], []
    for u, f, prev in zip(U, F, P, strict=True):
        uu, ff = _unit((u[0], u[1], u[2])), _unit((f[0], f[1], f[2]))
        if not all(math.isfinite(x) for x in (*uu, *ff)):
            qs.append(prev)
            ok.append(False)
            errs.append(math.nan)
            continue
        q, reached, err = solver.solve_one(uu, ff, prev, singular_tol, reach_tol, continuous=continuous)
        qs.append(q)
        ok.append(reached)
        errs.append(err)
    return IKResult(
        q=np.array(qs, dtype=np.float64).reshape(*lead, chain.n_joints),
        reachable=np.array(ok, dtype=bool).reshape(lead),
        error=np.array(errs, dtype=np.float64).reshape(lead),
    )


def _solve_single(
    solver: ArmSolver, u: FloatArray, f: FloatArray, prev: FloatArray, singular_tol: float, reach_tol: float,
    continuous: bool,
) -> IKResult:  # fmt: skip
    """One pose, without the broadcasting."""
    q, reached, err = solve_floats(
        solver, (float(u[0]), float(u[1]), float(u[2])), (float(f[0]), float(f[1]), float(f[2])),
        [float(x) for x in prev], singular_tol, reach_tol, continuous=continuous,
    )  # fmt: skip
    return IKResult(q=np.array(q, dtype=np.float64), reachable=np.array(reached), error=np.array(err))


def solve_floats(
    solver: ArmSolver, u: Vec, f: Vec, prev: list[float], singular_tol: float = 0.05, reach_tol: float = 0.05,
    need_error: bool = True, continuous: bool = False,
) -> tuple[list[float], bool, float]:  # fmt: skip
    """``ArmChain.solve`` of one pose on Python floats (the pipeline's case): ``q``, whether it was reached, and
    its error (see ``ArmSolver.solve_one`` for ``need_error`` and ``continuous``). Directions need not be unit;
    not finite ones keep ``prev`` and are unreachable."""
    uu, ff = _unit(u), _unit(f)
    if not all(math.isfinite(x) for x in (*uu, *ff)):
        return list(prev), False, math.nan
    return solver.solve_one(uu, ff, prev, singular_tol, reach_tol, need_error, continuous)


def solve_path(
    chain: ArmChain, upper_dirs: FloatArray, fore_dirs: FloatArray, q0: FloatArray | None = None,
    continuous: bool = False, **kw: float,
) -> IKResult:  # fmt: skip
    """Solve a sequence (T, 3) frame by frame, each frame's previous pose being the last solution.
    ``continuous``: the arm moves along the path (the pipeline's case), so the solver's continuity rule applies
    from the second frame on (``q0`` only chooses the first frame's branch)."""
    T = upper_dirs.shape[0]
    qs = np.empty((T, chain.n_joints))
    ok = np.empty(T, dtype=bool)
    err = np.empty(T)
    prev = chain.zero if q0 is None else np.asarray(q0, dtype=np.float64)
    for t in range(T):
        r = solve_arm(chain, upper_dirs[t], fore_dirs[t], prev, continuous=continuous and t > 0, **kw)
        qs[t], ok[t], err[t] = r.q, r.reachable, r.error
        prev = r.q
    return IKResult(q=qs, reachable=ok, error=err)

"""An arm as a chain of revolute joints, and its forward kinematics.

The chain is stored the way it is drawn at its zero pose (product of exponentials): each joint is a unit axis in
the body frame and a point on that axis, both at the zero pose; the shoulder, elbow and wrist are points at the
zero pose. A pose ``q`` (radians, one per joint, in chain order) rotates everything after joint ``i`` about
joint ``i``'s axis, proximal joints first. The shoulder is a point of the torso (it does not move); the first
``n_upper`` joints move the elbow, every joint moves the wrist. Conventions: docs/kinematics.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from telearm.kinematics.ik import ArmSolver, IKResult, solve_arm
from telearm.kinematics.rotation import apply, axis_angle_matrix, cross, unit

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ArmSegments:
    """Where an arm is: unit directions of its segments and positions of its joints, in the body frame.

    ``upper`` points from the shoulder to the elbow, ``fore`` from the elbow to the wrist (unit vectors,
    (..., 3)); ``elbow``, ``wrist`` and ``shoulder`` are positions in metres, (..., 3).
    """

    upper: FloatArray
    fore: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    shoulder: FloatArray


@dataclass(frozen=True, eq=False)
class ArmChain:
    """One arm: joints (axes and points at the zero pose, limits) and the shoulder, elbow and wrist points.

    ``joint_names`` are channel names, ``<side>.<joint>`` (e.g. ``right.shoulder_pitch``); ``lower``/``upper``
    are the joint limits in radians. ``n_upper`` is how many of the joints (the first ones) sit between the
    torso and the elbow.
    """

    side: str
    joint_names: tuple[str, ...]
    axes: FloatArray
    points: FloatArray
    shoulder: FloatArray
    elbow: FloatArray
    wrist: FloatArray
    n_upper: int
    lower: FloatArray
    upper: FloatArray
    source: str = ""
    #: Joint names as the robot's own description spells them (URDF joint names), if it has any.
    native_names: tuple[str, ...] = field(default=())
    _solver: ArmSolver | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        J = len(self.joint_names)
        for name, shape in (("axes", (J, 3)), ("points", (J, 3)), ("lower", (J,)), ("upper", (J,))):
            if np.shape(getattr(self, name)) != shape:
                raise ValueError(f"{self.source}: arm {self.side}: '{name}' must have shape {shape}")
        if not 0 < self.n_upper <= J:
            raise ValueError(f"{self.source}: arm {self.side}: n_upper must be 1..{J}, got {self.n_upper}")
        if not np.all(self.lower <= self.upper):
            raise ValueError(f"{self.source}: arm {self.side}: every lower limit must be <= its upper limit")

    @property
    def solver(self) -> ArmSolver:
        """The inverse kinematics of this chain (built on first use)."""
        if self._solver is None:
            object.__setattr__(self, "_solver", ArmSolver(self))
        assert self._solver is not None
        return self._solver

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def upper_length(self) -> float:
        return float(np.linalg.norm(self.elbow - self.shoulder))

    @property
    def fore_length(self) -> float:
        return float(np.linalg.norm(self.wrist - self.elbow))

    @property
    def zero(self) -> FloatArray:
        """The zero pose, or the nearest pose inside the limits when zero itself is outside them."""
        return np.clip(np.zeros(self.n_joints), self.lower, self.upper)

    def with_limits(self, lower: FloatArray, upper: FloatArray) -> ArmChain:
        """The same chain with other joint limits (radians)."""
        return replace(self, lower=np.asarray(lower, dtype=np.float64), upper=np.asarray(upper, dtype=np.float64))

    def within_limits(self, q: FloatArray, tol: float = 1e-9) -> NDArray[np.bool_]:
        """Per pose (...,): every joint inside its limits."""
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=-1)  # type: ignore[no-any-return]

    def _frames(self, q: FloatArray) -> list[tuple[FloatArray, FloatArray]]:
        """Cumulative rigid motions ``x -> R x + t`` of joints ``0..k-1``, for k = 0..J."""
        q = np.asarray(q, dtype=np.float64)
        if q.shape[-1:] != (self.n_joints,):
            raise ValueError(f"arm {self.side}: a pose needs {self.n_joints} joint angles, got shape {q.shape}")
        lead = q.shape[:-1]
        R = np.broadcast_to(np.eye(3), (*lead, 3, 3))
        t = np.zeros((*lead, 3))
        out = [(R, t)]
        for i in range(self.n_joints):
            Ri = axis_angle_matrix(self.axes[i], q[..., i])
            p = self.points[i]
            t = apply(R, p - apply(Ri, p)) + t
            R = R @ Ri
            out.append((R, t))
        return out

    def fk(self, q: FloatArray) -> ArmSegments:
        """Segment directions and joint positions of poses ``q`` (..., J) radians."""
        frames = self._frames(q)
        Re, te = frames[self.n_upper]
        Rw, tw = frames[-1]
        elbow = apply(Re, self.elbow) + te
        wrist = apply(Rw, self.wrist) + tw
        shoulder = np.broadcast_to(self.shoulder, elbow.shape)
        return ArmSegments(unit(elbow - shoulder), unit(wrist - elbow), elbow, wrist, shoulder)

    def joint_positions(self, q: FloatArray) -> FloatArray:
        """Each joint's position (on its axis) at poses ``q`` (..., J): (..., J, 3) metres, body frame."""
        frames = self._frames(q)
        return np.stack([apply(R, self.points[i]) + t for i, (R, t) in enumerate(frames[:-1])], axis=-2)

    def jacobian(self, q: FloatArray) -> tuple[ArmSegments, FloatArray]:
        """FK at ``q`` and the derivative of ``(upper, fore)`` (6 numbers) by each joint: (..., 6, J)."""
        frames = self._frames(q)
        Re, te = frames[self.n_upper]
        Rw, tw = frames[-1]
        elbow = apply(Re, self.elbow) + te
        wrist = apply(Rw, self.wrist) + tw
        shoulder = np.broadcast_to(self.shoulder, elbow.shape)
        du, dw = elbow - shoulder, wrist - elbow
        lu = np.linalg.norm(du, axis=-1, keepdims=True)
        lf = np.linalg.norm(dw, axis=-1, keepdims=True)
        u, f = du / lu, dw / lf
        cols = []
        for i in range(self.n_joints):
            R, t = frames[i]
            w = apply(R, self.axes[i])  # joint i's axis now
            p = apply(R, self.points[i]) + t  # and a point on it
            d_wrist = cross(w, wrist - p)
            d_elbow = cross(w, elbow - p) if i < self.n_upper else np.zeros_like(d_wrist)
            d_u = (d_elbow - u * np.sum(u * d_elbow, axis=-1, keepdims=True)) / lu
            d_fv = d_wrist - d_elbow
            d_f = (d_fv - f * np.sum(f * d_fv, axis=-1, keepdims=True)) / lf
            cols.append(np.concatenate([d_u, d_f], axis=-1))
        return ArmSegments(u, f, elbow, wrist, shoulder), np.stack(cols, axis=-1)

    def solve(
        self,
        upper_dir: FloatArray,
        fore_dir: FloatArray,
        q_prev: FloatArray | None = None,
        *,
        singular_tol: float = 0.05,
        reach_tol: float = 0.05,
    ) -> IKResult:
        """Joint angles that put the upper arm along ``upper_dir`` and the forearm along ``fore_dir``.

        Directions (..., 3) in the body frame (need not be unit); ``q_prev`` (..., J) the previous solution
        (the zero pose if None): of the exact solutions inside the limits the one nearest to it is returned,
        and within ``singular_tol`` radians of a singular pose the free angle keeps its previous value.
        When no solution is inside the limits the nearest reachable pose comes back, flagged unreachable.
        Details: telearm.kinematics.ik.
        """
        return solve_arm(self, upper_dir, fore_dir, q_prev, singular_tol=singular_tol, reach_tol=reach_tol)

"""The ``kinematic`` retargeter: the robot's joint angles that point its arms where the operator's arms point.

Per frame: the tracking gate (``telearm.pose.gate``) rejects arm joints no arm could have produced; the arm
pose (``telearm.pose``) gives each upper arm's and forearm's unit direction in the operator's torso frame;
the robot's own arm chain (``telearm.kinematics``, ``ArmChain.solve``) turns them into joint angles, from the
previous solution, so the angles are signed and continuous (no folds; at a straight elbow the upper-arm
rotation is free and is held; out of reach: the nearest reachable pose, counted). Channels are the robot's
joint names (``right.shoulder_pitch``, ...) in degrees; the servo map drives each servo from its joint.

Filtering happens where it is well defined: on the operator's segment directions, before the solve
(``direction_filter``: any registered filter on the 12 components, then renormalised: on the sphere, for the
small steps between frames), never on joint angles, which near a singular pose (a straight elbow, the
shoulder's gimbal) can swing far for a small change of direction, nor on the paper's folded angles. The
joint angles then go to the servo map as they are (the pipeline's own filter is ``none`` on this path).

Confidence per joint: the joints between the torso and the elbow (``ArmChain.n_upper``) set the upper arm's
direction alone, so they carry the upper arm's confidence; the rest also need the forearm (the lower of the
two). A joint whose segments are unconfident is NaN with confidence 0, so its servo holds. While only the
forearm is missing, the solve uses the last confident forearm direction (the held joints stay where they were).

The gate and the solver keep state: ``frame`` (live) and ``sequence`` (a whole recording from a fresh state)
give the same numbers. ``compute`` has no timestamps, so it runs the gate without its speed test.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.angles import AngleSequence
from telearm.filters.base import Filter
from telearm.kinematics import ArmChain, RobotModel
from telearm.kinematics.ik import solve_floats
from telearm.pose.arm_pose import ARMS, SEGMENTS, arm_pose, arm_pose_floats
from telearm.pose.body_frame import FRAME_JOINTS
from telearm.pose.gate import TrackingGate
from telearm.skeleton import JointSet, Skeleton, SkeletonSequence
from telearm.vectorize.base import Vectorizer

FloatArray = NDArray[np.float64]

#: Filter parameters for signed, continuous channels (direction components here, or joint angles): the
#: ``telearm`` filter's fold is made for the paper's unsigned 0..180 angles and would reflect -0.5 to +0.5 (or a
#: joint angle of -30 degrees to +30), so it is off. Any other filter runs as given.
CONTINUOUS_FILTER_PARAMS: dict[str, dict[str, Any]] = {"telearm": {"fold_angles": False}}
#: Filters made for the paper's angles only: ``paper-lkf``'s minDetect step adds or subtracts ExpM degrees
#: around a threshold of 27.5 degrees, which means nothing on a direction's components.
PAPER_ONLY_FILTERS: frozenset[str] = frozenset({"paper-lkf"})


def continuous_filter_params(filter_name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """``params`` with :data:`CONTINUOUS_FILTER_PARAMS` filled in where not given explicitly."""
    return CONTINUOUS_FILTER_PARAMS.get(filter_name, {}) | dict(params)


#: The direction filter's channels: the 12 components of the four segments' directions.
_DIRECTION_CHANNELS = tuple(f"{seg}.{c}" for seg in SEGMENTS for c in "xyz")

_NAN3 = (math.nan, math.nan, math.nan)


def _unit_rows(flat: list[float]) -> list[Sequence[float] | None]:
    """The filtered 12 components as four unit directions (``body_frame.unit`` on floats: None where a
    direction's length is (nearly) zero or not finite)."""
    out: list[Sequence[float] | None] = []
    for i in (0, 3, 6, 9):
        x, y, z = flat[i], flat[i + 1], flat[i + 2]
        n = math.sqrt(x * x + y * y + z * z)
        out.append((x / n, y / n, z / n) if n > 1e-9 else None)
    return out


_ARM_INPUTS = (
    "ShoulderRight", "ElbowRight", "WristRight", "HandRight", "ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft",
)  # fmt: skip


@dataclass
class RetargetCounters:
    """Per arm: frames solved, and frames whose pose the robot could not reach (the gate counts its own)."""

    unreachable: dict[str, int] = field(default_factory=dict)
    solved: dict[str, int] = field(default_factory=dict)


class KinematicRetargeter(Vectorizer):
    """Operator segment directions -> the robot's joint angles (module docstring)."""

    stateful = True

    def __init__(
        self,
        model: RobotModel,
        gate: TrackingGate | None = None,
        use_gate: bool = True,
        direction_filter: Filter | None = None,
    ) -> None:
        self.model = model
        self.direction_filter = direction_filter
        self.arms: list[tuple[str, ArmChain]] = [(side, model.arms[side]) for side in ARMS if side in model.arms]
        if not self.arms:
            raise ValueError(f"robot {model.name} has no arm chains: the kinematic retargeter needs [arm.*]")
        self.channels = tuple(n for _, chain in self.arms for n in chain.joint_names)
        self.inputs = tuple(dict.fromkeys(FRAME_JOINTS + _ARM_INPUTS))
        self.gate = gate if gate is not None else TrackingGate()
        self.use_gate = bool(use_gate)
        seg = {"right": (0, 1), "left": (2, 3)}
        self._plan = []
        start = 0
        for side, chain in self.arms:
            n = chain.n_joints
            self._plan.append((side, chain, seg[side][0], seg[side][1], slice(start, start + n), chain.n_upper))
            start += n
        self.reset()

    def reset(self) -> None:
        self.gate.reset()
        if self.direction_filter is not None:
            self.direction_filter.reset()
        self._q: dict[str, list[float]] = {side: chain.zero.tolist() for side, chain in self.arms}
        #: sides solved since the reset: from then on ``_q`` is where the arm is, and the solver's continuity
        #: rule (docs/kinematics.md) holds each frame's joint motion near it
        self._solved: set[str] = set()
        self._fore: dict[str, Sequence[float] | None] = {side: None for side, _ in self.arms}
        self.counters = RetargetCounters(
            unreachable={side: 0 for side, _ in self.arms}, solved={side: 0 for side, _ in self.arms}
        )
        self.last_unreachable = 0  #: arms out of reach in the last frame
        self._rejected_pf = np.zeros(0, dtype=np.int64)
        self._unreachable_pf = np.zeros((0, len(self.arms)), dtype=np.int64)
        self._unreachable_arms = [False] * len(self.arms)

    def events(self) -> dict[str, int]:
        """Arm joints the gate rejected and arms out of reach, in the last frame."""
        return {"rejected": self.gate.last_rejected, "unreachable": self.last_unreachable}

    def events_per_frame(self) -> dict[str, NDArray[np.int64]]:
        """Per frame of the last ``sequence``: ``rejected``, ``unreachable`` (arms), ``unreachable.<side>``."""
        out = {"rejected": self._rejected_pf, "unreachable": self._unreachable_pf.sum(axis=1)}
        for k, (side, _) in enumerate(self.arms):
            out[f"unreachable.{side}"] = self._unreachable_pf[:, k]
        return out

    # -- one frame -------------------------------------------------------------------------------------

    @property
    def causal(self) -> bool:
        """False when the direction filter is an offline smoother (then only ``sequence`` works)."""
        return self.direction_filter is None or self.direction_filter.causal

    def step(
        self, t: float, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray]:
        """Joint angles (K,) degrees and confidences (K,) for one frame at ``t`` seconds (NaN: no speed test)."""
        pos = np.asarray(positions, dtype=np.float64)
        conf = np.asarray(confidence, dtype=np.float64)
        if self.use_gate:
            conf = self.gate.step(t, pos, conf, joint_set)
        dirs, seg_conf, _ = arm_pose_floats(pos, conf, joint_set)
        if self.direction_filter is not None:
            flat = np.array([v for d in dirs for v in (_NAN3 if d is None else d)])
            c12 = np.array([c for c in seg_conf for _ in range(3)])
            dirs = _unit_rows(self.direction_filter.step(t, flat, c12).tolist())
        values, out_conf = self._solve(dirs, seg_conf)
        return np.array(values), np.array(out_conf)

    def _solve(
        self, directions: list[Sequence[float] | None], seg_conf: list[float]
    ) -> tuple[list[float], list[float]]:
        """Joint angles and confidences from one frame's segment directions (4: unit (x, y, z), or None where
        a segment has none) and confidences (4), on Python floats."""
        values = [math.nan] * len(self.channels)
        out_conf = [0.0] * len(self.channels)
        self.last_unreachable = 0
        isfinite = math.isfinite
        finite = [d is not None and isfinite(d[0] + d[1] + d[2]) for d in directions]  # NaN or inf anywhere: not
        for k, (side, chain, iu, if_, cols, n_upper) in enumerate(self._plan):
            self._unreachable_arms[k] = False
            cu, cf = seg_conf[iu], seg_conf[if_]
            if cu <= 0.0 or not finite[iu]:
                continue
            up = directions[iu]
            assert up is not None
            fore: Sequence[float]
            if cf > 0.0 and finite[if_]:
                fore = directions[if_]  # type: ignore[assignment]
                self._fore[side] = fore
            else:
                cf = 0.0
                last = self._fore[side]
                fore = last if last is not None else up
            u, f = (up[0], up[1], up[2]), (fore[0], fore[1], fore[2])
            q, reachable, _ = solve_floats(
                chain.solver, u, f, self._q[side], need_error=False, continuous=side in self._solved
            )
            if cf <= 0.0 and chain.solver.continuity is not None:
                # the forearm's joints are not sent this frame: the rule's next step starts where their servos are
                q = [*q[:n_upper], *self._q[side][n_upper:]]
            self._q[side] = q
            self._solved.add(side)
            self.counters.solved[side] += 1
            if not reachable:
                self.counters.unreachable[side] += 1
                self.last_unreachable += 1
                self._unreachable_arms[k] = True
            c_fore = min(cu, cf)
            for j, col in enumerate(range(cols.start, cols.stop)):
                c = cu if j < n_upper else c_fore
                values[col] = math.degrees(q[j]) if c > 0 else math.nan
                out_conf[col] = c
        return values, out_conf

    def frame_values(self, skeleton: Skeleton) -> tuple[FloatArray, FloatArray]:
        return self.step(skeleton.timestamp, skeleton.positions, skeleton.confidence, skeleton.joint_set)

    def sequence(self, seq: SkeletonSequence, *, fresh: bool = True) -> AngleSequence:
        """A whole recording from a fresh state: the same numbers as ``frame`` on each frame in turn (the same
        per-frame arithmetic; an offline smoother as the direction filter works here, on the whole recording).
        ``fresh=False`` continues from the last call's state, so consecutive chunks give the same numbers."""
        if fresh:
            self.reset()
        n = len(seq)
        conf_in = seq.confidence
        rejected = np.zeros(n, dtype=np.int64)
        if self.use_gate:
            gated, rejected = self.gate.run(seq, fresh=fresh)
            conf_in = gated.confidence
        # the arm pose of every frame at once: arm_pose_floats' kernel on arrays, the same bits
        # (tests/pose/test_pose_one_frame.py); NaN directions exactly where a segment's confidence is 0
        pose = arm_pose(seq.positions, conf_in, seq.joint_set)
        seg_conf: list[list[float]] = pose.confidence.tolist()
        directions: list[list[Sequence[float] | None]]
        if self.direction_filter is not None:
            flat = pose.directions.reshape(n, 12)
            c12 = np.repeat(pose.confidence, 3, axis=1)
            smooth = self.direction_filter.run(
                AngleSequence(seq.timestamps, flat, c12, _DIRECTION_CHANNELS), fresh=fresh
            )
            directions = [_unit_rows(row) for row in smooth.values.tolist()]
        else:
            directions = [
                [d if c > 0.0 else None for d, c in zip(dirs, confs, strict=True)]
                for dirs, confs in zip(pose.directions.tolist(), seg_conf, strict=True)
            ]
        values = np.empty((n, len(self.channels)))
        conf = np.empty_like(values)
        unreachable = np.zeros((n, len(self.arms)), dtype=np.int64)
        for i in range(n):
            values[i], conf[i] = self._solve(directions[i], seg_conf[i])
            unreachable[i] = self._unreachable_arms
        self._rejected_pf, self._unreachable_pf = rejected, unreachable
        return AngleSequence(seq.timestamps, values, conf, self.channels)

    def compute(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray]:
        """Frames ``(J, 3)`` or ``(T, J, 3)`` in order, continuing the current state; without timestamps, so the
        gate's speed test is off (use ``frame``/``sequence`` for that)."""
        p = np.asarray(positions, dtype=np.float64)
        c = np.asarray(confidence, dtype=np.float64)
        if p.ndim == 2:
            return self.step(math.nan, p, c, joint_set)
        flat_p = p.reshape(-1, *p.shape[-2:])
        flat_c = c.reshape(-1, c.shape[-1])
        out = [self.step(math.nan, a, b, joint_set) for a, b in zip(flat_p, flat_c, strict=True)]
        lead = p.shape[:-2]
        values = np.stack([o[0] for o in out]).reshape(*lead, len(self.channels))
        conf = np.stack([o[1] for o in out]).reshape(*lead, len(self.channels))
        return values, conf

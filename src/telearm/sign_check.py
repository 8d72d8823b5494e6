"""The mapping's signs on the live robot: the operator's T-pose and arms-forward must move the robot's arms the
same way, servo by servo.

For each captured pose the robot's commands are what the pipeline would send (the kinematic retargeter's
solve on the captured segment directions, then the servo map with its limits). Forward kinematics of those
commands says where each robot segment ends up: a segment that cannot follow the operator is reported with the
servos whose limits stop it (widened, the arm would follow better). Then each servo that the pose moves is
moved alone, slowly, towards its pose value while the user watches: forward kinematics of that one command says
which segment should swing from where to where ("right upper arm: from pointing down to pointing right"), and
the user answers ``y`` or ``n``. Where a pose cannot be reached at all but would be with one servo turning the
other way (a servo mounted reversed whose stops were marked on the side its sign never asks for), that servo
is moved alone the other way, inside its limits, and a ``y`` confirms it is reversed. A servo that turns the
wrong way gets ``invert`` flipped, with the trim that keeps its rest pose where calibration put it. Only the
robot can tell which way a servo really turns: the robot file's numbers agree with themselves by
construction, so the user's eyes are the check.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from telearm.calibration import JOG_SPEED, rest_trim
from telearm.kinematics import RobotModel
from telearm.kinematics.model import model_from_robot
from telearm.pose.arm_pose import SEGMENTS
from telearm.pose.named_poses import LABELS
from telearm.protocols import WireProtocol, make_protocol
from telearm.servo import ServoMap
from telearm.vectorize.kinematic import KinematicRetargeter

FloatArray = NDArray[np.float64]

#: Poses whose commands are checked, in order (arms down is the rest pose: nothing to check there).
CHECK_POSES: tuple[str, ...] = ("t_pose", "arms_forward", "elbows_bent")
#: A servo the pose moves by less than this (degrees) is not asked about in that pose.
MIN_MOVE_DEG = 10.0
#: A robot segment farther than this (degrees) from the operator's, by forward kinematics, is reported.
FOLLOW_TOLERANCE_DEG = 20.0

_AXES = (("right", "left"), ("up", "down"), ("back", "forward"))  # the robot's own: body frame +x, +y, +z


def describe(v: FloatArray) -> str:
    """A direction in the body frame in words: its largest components ("down", "out to the right and up")."""
    v = np.asarray(v, dtype=np.float64)
    if not np.isfinite(v).all():
        return "unknown"
    order = np.argsort(-np.abs(v))
    words = [_AXES[i][0 if v[i] > 0 else 1] for i in order if abs(v[i]) >= 0.38]  # > ~22 degrees off the plane
    return " and ".join(words) or "nowhere"


@dataclass(frozen=True)
class ServoStep:
    """One servo moved alone in one pose, from the robot at ``before`` (servo degrees, every servo) to ``after``
    (only this servo changed); which segment should move and how, by forward kinematics."""

    pose: str
    servo_id: int
    servo_name: str
    before: FloatArray
    after: FloatArray
    index: int
    segment: str
    from_words: str
    to_words: str
    #: True: the move is what the servo would do mounted the other way round (the robot file's sign cannot
    #: reach the pose); ``y`` then means its sign is wrong.
    flipped: bool = False

    def question(self) -> str:
        arm, part = self.segment.split(".")
        what = f"{arm} {'upper arm' if part == 'upper' else 'forearm'}"
        why = (
            "the robot file's sign cannot reach this pose; trying it the other way round: " if self.flipped else ""
        )
        return (
            f"[{LABELS[self.pose]}] {why}servo {self.servo_id} ({self.servo_name}) moves alone "
            f"{self.before[self.index]:.0f} -> {self.after[self.index]:.0f} deg: the robot's {what} should swing "
            f"from pointing {self.from_words} to pointing {self.to_words}. Did it? y / n"
        )


@dataclass(frozen=True)
class Follow:
    """Forward kinematics of one pose's commands against the operator: per segment, the angle between them."""

    pose: str
    error_deg: dict[str, float]
    #: Servos at one of their limits whose limits, widened to the protocol's range, would let the arm follow
    #: better: the limits that stop the arm.
    at_limit: tuple[int, ...]
    #: Servos whose ``invert`` flipped (rest kept) would let the robot follow: sign suspects.
    flips: tuple[int, ...] = ()

    def problems(self, tolerance: float = FOLLOW_TOLERANCE_DEG) -> list[str]:
        bad = [f"{s} {e:.0f} deg" for s, e in self.error_deg.items() if e > tolerance]
        if not bad:
            return []
        where = f"; at their limits: servos {list(self.at_limit)}" if self.at_limit else ""
        if self.flips:
            where += f"; it would with servo {', '.join(map(str, self.flips))} turning the other way"
        return [f"{LABELS[self.pose]}: the robot does not follow the operator ({', '.join(bad)}){where}"]


def pose_servo(model: RobotModel, directions: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """The servo degrees (within limits) the pipeline sends for segment directions ``(4, 3)``, and which were
    clamped."""
    assert model.robot is not None
    va = KinematicRetargeter(model, use_gate=False)
    values, _ = va._solve(np.asarray(directions, dtype=np.float64).tolist(), [1.0] * len(SEGMENTS))
    smap = ServoMap(model.robot, va.channels)
    servo, clamped = smap.apply(np.array(values))
    rest = np.array([s.rest for s in model.robot.servos])
    return np.where(np.isfinite(servo), servo, rest), clamped & np.isfinite(servo)


def robot_directions(model: RobotModel, servo: FloatArray) -> FloatArray:
    """The robot's segment directions ``(4, 3)`` (:data:`SEGMENTS` order, NaN for a missing arm) from servo
    degrees, by forward kinematics."""
    q = model.servo_to_joints(np.asarray(servo, dtype=np.float64))
    out = np.full((len(SEGMENTS), 3), np.nan)
    for side, k in (("right", 0), ("left", 2)):
        if side in model.arms:
            seg = model.arms[side].fk(q[side])
            out[k], out[k + 1] = seg.upper, seg.fore
    return out


def follow(model: RobotModel, pose: str, operator: FloatArray) -> Follow:
    err, servo = _errors(model, operator)
    assert model.robot is not None
    robot = model.robot
    ids: list[int] = []
    if max(err.values(), default=0.0) > FOLLOW_TOLERANCE_DEG:
        lo, hi = make_protocol(robot.protocol, robot.model).angle_range
        for k, s in enumerate(robot.servos):
            if min(abs(servo[k] - s.limits[0]), abs(servo[k] - s.limits[1])) >= 0.5:
                continue
            wide = replace(s, limits=(lo, hi))
            widened = replace(robot, servos=robot.servos[:k] + (wide,) + robot.servos[k + 1 :])
            better, _ = _errors(model_from_robot(widened), operator)
            if sum(better.values()) < sum(err.values()) - 1.0:
                ids.append(s.id)
    flips = tuple(s.id for s in robot.servos if s.joint is not None and _follows(flipped(model, s.id), operator))
    return Follow(pose, err, tuple(ids), flips if not _follows(model, operator) else ())


def flipped(model: RobotModel, servo_id: int) -> RobotModel:
    """The robot with one servo's ``invert`` flipped and its rest pose kept (the trim that keeps it)."""
    assert model.robot is not None
    robot = model.robot
    servos = tuple(
        replace(s, invert=not s.invert, trim=rest_trim(s, s.rest, not s.invert)) if s.id == servo_id else s
        for s in robot.servos
    )
    return model_from_robot(replace(robot, servos=servos))


def _follows(model: RobotModel, operator: FloatArray) -> bool:
    err, _ = _errors(model, operator)
    return max(err.values(), default=0.0) <= FOLLOW_TOLERANCE_DEG


def _errors(model: RobotModel, operator: FloatArray) -> tuple[dict[str, float], FloatArray]:
    """Per segment, degrees between the robot (forward kinematics of the pose's commands) and the operator."""
    servo, _ = pose_servo(model, operator)
    robot = robot_directions(model, servo)
    err = {}
    for k, name in enumerate(SEGMENTS):
        if np.isfinite(robot[k]).all() and np.isfinite(operator[k]).all():
            err[name] = float(np.degrees(np.arccos(np.clip(robot[k] @ operator[k], -1.0, 1.0))))
    return err, servo


def servo_steps(
    model: RobotModel, pose: str, operator: FloatArray, min_move: float = MIN_MOVE_DEG
) -> list[ServoStep]:
    """The servos pose ``pose`` moves by more than ``min_move`` degrees, one at a time from the rest pose
    towards the pose, each with the segment it swings. A servo that moves nothing visible from where the robot
    is (an upper-arm rotation under a straight elbow) waits until the others have moved."""
    assert model.robot is not None
    servos = model.robot.servos
    current = np.array([s.rest for s in servos])
    target, _ = pose_servo(model, operator)
    pending = [k for k in range(len(servos)) if abs(target[k] - current[k]) >= min_move]
    steps = []
    progress = True
    while pending and progress:
        progress = False
        for k in list(pending):
            before_dirs = robot_directions(model, current)
            after = current.copy()
            after[k] = target[k]
            after_dirs = robot_directions(model, after)
            with np.errstate(invalid="ignore"):
                moved = np.nan_to_num(np.linalg.norm(after_dirs - before_dirs, axis=-1), nan=0.0)
            if moved.max() < 0.1:  # nothing visible from here
                continue
            seg = int(np.flatnonzero(moved >= 0.9 * moved.max())[0])  # the segment nearest the torso among ties
            s = servos[k]
            steps.append(
                ServoStep(pose, s.id, s.name, current.copy(), after.copy(), k, SEGMENTS[seg],
                          describe(before_dirs[seg]), describe(after_dirs[seg]))
            )  # fmt: skip
            current = after
            pending.remove(k)
            progress = True
    return steps


def flip_step(model: RobotModel, servo_id: int, pose: str, operator: FloatArray) -> ServoStep | None:
    """The move that tells whether a sign suspect really is mounted the other way round: from the rest pose,
    the servo alone to where the flipped robot needs it for ``pose`` (forward kinematics of the flipped robot
    says what that looks like). None when that moves nothing visible."""
    assert model.robot is not None
    other = flipped(model, servo_id)
    k = [s.id for s in model.robot.servos].index(servo_id)
    before = np.array([s.rest for s in model.robot.servos])
    after = before.copy()
    after[k] = pose_servo(other, operator)[0][k]
    a, b = robot_directions(other, before), robot_directions(other, after)
    with np.errstate(invalid="ignore"):
        moved = np.nan_to_num(np.linalg.norm(b - a, axis=-1), nan=0.0)
    if moved.max() < 0.1:
        return None
    seg = int(np.flatnonzero(moved >= 0.9 * moved.max())[0])
    spec = model.robot.servos[k]
    words = describe(a[seg]), describe(b[seg])
    return ServoStep(pose, servo_id, spec.name, before, after, k, SEGMENTS[seg], *words, flipped=True)


@dataclass
class SignCheck:
    """The interactive check: feed it the user's answers with :meth:`key`; it moves the robot through ``send``.

    Each servo is asked about once, in the first pose that moves it visibly. ``wrong`` collects the servos the user
    saw turn the wrong way; :meth:`values` is what flipping them writes into the robot file.
    """

    model: RobotModel
    protocol: WireProtocol
    send: Callable[[bytes], None]
    directions: dict[str, FloatArray]
    steps: list[ServoStep] = field(default_factory=list)
    index: int = 0
    wrong: list[int] = field(default_factory=list)
    follows: list[Follow] = field(default_factory=list)
    done: bool = False

    def __post_init__(self) -> None:
        assert self.model.robot is not None
        self._map = ServoMap(self.model.robot, self.model.robot.channels)
        self._rest = np.array([s.rest for s in self.model.robot.servos])
        asked: set[int] = set()
        for pose in CHECK_POSES:
            if pose not in self.directions:
                continue
            result = follow(self.model, pose, self.directions[pose])
            self.follows.append(result)
            for step in servo_steps(self.model, pose, self.directions[pose]):
                if step.servo_id not in asked:
                    asked.add(step.servo_id)
                    self.steps.append(step)
            for sid in result.flips:
                hypothesis = None if sid in asked else flip_step(self.model, sid, pose, self.directions[pose])
                if hypothesis is not None:
                    asked.add(sid)
                    self.steps.append(hypothesis)
        self._show()

    @property
    def unchecked(self) -> list[int]:
        """Servos no captured pose moves: their sign is not checked here."""
        assert self.model.robot is not None
        asked = {s.servo_id for s in self.steps}
        return [s.id for s in self.model.robot.servos if s.id not in asked]

    def _send(self, servo: FloatArray) -> None:
        """Servo degrees, never outside the robot file's limits, at the jog speed."""
        servo = np.clip(servo, self._map.lower, self._map.upper)
        cmds = self._map.commands(servo, np.full(len(servo), JOG_SPEED))
        self.send(self.protocol.encode(cmds, self.model.robot.checksum if self.model.robot else False))

    def _show(self) -> None:
        """The robot as it is before the current step, then the step's servo alone to its new value; the rest
        pose when every step is done."""
        if self.index >= len(self.steps):
            self._send(self._rest)
            self.done = True
            return
        step = self.steps[self.index]
        self._send(step.before)
        self._send(step.after)

    def prompt(self) -> str:
        if self.done:
            return self.summary()
        return f"({self.index + 1}/{len(self.steps)}) " + self.steps[self.index].question()

    def key(self, k: str) -> str:
        """``y`` the servo turned as predicted, ``n`` it turned the other way, ``r`` show it again."""
        if self.done:
            return self.summary()
        if k in "yn":
            step = self.steps[self.index]
            if (k == "n") != step.flipped:  # as predicted, or (tried the other way round) as the flip predicts
                self.wrong.append(step.servo_id)
            self.index += 1
            self._show()
        elif k == "r":
            self._show()
        else:
            return "y: it moved as described, n: it moved the other way, r: show it again"
        return self.prompt()

    def summary(self) -> str:
        lines = [p for f in self.follows for p in f.problems()]
        if self.wrong:
            lines.append(f"turned the wrong way: servo {', '.join(map(str, self.wrong))} (their sign is wrong)")
        else:
            lines.append(f"every servo checked turned the right way ({len(self.steps)} checked)")
        if self.unchecked:
            lines.append(f"not checked (no captured pose moves them): servo {', '.join(map(str, self.unchecked))}")
        return "\n".join(lines)

    def values(self) -> dict[int, dict[str, object]]:
        """Robot-file keys that flip ``invert`` on the wrong servos, rest kept (the trim recomputed)."""
        assert self.model.robot is not None
        out: dict[int, dict[str, object]] = {}
        for spec in self.model.robot.servos:
            if spec.id in self.wrong:
                invert = not spec.invert
                out[spec.id] = {"invert": invert, "trim": round(rest_trim(spec, spec.rest, invert), 1)}
        return out


__all__ = [
    "CHECK_POSES", "FOLLOW_TOLERANCE_DEG", "MIN_MOVE_DEG", "Follow", "ServoStep", "SignCheck", "describe",
    "flip_step", "flipped", "follow", "pose_servo", "robot_directions", "servo_steps",
]  # fmt: skip

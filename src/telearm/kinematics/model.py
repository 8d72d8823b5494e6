"""A robot as a kinematic model: its arm chains, and which servo drives which joint.

``load_robot_model`` reads a robot file's ``[arm.<side>]`` sections (written out joint by joint, or taken from
the URDF the file's ``[urdf]`` section names). The chains' joint limits are narrowed to what each joint's servo
can reach (its ``limits`` through ``joint_zero``, ``joint_scale``, ``invert`` and ``trim``), so a solver that
respects the chain's limits never asks a servo for more than it is allowed to do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from telearm.kinematics.arm_section import SIDES, parse_arm, side_of
from telearm.kinematics.chain import ArmChain
from telearm.servo import Robot, RobotFileError, ServoSpec, load_robot

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RobotModel:
    """A robot's arms (keyed ``"right"``/``"left"``) and, when it came from a robot file, its servos."""

    name: str
    arms: dict[str, ArmChain]
    robot: Robot | None = None

    @property
    def joint_channels(self) -> tuple[str, ...]:
        """Every arm joint as a channel name, right arm first, each arm from the torso outwards."""
        return tuple(n for side in SIDES if side in self.arms for n in self.arms[side].joint_names)

    def servo_to_joints(self, servo_deg: FloatArray) -> dict[str, FloatArray]:
        """Joint angles (radians) per arm, (..., J), from servo degrees (..., S) in the robot's servo order.

        The inverse of the joint drive ``servo = joint_zero + joint_gain * joint + trim``: for forward
        kinematics of the commands actually sent. A joint no servo drives stays at its zero pose; NaN stays NaN.
        """
        if self.robot is None:
            raise ValueError(f"robot model {self.name} has no servos (it was not loaded from a robot file)")
        servo_deg = np.asarray(servo_deg, dtype=np.float64)
        servos = self.robot.servos
        if servo_deg.shape[-1:] != (len(servos),):
            raise ValueError(f"{self.name}: expected {len(servos)} servo angles last, got {servo_deg.shape}")
        lead = servo_deg.shape[:-1]
        out = {side: np.broadcast_to(arm.zero, (*lead, arm.n_joints)).copy() for side, arm in self.arms.items()}
        for k, s in enumerate(servos):
            if s.joint is None:
                continue
            side = s.joint.split(".")[0]
            j = self.arms[side].joint_names.index(s.joint)
            out[side][..., j] = np.radians((servo_deg[..., k] - s.joint_zero - s.trim) / s.joint_gain)
        return out

    def joint_state(self, servo_deg: FloatArray) -> tuple[list[str], list[float]]:
        """(joint names, radians) of the joints whose servo was sent a finite angle, for a ROS 2 JointState:
        the URDF's own joint names where the arm came from a URDF, else ``right_shoulder_pitch`` style."""
        joints = self.servo_to_joints(servo_deg)
        names: list[str] = []
        values: list[float] = []
        for side, arm in self.arms.items():
            for j, channel in enumerate(arm.joint_names):
                v = float(joints[side][j])
                if math.isfinite(v) and any(s.joint == channel for s in (self.robot.servos if self.robot else ())):
                    names.append(arm.native_names[j] if arm.native_names else channel.replace(".", "_"))
                    values.append(v)
        return names, values

    def joints_to_servo(self, q: dict[str, FloatArray]) -> FloatArray:
        """Servo degrees (..., S) before limits from joint angles (radians) per arm: the joint drive."""
        if self.robot is None:
            raise ValueError(f"robot model {self.name} has no servos (it was not loaded from a robot file)")
        cols = []
        for s in self.robot.servos:
            if s.joint is None:
                raise ValueError(f"{self.name}: servo {s.id} drives no joint")
            side = s.joint.split(".")[0]
            j = self.arms[side].joint_names.index(s.joint)
            cols.append(s.joint_zero + s.joint_gain * np.degrees(q[side][..., j]) + s.trim)
        return np.stack(cols, axis=-1)


def _servo_window(s: ServoSpec) -> tuple[float, float]:
    """The joint range (radians) the servo's limits allow."""
    a, b = ((lim - s.joint_zero - s.trim) / s.joint_gain for lim in s.limits)
    return float(np.radians(min(a, b))), float(np.radians(max(a, b)))


def _narrow(robot: Robot, arms: dict[str, ArmChain], file: str) -> dict[str, ArmChain]:
    lower = {side: arm.lower.copy() for side, arm in arms.items()}
    upper = {side: arm.upper.copy() for side, arm in arms.items()}
    driven: dict[str, int] = {}
    for s in robot.servos:
        if s.joint is None:
            continue
        where = f"servo id {s.id}"
        side = s.joint.split(".")[0]
        if side not in arms or s.joint not in arms[side].joint_names:
            known = [n for a in arms.values() for n in a.joint_names]
            raise RobotFileError(f"{file}: {where}: 'joint' {s.joint!r} is not an arm joint; the arms: {known}")
        if s.joint in driven:
            raise RobotFileError(f"{file}: {where}: joint {s.joint!r} is also driven by servo {driven[s.joint]}")
        driven[s.joint] = s.id
        j = arms[side].joint_names.index(s.joint)
        lo, hi = _servo_window(s)
        new_lo, new_hi = max(lower[side][j], lo), min(upper[side][j], hi)
        if new_lo > new_hi:
            raise RobotFileError(
                f"{file}: {where}: its limits {s.limits} reach joint {s.joint!r} only at "
                f"[{np.degrees(lo):.1f}, {np.degrees(hi):.1f}] degrees, outside the joint's own limits"
            )
        lower[side][j], upper[side][j] = new_lo, new_hi
    return {side: arm.with_limits(lower[side], upper[side]) for side, arm in arms.items()}


def model_from_robot(robot: Robot) -> RobotModel:
    """The kinematic model of a parsed robot file (its ``[arm.*]`` and ``[urdf]`` sections)."""
    file = robot.source or robot.name
    arm_raw = robot.extra.get("arm")
    if not isinstance(arm_raw, dict) or not arm_raw:
        raise RobotFileError(f"{file}: no [arm.right] / [arm.left] sections: this robot has no kinematic model")
    if "urdf" in robot.extra:
        from telearm.kinematics.urdf import arms_from_urdf  # the optional [urdf] extra, only when asked for

        base = Path(file).parent if robot.source else Path.cwd()
        arms = arms_from_urdf(robot.extra["urdf"], arm_raw, file, base)
    else:
        arms = {side_of(file, f"arm.{side}", side): parse_arm(file, side, raw) for side, raw in arm_raw.items()}
    return RobotModel(name=robot.name, arms=_narrow(robot, arms, file), robot=robot)


def load_robot_model(robot: Robot | str | Path) -> RobotModel:
    """A robot's kinematic model from a parsed robot, or from a robot file's path."""
    if not isinstance(robot, Robot):
        robot = load_robot(robot)
    return model_from_robot(robot)


def robot_directions(model: RobotModel, servo_deg: FloatArray) -> FloatArray:
    """Unit directions (T, 4, 3) of the robot's segments (right upper, right fore, left upper, left fore, as
    :data:`telearm.pose.SEGMENTS`) from servo degrees (T, S) in the robot's servo order, by forward kinematics;
    NaN where a servo of that arm was never commanded. Here, not in evaluation, so ``telearm angles`` need not
    import the evaluation's scipy.signal and scipy.stats."""
    q = model.servo_to_joints(np.asarray(servo_deg, dtype=np.float64))
    out = np.full((*np.shape(servo_deg)[:-1], 4, 3), np.nan)
    for side, k in (("right", 0), ("left", 2)):
        if side not in model.arms:
            continue
        seg = model.arms[side].fk(q[side])
        bad = ~np.isfinite(q[side]).all(axis=-1, keepdims=True)
        out[..., k, :] = np.where(bad, np.nan, seg.upper)
        out[..., k + 1, :] = np.where(bad, np.nan, seg.fore)
    return out

"""Where the robot's parts are for the servo angles actually sent: forward kinematics, for drawing.

Kept apart from the drawing (:mod:`telearm.view.scene`) so that tests and benches compute the same points
the page shows without a browser or the ``view`` extra.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from telearm.kinematics import RobotModel
from telearm.pipeline import HOLDING, IDLE, RESTING, TRACKING

FloatArray = NDArray[np.float64]

#: Where the robot stands in the view's world (the operator's shoulders are at the origin): to the operator's
#: left as the sensor sees them, so the two stand side by side facing the camera.
ROBOT_OFFSET = np.array([-0.85, 0.0, 0.0])
#: Marker radii: each marker has its own, so a test can find it in the page's scene graph, where nodes have
#: no names (the base radius plus a tenth of a millimetre per marker).
MARKER_BASE_RADIUS = 0.022
#: Three points too small to see at the world's origin and one metre along x and y: whoever reads the page
#: (a test) recovers from them how the page's renderer turned the world (viser puts its own up direction on it).
REFERENCE_POINTS: dict[str, tuple[float, tuple[float, float, float]]] = {
    "/reference/origin": (0.0010, (0.0, 0.0, 0.0)),
    "/reference/x": (0.0011, (1.0, 0.0, 0.0)),
    "/reference/y": (0.0012, (0.0, 1.0, 0.0)),
}


@dataclass(frozen=True)
class ArmPoints:
    """One arm's points in the view's world (metres): shoulder, each joint's position, elbow, wrist."""

    shoulder: FloatArray
    joints: FloatArray  # (J, 3)
    elbow: FloatArray
    wrist: FloatArray


def marker_names(model: RobotModel) -> list[str]:
    """Scene names of the robot's markers, in a fixed order (their radii follow it)."""
    names = []
    for side, arm in model.arms.items():
        names += [f"/robot/{side}/shoulder", f"/robot/{side}/elbow", f"/robot/{side}/wrist"]
        names += [f"/robot/{side}/joint/{n.split('.', 1)[1]}" for n in arm.joint_names]
    return names


def marker_radii(model: RobotModel) -> dict[str, float]:
    return {name: MARKER_BASE_RADIUS + 1e-4 * k for k, name in enumerate(marker_names(model))}


def arm_joints(model: RobotModel, servo_deg: FloatArray) -> dict[str, FloatArray]:
    """Joint angles (radians) per arm for the servo degrees sent; a servo never sent leaves its joint at the
    chain's zero pose."""
    q = model.servo_to_joints(np.asarray(servo_deg, dtype=np.float64))
    return {side: np.where(np.isfinite(v), v, model.arms[side].zero) for side, v in q.items()}


def arm_points(
    model: RobotModel, servo_deg: FloatArray, offset: FloatArray = ROBOT_OFFSET
) -> dict[str, ArmPoints]:
    """Each arm's points in the view's world for the servo degrees sent (body frame plus ``offset``)."""
    out = {}
    for side, q in arm_joints(model, servo_deg).items():
        arm = model.arms[side]
        seg = arm.fk(q)
        out[side] = ArmPoints(
            seg.shoulder + offset, arm.joint_positions(q) + offset, seg.elbow + offset, seg.wrist + offset
        )
    return out


def marker_positions(
    model: RobotModel, servo_deg: FloatArray, offset: FloatArray = ROBOT_OFFSET
) -> dict[str, FloatArray]:
    """Scene name -> world position of every marker, as the page should show it."""
    out: dict[str, FloatArray] = {}
    for side, p in arm_points(model, servo_deg, offset).items():
        out[f"/robot/{side}/shoulder"] = p.shoulder
        out[f"/robot/{side}/elbow"] = p.elbow
        out[f"/robot/{side}/wrist"] = p.wrist
        for n, xyz in zip(model.arms[side].joint_names, p.joints, strict=True):
            out[f"/robot/{side}/joint/{n.split('.', 1)[1]}"] = xyz
    return out


def arm_state(model: RobotModel, states: tuple[str, ...]) -> dict[str, str]:
    """One state per arm from its servos' states: tracking if any servo tracks, else holding, else resting,
    else idle."""
    robot = model.robot
    by_side: dict[str, list[str]] = {side: [] for side in model.arms}
    if robot is not None:
        for spec, st in zip(robot.servos, states, strict=False):
            side = (spec.joint or spec.channel).split(".")[0]
            if side in by_side:
                by_side[side].append(st)
    return {
        side: next((s for s in (TRACKING, HOLDING, RESTING) if s in sts), IDLE) for side, sts in by_side.items()
    }

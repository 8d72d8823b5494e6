"""Arm chains from a robot's URDF, read with urchin (the ``urdf`` extra), never by hand.

A robot file names its URDF and, per arm, the URDF joints from the torso outwards::

    [urdf]
    file = "Poppy_Humanoid.URDF"        # relative to the robot file
    up = [0.0, 0.0, 1.0]                # the body's up (y) in the URDF's base link frame, zero configuration

    [arm.right]
    urdf_joints = ["r_shoulder_y", "r_shoulder_x", "r_arm_z", "r_elbow_y"]
    names = ["shoulder_y", "shoulder_x", "arm_z", "elbow_y"]   # channel names (default: URDF names less r_/l_)
    elbow = "r_elbow_y"                 # the first joint at the elbow (default: the last joint)
    wrist = [0.0, 0.21, 0.0]            # the forearm's end, metres, in the last joint's child link

The chain is the URDF's at its zero configuration, expressed in the body frame of docs/kinematics.md: x from
the left arm's shoulder to the right's, y the file's ``up`` (made orthogonal to x), z = x cross y, origin
between the shoulders. A shoulder is where its first two axes (nearly) meet. Limits are the URDF's.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from telearm.errors import ExtraMissingError
from telearm.kinematics.arm_section import side_of
from telearm.kinematics.chain import ArmChain
from telearm.kinematics.rotation import cross, unit
from telearm.servo import RobotFileError

FloatArray = np.ndarray

_URDF_KEYS = {"file", "up"}
_ARM_KEYS = {"urdf_joints", "names", "elbow", "wrist"}
_HINT = "URDF robots need the 'urdf' extra: pip install 'telearm[urdf]'"


def load_urdf(path: Path) -> Any:
    """The URDF parsed by urchin, kinematics only: meshes (visual or collision) are not opened."""
    try:
        import urchin
    except ImportError as e:
        raise ExtraMissingError(f"{_HINT} ({e})") from None
    try:
        return urchin.URDF.load(str(path), lazy_load_meshes=True)
    except (OSError, ValueError, KeyError, SyntaxError) as e:  # lxml's parse errors are SyntaxErrors
        raise RobotFileError(f"{path}: not a usable URDF: {e}") from None


def _closest_on_first(p1: FloatArray, a1: FloatArray, p2: FloatArray, a2: FloatArray) -> FloatArray:
    """The point of line 1 (p1, a1) closest to line 2 (p2, a2); p1 when they are parallel."""
    n = cross(a1, a2)
    nn = float(np.dot(n, n))
    if nn < 1e-12:
        return p1
    t = float(np.dot(cross(p2 - p1, a2), n)) / nn
    return p1 + t * a1


def _strip_side(name: str) -> str:
    for prefix in ("right_", "left_", "r_", "l_"):
        if name.startswith(prefix):
            return name[len(prefix) :]
    return name


def _check_serial(urdf: Any, joints: list[str], file: str, section: str) -> None:
    """Each joint's parent link is the previous joint's child, or reached from it through fixed joints only."""
    by_child = {j.child: j for j in urdf.joints}
    for prev, nxt in itertools.pairwise(joints):
        link = urdf.joint_map[nxt].parent
        while link != urdf.joint_map[prev].child:
            j = by_child.get(link)
            if j is None or j.joint_type != "fixed":
                raise RobotFileError(
                    f"{file}: {section}: 'urdf_joints': {nxt!r} does not follow {prev!r} in the URDF's tree"
                )
            link = j.parent


def _urdf_arm(urdf: Any, side: str, raw: Any, file: str) -> dict[str, Any]:
    section = f"[arm.{side}]"
    if not isinstance(raw, dict):
        raise RobotFileError(f"{file}: {section}: must be a table")
    unknown = set(raw) - _ARM_KEYS
    if unknown:
        raise RobotFileError(f"{file}: {section}: unknown keys {sorted(unknown)}, known: {sorted(_ARM_KEYS)}")
    joints = raw.get("urdf_joints")
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise RobotFileError(f"{file}: {section}: 'urdf_joints' must list the arm's URDF joints, torso outwards")
    for j in joints:
        if j not in urdf.joint_map:
            raise RobotFileError(f"{file}: {section}: 'urdf_joints': the URDF has no joint {j!r}")
        if urdf.joint_map[j].joint_type not in ("revolute", "continuous"):
            raise RobotFileError(
                f"{file}: {section}: 'urdf_joints': {j!r} is {urdf.joint_map[j].joint_type}, not a revolute joint"
            )
    if len(set(joints)) != len(joints):
        raise RobotFileError(f"{file}: {section}: 'urdf_joints' lists a joint twice")
    _check_serial(urdf, joints, file, section)
    names = raw.get("names", [_strip_side(j) for j in joints])
    if (
        not isinstance(names, list)
        or len(names) != len(joints)
        or not all(isinstance(n, str) and n and "." not in n for n in names)
        or len(set(names)) != len(names)
    ):
        raise RobotFileError(f"{file}: {section}: 'names' must be {len(joints)} distinct joint names without dots")
    elbow = raw.get("elbow", joints[-1])
    if elbow not in joints or elbow == joints[0]:
        raise RobotFileError(f"{file}: {section}: 'elbow' must be a later one of 'urdf_joints', got {elbow!r}")
    wrist = raw.get("wrist")
    if (
        not isinstance(wrist, list)
        or len(wrist) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in wrist)
    ):
        raise RobotFileError(f"{file}: {section}: 'wrist' must be [x, y, z] metres in the last joint's child link")
    return {"joints": joints, "names": names, "elbow": elbow, "wrist": np.array(wrist, dtype=np.float64)}


@dataclass(frozen=True, eq=False)
class UrdfArms:
    """The arms of a URDF robot file, the parsed URDF, and the body frame in URDF base coordinates
    (``body = B @ (base - origin)``)."""

    arms: dict[str, ArmChain]
    urdf: Any
    B: FloatArray
    origin: FloatArray


def arms_from_urdf(section: Any, arm_raw: dict[str, Any], file: str, base: Path) -> dict[str, ArmChain]:
    """The robot file's URDF arms (its ``[urdf]`` section and ``[arm.<side>]`` sections), in the body frame."""
    return urdf_arms(section, arm_raw, file, base).arms


def urdf_arms(section: Any, arm_raw: dict[str, Any], file: str, base: Path) -> UrdfArms:
    """``arms_from_urdf`` with the URDF and the body frame it used."""
    if not isinstance(section, dict):
        raise RobotFileError(f"{file}: [urdf]: must be a table")
    unknown = set(section) - _URDF_KEYS
    if unknown:
        raise RobotFileError(f"{file}: [urdf]: unknown keys {sorted(unknown)}")
    if not isinstance(section.get("file"), str):
        raise RobotFileError(f"{file}: [urdf]: 'file' must name the URDF, relative to the robot file")
    path = base / section["file"]
    if not path.is_file():
        raise RobotFileError(f"{file}: [urdf]: 'file': no such file {path}")
    urdf = load_urdf(path)
    up_raw = section.get("up")
    if not (
        isinstance(up_raw, list)
        and len(up_raw) == 3
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in up_raw)
    ):
        raise RobotFileError(f"{file}: [urdf]: 'up' must be [x, y, z]: the body's up in the URDF's base link")
    sides = {side_of(file, f"arm.{s}", s): _urdf_arm(urdf, s, raw, file) for s, raw in arm_raw.items()}
    if set(sides) != {"right", "left"}:
        raise RobotFileError(f"{file}: a URDF robot needs [arm.right] and [arm.left] (they define the body frame)")
    zero_pose = urdf.link_fk(use_names=True)  # every link's frame in the base link's, zero configuration

    def pose(link: str) -> FloatArray:
        return np.asarray(zero_pose[link], dtype=np.float64)

    geo: dict[str, dict[str, Any]] = {}
    for side, arm in sides.items():
        axes, points = [], []
        for j in arm["joints"]:
            T = pose(urdf.joint_map[j].child)
            axes.append(T[:3, :3] @ unit(np.asarray(urdf.joint_map[j].axis, dtype=np.float64)))
            points.append(T[:3, 3])
        n_upper = arm["joints"].index(arm["elbow"])
        tip = pose(urdf.joint_map[arm["joints"][-1]].child)
        geo[side] = {
            "axes": np.array(axes),
            "points": np.array(points),
            "shoulder": _closest_on_first(points[0], axes[0], points[1], axes[1]),
            "elbow": points[n_upper],
            "wrist": tip[:3, :3] @ arm["wrist"] + tip[:3, 3],
            "n_upper": n_upper,
        }
    x = unit(geo["right"]["shoulder"] - geo["left"]["shoulder"])
    up = np.array(up_raw, dtype=np.float64)
    y = unit(up - x * float(np.dot(up, x)))
    if not np.isfinite(y).all():
        raise RobotFileError(f"{file}: [urdf]: 'up' {up_raw} must not be zero or run along the shoulders")
    B = np.stack([x, y, cross(x, y)])  # rows: the body axes in URDF base coordinates
    origin = (geo["right"]["shoulder"] + geo["left"]["shoulder"]) / 2.0
    arms = {}
    for side, g in geo.items():
        arm = sides[side]
        limits = [urdf.joint_map[j].limit if urdf.joint_map[j].joint_type == "revolute" else None
                  for j in arm["joints"]]  # fmt: skip
        lower = [l.lower if l is not None and l.lower is not None else -np.inf for l in limits]
        upper = [l.upper if l is not None and l.upper is not None else np.inf for l in limits]
        arms[side] = ArmChain(
            side=side,
            joint_names=tuple(f"{side}.{n}" for n in arm["names"]),
            axes=g["axes"] @ B.T,
            points=(g["points"] - origin) @ B.T,
            shoulder=B @ (g["shoulder"] - origin),
            elbow=B @ (g["elbow"] - origin),
            wrist=B @ (g["wrist"] - origin),
            n_upper=g["n_upper"],
            lower=np.array(lower, dtype=np.float64),
            upper=np.array(upper, dtype=np.float64),
            source=file,
            native_names=tuple(arm["joints"]),
        )
    return UrdfArms(arms=arms, urdf=urdf, B=B, origin=origin)

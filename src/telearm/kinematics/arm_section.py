"""The robot file's arm chains: ``[arm.<side>]`` sections, parsed into :class:`ArmChain`.

A chain written out joint by joint (the paper's Telebot)::

    [arm.right]
    shoulder = [0.2, 0.0, 0.0]        # metres, body frame (default: the origin)
    upper_arm = [0.0, -0.30, 0.0]     # elbow - shoulder at the zero pose, metres
    forearm = [0.0, -0.28, 0.0]       # wrist - elbow at the zero pose, metres
    joints = [
      { name = "shoulder_pitch", axis = [1.0, 0.0, 0.0], at = "shoulder", limits = [-90.0, 90.0] },
      ...
    ]

Axes are in the body frame at the zero pose, angles positive by the right-hand rule about them; ``at`` is
``"shoulder"``, ``"elbow"`` or a point ``[x, y, z]`` on the axis (then ``segment = "upper" | "fore"`` says
which side of the elbow the joint is); limits are degrees. Joints are listed from the torso outwards, the
upper arm's first. A chain taken from a URDF is in ``telearm.kinematics.urdf``. Conventions:
docs/kinematics.md.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from telearm.kinematics.chain import ArmChain
from telearm.servo import RobotFileError

SIDES = ("right", "left")
_ARM_KEYS = {"shoulder", "upper_arm", "forearm", "joints"}
_JOINT_KEYS = {"name", "axis", "at", "segment", "limits"}


def _vec3(file: str, where: str, key: str, value: Any) -> np.ndarray:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise RobotFileError(f"{file}: {where}: '{key}' must be three numbers [x, y, z], got {value!r}")
    return np.array(value, dtype=np.float64)


def _limits(file: str, where: str, value: Any) -> tuple[float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
        or not value[0] < value[1]
    ):
        raise RobotFileError(f"{file}: {where}: 'limits' must be [low, high] degrees, low < high, got {value!r}")
    return float(value[0]), float(value[1])


def side_of(file: str, section: str, side: Any) -> str:
    if side not in SIDES:
        raise RobotFileError(f"{file}: [{section}]: the arm must be one of {', '.join(SIDES)}, got {side!r}")
    return str(side)


def parse_arm(file: str, side: str, raw: Any) -> ArmChain:
    """One ``[arm.<side>]`` section with its joints written out; errors name the file, section and key."""
    section = f"[arm.{side}]"
    side_of(file, f"arm.{side}", side)
    if not isinstance(raw, dict):
        raise RobotFileError(f"{file}: {section}: must be a table")
    unknown = set(raw) - _ARM_KEYS
    if unknown:
        raise RobotFileError(f"{file}: {section}: unknown keys {sorted(unknown)}")
    for key in ("upper_arm", "forearm", "joints"):
        if key not in raw:
            raise RobotFileError(f"{file}: {section}: missing '{key}'")
    shoulder = _vec3(file, section, "shoulder", raw.get("shoulder", [0.0, 0.0, 0.0]))
    upper_arm = _vec3(file, section, "upper_arm", raw["upper_arm"])
    forearm = _vec3(file, section, "forearm", raw["forearm"])
    for key, v in (("upper_arm", upper_arm), ("forearm", forearm)):
        if np.linalg.norm(v) < 1e-6:
            raise RobotFileError(f"{file}: {section}: '{key}' must have a length (metres), got {v.tolist()}")
    elbow = shoulder + upper_arm
    wrist = elbow + forearm
    joints = raw["joints"]
    if not isinstance(joints, list) or not joints:
        raise RobotFileError(f"{file}: {section}: 'joints' must be a list of joint tables")
    names: list[str] = []
    axes, points, lower, upper, segments = [], [], [], [], []
    for n, j in enumerate(joints, start=1):
        where = f"{section} joint #{n}"
        if not isinstance(j, dict):
            raise RobotFileError(f"{file}: {where}: must be a table {{ name = ..., axis = [...], ... }}")
        unknown = set(j) - _JOINT_KEYS
        if unknown:
            raise RobotFileError(f"{file}: {where}: unknown keys {sorted(unknown)}")
        name = j.get("name")
        if not isinstance(name, str) or not name or "." in name:
            raise RobotFileError(f"{file}: {where}: 'name' must be a joint name without a dot, got {name!r}")
        if name in names:
            raise RobotFileError(f"{file}: {where}: duplicate joint name {name!r}")
        where = f"{section} joint {name!r}"
        if "axis" not in j:
            raise RobotFileError(f"{file}: {where}: missing 'axis'")
        axis = _vec3(file, where, "axis", j["axis"])
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise RobotFileError(f"{file}: {where}: 'axis' must not be zero")
        at = j.get("at", "shoulder")
        if at == "shoulder":
            point, segment = shoulder, "upper"
        elif at == "elbow":
            point, segment = elbow, "fore"
        elif isinstance(at, list):
            point = _vec3(file, where, "at", at)
            if j.get("segment") not in ("upper", "fore"):
                raise RobotFileError(
                    f"{file}: {where}: a joint 'at' a point needs segment = \"upper\" or \"fore\", "
                    f"got {j.get('segment')!r}"
                )
            segment = str(j["segment"])
        else:
            raise RobotFileError(f"{file}: {where}: 'at' must be \"shoulder\", \"elbow\" or [x, y, z], got {at!r}")
        if "segment" in j and j["segment"] != segment:
            raise RobotFileError(f"{file}: {where}: 'segment' {j['segment']!r} contradicts at = {at!r}")
        if "limits" not in j:
            raise RobotFileError(f"{file}: {where}: missing 'limits' (degrees)")
        lo, hi = _limits(file, where, j["limits"])
        names.append(name)
        axes.append(axis / norm)
        points.append(point)
        lower.append(math.radians(lo))
        upper.append(math.radians(hi))
        segments.append(segment)
    n_upper = segments.count("upper")
    if n_upper == 0 or segments != ["upper"] * n_upper + ["fore"] * (len(segments) - n_upper):
        raise RobotFileError(
            f"{file}: {section}: 'joints' must list the upper arm's joints (at the shoulder) first, then the "
            f"forearm's (at the elbow); got {segments}"
        )
    return ArmChain(
        side=side,
        joint_names=tuple(f"{side}.{n}" for n in names),
        axes=np.array(axes),
        points=np.array(points),
        shoulder=shoulder,
        elbow=elbow,
        wrist=wrist,
        n_upper=n_upper,
        lower=np.array(lower),
        upper=np.array(upper),
        source=file,
    )

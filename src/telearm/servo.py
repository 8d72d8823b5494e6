"""Robot descriptions and the servo map: angles in, per-servo commands out.

A robot is a TOML file (``robots/telebot.toml`` is the paper's robot). Each servo names the angle channel
that drives it and how: the paper's Section 3 ``map(Alpha, alphaMax, alphaMin, alpha2Max, alpha2Min)``
(Processing's linear ``map()``) from the angle's range onto the servo's range, then inversion, trim and the
servo's hard limits. A value outside the limits is clamped and counted, never sent as it is.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.errors import TelearmError
from telearm.protocols import MODEL_PROTOCOLS, PROTOCOLS, WireProtocol, make_protocol
from telearm.servo_command import ServoCommand

FloatArray = NDArray[np.float64]


class RobotFileError(TelearmError, ValueError):
    """A robot file that cannot be used: names the file, the servo and the key."""


@dataclass(frozen=True)
class ServoSpec:
    """One servo: which angle drives it and how that angle becomes servo degrees and a pulse width."""

    id: int
    name: str
    channel: str
    input_range: tuple[float, float] = (0.0, 180.0)
    servo_range: tuple[float, float] = (0.0, 180.0)
    limits: tuple[float, float] = (0.0, 180.0)
    invert: bool = False
    trim: float = 0.0
    speed: float = 120.0
    rest: float = 90.0
    pulse_range_us: tuple[float, float] = (500.0, 2500.0)
    #: The arm chain's joint this servo drives (``right.shoulder_pitch``), if any, and how:
    #: ``servo = joint_zero + joint_gain * joint_degrees + trim`` (docs/kinematics.md).
    joint: str | None = None
    joint_zero: float = 90.0
    joint_scale: float = 1.0

    @property
    def joint_gain(self) -> float:
        """Servo degrees per joint degree: ``joint_scale``, reversed when the servo is ``invert``-ed (a servo
        mounted the other way round, as calibration finds it)."""
        return -self.joint_scale if self.invert else self.joint_scale

    def pulse_us(self, angle: float) -> float:
        """Servo degrees (0..180) to pulse width, as the controller does (docs/protocol.md)."""
        lo, hi = self.pulse_range_us
        return lo + (hi - lo) * angle / 180.0


def processing_map(value: FloatArray, start1: float, stop1: float, start2: float, stop2: float) -> FloatArray:
    """Processing's ``map()``: re-map ``value`` from [start1, stop1] onto [start2, stop2], unclamped."""
    return start2 + (stop2 - start2) * ((value - start1) / (stop1 - start1))


@dataclass(frozen=True)
class Robot:
    """A robot description: its servos, link speed and protocol, and the safety settings of the loop."""

    name: str
    servos: tuple[ServoSpec, ...]
    protocol: str = "telearm-ascii"
    #: The servo model, for protocols that have several (Dynamixel); None: the protocol's default.
    model: str | None = None
    baud: int = 115200
    checksum: bool = False
    rest_after_s: float = 1.0
    rest_speed: float = 30.0
    source: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(s.channel for s in self.servos)


class ServoMap:
    """Maps angle channels onto a robot's servos, vectorised over leading axes.

    When every servo names a ``joint`` and the channels are those joints (degrees), each servo is
    ``joint_zero + joint_gain * joint + trim``; otherwise the channels are the paper's angles and each servo
    is the paper's ``map()`` of its ``angle``. ``invert`` reverses both; limits clamp both.
    """

    def __init__(self, robot: Robot, channels: tuple[str, ...]) -> None:
        s = robot.servos
        self.by_joint = all(x.joint is not None and x.joint in channels for x in s)
        trim = np.array([x.trim for x in s])
        if self.by_joint:
            self.columns = np.array([channels.index(str(x.joint)) for x in s])
            self._scale = np.array([x.joint_gain for x in s])
            self._offset = np.array([x.joint_zero for x in s]) + trim
        else:
            missing = [x.channel for x in s if x.channel not in channels]
            if missing:
                raise ValueError(f"robot {robot.name} needs angle channels {missing}, not among {channels}")
            self.columns = np.array([channels.index(x.channel) for x in s])
            in_lo = np.array([x.input_range[0] for x in s])
            in_hi = np.array([x.input_range[1] for x in s])
            out_lo = np.array([x.servo_range[1] if x.invert else x.servo_range[0] for x in s])
            out_hi = np.array([x.servo_range[0] if x.invert else x.servo_range[1] for x in s])
            self._scale = (out_hi - out_lo) / (in_hi - in_lo)
            self._offset = out_lo - in_lo * self._scale + trim
        self.robot = robot
        self.lower = np.array([x.limits[0] for x in s])
        self.upper = np.array([x.limits[1] for x in s])
        self.ids = np.array([x.id for x in s])
        self._id_list = [x.id for x in s]
        self.speeds = np.array([x.speed for x in s], dtype=np.float64)
        self.rest = np.array([x.rest for x in s], dtype=np.float64)
        self._pulse_lo = np.array([x.pulse_range_us[0] for x in s])
        self._pulse_span = np.array([x.pulse_range_us[1] - x.pulse_range_us[0] for x in s])
        # the same numbers as Python floats, per servo, for the one-frame methods
        self._frame_plan = list(zip(self.columns.tolist(), self._scale.tolist(), self._offset.tolist(),
                                    self.lower.tolist(), self.upper.tolist(), strict=True))  # fmt: skip
        lo_span = zip(self._pulse_lo.tolist(), self._pulse_span.tolist(), strict=True)
        self._command_plan = [(i, lo, span) for i, (lo, span) in zip(self._id_list, lo_span, strict=True)]

    def unclamped(self, values: FloatArray) -> FloatArray:
        """Servo degrees ``(..., S)`` before limits, from angles ``(..., K)``."""
        out: FloatArray = values[..., self.columns] * self._scale + self._offset
        return out

    def apply(self, values: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
        """Servo degrees within limits, and which servos had to be clamped (NaN stays NaN, unclamped)."""
        raw = self.unclamped(values)
        with np.errstate(invalid="ignore"):
            clamped = (raw < self.lower) | (raw > self.upper)
        return np.clip(raw, self.lower, self.upper), clamped

    def apply_frame(self, values: list[float]) -> tuple[list[float], list[bool]]:
        """``apply`` of one frame on Python floats (the live path: numpy's per-call cost is most of the work
        on eight values). The same arithmetic, servo by servo: tests/test_servo_map.py holds them equal."""
        out, clamped = [], []
        for col, scale, offset, lo, hi in self._frame_plan:
            raw = values[col] * scale + offset
            clamped.append(raw < lo or raw > hi)
            out.append(min(max(raw, lo), hi))  # as np.clip: NaN stays NaN (max(nan, lo) is nan)
        return out, clamped

    def pulses(self, servo_degrees: FloatArray) -> FloatArray:
        return self._pulse_lo + self._pulse_span * servo_degrees / 180.0

    def commands(self, servo_degrees: FloatArray, speeds: FloatArray | None = None) -> list[ServoCommand]:
        """Commands for one frame of finite servo degrees (S,)."""
        spd = self.speeds if speeds is None else speeds
        return self.commands_frame(np.asarray(servo_degrees, dtype=np.float64).tolist(),
                                   np.asarray(spd, dtype=np.float64).tolist())  # fmt: skip

    def commands_frame(
        self, servo_degrees: list[float], speeds: list[float], only_finite: bool = False
    ) -> list[ServoCommand]:
        """``commands`` on Python floats; ``only_finite``: only for the servos with a finite target (the ones a
        frame sends)."""
        out = []
        isfinite = math.isfinite
        for (sid, lo, span), a, v in zip(self._command_plan, servo_degrees, speeds, strict=True):
            if only_finite and not isfinite(a):  # NaN or inf: nothing to send
                continue
            out.append(ServoCommand(sid, a, lo + span * a / 180.0, v, v * span / 180.0))
        return out


def _pair(file: str, where: str, key: str, value: Any) -> tuple[float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise RobotFileError(f"{file}: {where}: '{key}' must be a pair of numbers [low, high], got {value!r}")
    return float(value[0]), float(value[1])


def _number(file: str, where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise RobotFileError(f"{file}: {where}: '{key}' must be a number, got {value!r}")
    return float(value)


def _flag(file: str, where: str, key: str, value: Any) -> bool:
    # TOML has real booleans; "no" or 0 would be read as something else by someone else.
    if not isinstance(value, bool):
        raise RobotFileError(f"{file}: {where}: '{key}' must be true or false (a TOML boolean), got {value!r}")
    return value


_SERVO_KEYS = {
    "id", "name", "angle", "input_range", "servo_range", "limits", "invert", "trim", "speed", "rest",
    "pulse_range_us",
    "joint", "joint_zero", "joint_scale",  # the joint a servo drives (kinematics, issue 12)
}  # fmt: skip
_DEFAULT_KEYS = _SERVO_KEYS - {"id", "name", "angle", "joint"}
_ROBOT_KEYS = {"name", "protocol", "model", "baud", "checksum"}
_SAFETY_KEYS = {"rest_after_s", "rest_speed"}
_SECTIONS = {"robot", "safety", "defaults", "servo", "arm", "urdf"}  # [arm.*], [urdf]: kinematics (issue 12)


def _check_keys(file: str, where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise RobotFileError(f"{file}: {where} must be a table, got {table!r}"[:200])
    unknown = sorted(set(table) - allowed)
    if unknown:
        hints = []
        for k in unknown:
            close = difflib.get_close_matches(k, allowed, n=1)
            hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise RobotFileError(
            f"{file}: {where}: unknown keys [{', '.join(hints)}]; allowed: {', '.join(sorted(allowed))}"
        )
    return table


def _protocol(file: str, head: dict[str, Any]) -> tuple[str, str | None, WireProtocol]:
    """The ``[robot]`` protocol and servo model, and the protocol object that says what they can carry."""
    protocol = head.get("protocol", "telearm-ascii")
    if not isinstance(protocol, str) or protocol not in PROTOCOLS:
        raise RobotFileError(
            f"{file}: [robot]: 'protocol' must be one of {', '.join(PROTOCOLS)}, got {protocol!r}"
        )
    model = head.get("model")
    if model is not None and (protocol not in MODEL_PROTOCOLS or not isinstance(model, str)):
        raise RobotFileError(f"{file}: [robot]: 'model' is for {', '.join(MODEL_PROTOCOLS)} only, a model name")
    try:
        return protocol, model, make_protocol(protocol, model)
    except ValueError as e:
        raise RobotFileError(f"{file}: [robot]: {e}") from None


def _joint_keys(file: str, where: str, raw: dict[str, Any], merged: dict[str, Any]) -> dict[str, Any]:
    """The servo's joint drive (``joint``; ``joint_zero``, ``joint_scale`` also from ``[defaults]``); the chain
    itself is kinematics'."""
    if "joint" not in raw:
        stray = sorted({"joint_zero", "joint_scale"} & set(raw))
        if stray:
            raise RobotFileError(f"{file}: {where}: {stray} need 'joint' (the arm joint this servo drives)")
        return {}
    joint = raw["joint"]
    if not isinstance(joint, str) or joint.count(".") != 1:
        raise RobotFileError(f"{file}: {where}: 'joint' must name an arm joint (\"right.elbow\"), got {joint!r}")
    scale = _number(file, where, "joint_scale", merged.get("joint_scale", 1.0))
    if scale == 0.0:
        raise RobotFileError(f"{file}: {where}: 'joint_scale' must not be 0")
    return {"joint": joint, "joint_zero": _number(file, where, "joint_zero", merged.get("joint_zero", 90.0)),
            "joint_scale": scale}  # fmt: skip


def parse_robot(data: dict[str, Any], file: str = "<robot>") -> Robot:
    """Build a Robot from parsed TOML, with errors that name the file, the table, the key and what is allowed.

    Everything the protocol cannot carry or the safety rules cannot honour stops here: unknown sections and
    keys, ids, speeds and pulse widths beyond the protocol's, a rest that would jump, a negative rest delay.
    """
    _check_keys(file, "top level", data, _SECTIONS)
    head = _check_keys(file, "[robot]", data.get("robot", {}), _ROBOT_KEYS)
    defaults = _check_keys(file, "[defaults]", data.get("defaults", {}), _DEFAULT_KEYS)
    safety = _check_keys(file, "[safety]", data.get("safety", {}), _SAFETY_KEYS)
    protocol, model, wire = _protocol(file, head)
    id_max = wire.max_id
    angle_lo, angle_hi = wire.angle_range
    baud = head.get("baud", 115200)
    if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
        raise RobotFileError(f"{file}: [robot]: 'baud' must be a positive integer (e.g. 115200), got {baud!r}")
    checksum = _flag(file, "[robot]", "checksum", head.get("checksum", False))
    if checksum and not wire.has_checksum:
        raise RobotFileError(f"{file}: [robot]: 'checksum' must be false: the {protocol} protocol has no checksum")
    name = head.get("name", Path(file).stem)
    if not isinstance(name, str):
        raise RobotFileError(f"{file}: [robot]: 'name' must be a string, got {name!r}")
    rest_after_s = _number(file, "[safety]", "rest_after_s", safety.get("rest_after_s", 1.0))
    if rest_after_s < 0:
        raise RobotFileError(f"{file}: [safety]: 'rest_after_s' must be >= 0 seconds, got {rest_after_s!r}")
    rest_speed = _number(file, "[safety]", "rest_speed", safety.get("rest_speed", 30.0))
    if not 0 < rest_speed <= wire.max_speed:
        raise RobotFileError(
            f"{file}: [safety]: 'rest_speed' must be above 0 (0 would jump to rest) and at most "
            f"{wire.max_speed:g} deg/s ({protocol}), got {rest_speed!r}"
        )
    servos_raw = data.get("servo")
    if not isinstance(servos_raw, list) or not servos_raw:
        raise RobotFileError(f"{file}: expected one or more [[servo]] tables")
    servos = []
    seen: set[int] = set()
    for n, raw in enumerate(servos_raw, start=1):
        where = f"servo #{n}"
        _check_keys(file, where, raw, _SERVO_KEYS)
        merged = defaults | raw
        sid = raw.get("id")
        if isinstance(sid, bool) or not isinstance(sid, int) or not 0 <= sid <= id_max:
            raise RobotFileError(
                f"{file}: {where}: 'id' must be an integer 0..{id_max} (the channels {protocol} can carry), "
                f"got {sid!r}"
            )
        if sid in seen:
            raise RobotFileError(f"{file}: {where}: duplicate id {sid}")
        seen.add(sid)
        if not isinstance(raw.get("angle"), str):
            raise RobotFileError(f"{file}: {where}: 'angle' must name an angle channel, e.g. \"right.alpha\"")
        spec = ServoSpec(
            id=sid,
            name=str(raw.get("name", f"servo {sid}")),
            channel=raw["angle"],
            input_range=_pair(file, where, "input_range", merged.get("input_range", [0.0, 180.0])),
            servo_range=_pair(file, where, "servo_range", merged.get("servo_range", [0.0, 180.0])),
            limits=_pair(file, where, "limits", merged.get("limits", [0.0, 180.0])),
            invert=_flag(file, where, "invert", merged.get("invert", False)),
            trim=_number(file, where, "trim", merged.get("trim", 0.0)),
            speed=_number(file, where, "speed", merged.get("speed", 120.0)),
            rest=_number(file, where, "rest", merged.get("rest", 90.0)),
            pulse_range_us=_pair(file, where, "pulse_range_us", merged.get("pulse_range_us", [500.0, 2500.0])),
            **_joint_keys(file, where, raw, merged),
        )
        if spec.input_range[0] == spec.input_range[1]:
            raise RobotFileError(f"{file}: {where}: 'input_range' must not be empty")
        lo, hi = spec.limits
        if not angle_lo <= lo < hi <= angle_hi:
            raise RobotFileError(
                f"{file}: {where}: 'limits' must satisfy {angle_lo:g} <= low < high <= {angle_hi:g} ({protocol})"
            )
        if not lo <= spec.rest <= hi:
            raise RobotFileError(f"{file}: {where}: 'rest' {spec.rest} is outside its limits {spec.limits}")
        if not 0.0 <= spec.speed <= wire.max_speed:
            raise RobotFileError(
                f"{file}: {where}: 'speed' must be 0..{wire.max_speed:g} deg/s ({protocol}), got {spec.speed!r}"
            )
        p_lo, p_hi = spec.pulse_range_us
        pulse_lo, pulse_hi = wire.pulse_range_us
        if not pulse_lo <= p_lo < p_hi <= pulse_hi:
            raise RobotFileError(
                f"{file}: {where}: 'pulse_range_us' must satisfy {pulse_lo:g} <= low < high <= {pulse_hi:g} us "
                f"({protocol}; a reversed servo is 'invert = true'), got {[p_lo, p_hi]}"
            )
        servos.append(spec)
    return Robot(
        name=name,
        servos=tuple(servos),
        protocol=protocol,
        model=model,
        baud=baud,
        checksum=checksum,
        rest_after_s=rest_after_s,
        rest_speed=rest_speed,
        source=file,
        extra={k: data[k] for k in ("arm", "urdf") if k in data},  # the kinematic model: telearm.kinematics
    )


def load_robot(path: str | Path) -> Robot:
    """Read a robot TOML file; a malformed file stops here with the file, line or key, and what was expected."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RobotFileError(f"{p}: no such robot file") from None
    except IsADirectoryError:
        raise RobotFileError(f"{p}: is a directory, expected a robot file (.toml)") from None
    except UnicodeDecodeError as e:
        raise RobotFileError(f"{p}: not a text file (UTF-8): {e.reason} at byte {e.start}") from None
    except OSError as e:
        raise RobotFileError(f"{p}: cannot read the robot file: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise RobotFileError(f"{p}: not valid TOML: {e}") from None
    return parse_robot(data, str(p))

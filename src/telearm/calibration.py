"""Guided servo calibration: jog one servo at a time to the robot's zero pose and its two mechanical stops,
then write ``trim``/``rest``, ``limits`` and ``invert`` into a copy of the robot file.

The zero pose is the robot's rest pose as its robot file describes it (Telebot: arms hanging down, the
paper's Alpha 90, Beta 180, Gamma 90, Delta 90): where the servo really has to be for that pose becomes
its ``rest``, and ``trim`` shifts the servo's drive (the joint drive where the servo names a joint, as the
default kinematic retargeter uses it; else the paper's ``map()``) so the operator's arms-down pose and the
robot's agree. The stops are written pulled in by a
margin so the horn never presses against them. ``invert`` flips the servo's direction when ``+`` turns
it the wrong way. Only the servo being calibrated moves, slowly, and never outside the protocol's range.
The copy keeps the file's comments and layout (tomlkit) and is loaded back exactly as a hand-edited file
is, so a value the robot file would refuse is never written.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from telearm.errors import ParameterError
from telearm.protocols import WireProtocol
from telearm.servo import Robot, ServoMap, ServoSpec, load_robot, processing_map

#: Jog step sizes (degrees) on keys 1, 2, 3.
STEPS = (0.5, 2.0, 10.0)
#: Ramp speed for every calibration move (deg/s): slow enough to stop before a mechanical stop.
JOG_SPEED = 30.0
#: How far inside a marked mechanical stop the written limit lies (degrees).
MARGIN_DEG = 2.0

HELP = (
    "keys: + / - jog (or d / a), 1 2 3 step 0.5/2/10 deg, z zero pose here, [ lower stop here, ] upper stop "
    "here, i invert, n next servo, b previous, q save and quit, x quit without saving"
)


@dataclass
class ServoMarks:
    """What the user marked for one servo, in servo degrees (None: not marked, keep the file's value)."""

    zero: float | None = None
    lower: float | None = None
    upper: float | None = None
    invert_toggled: bool = False


@dataclass
class Calibration:
    """The calibration session: feed it keys with :meth:`key`; it writes moves through ``send``."""

    robot: Robot
    protocol: WireProtocol
    send: Callable[[bytes], None]
    margin: float = MARGIN_DEG
    index: int = 0
    step: float = STEPS[1]
    marks: dict[int, ServoMarks] = field(default_factory=dict)
    angles: dict[int, float] = field(default_factory=dict)
    done: bool = False
    saved: bool = False

    def __post_init__(self) -> None:
        self._map = ServoMap(self.robot, self.robot.channels)
        for s in self.robot.servos:
            self.marks[s.id] = ServoMarks()
            self.angles[s.id] = s.rest
        self._move()

    @property
    def servo(self) -> int:
        return self.robot.servos[self.index].id

    def _move(self) -> None:
        """Send the servo being calibrated (only that one) to its jog angle at the jog speed."""
        sid = self.servo
        lo, hi = self.protocol.angle_range
        self.angles[sid] = float(np.clip(self.angles[sid], lo, hi))
        n = len(self.robot.servos)
        degrees = np.array([self.angles[s.id] for s in self.robot.servos])
        cmd = self._map.commands(degrees, np.full(n, JOG_SPEED))[self.index]
        self.send(self.protocol.encode([cmd], self.robot.checksum))

    def status(self) -> str:
        s = self.robot.servos[self.index]
        m = self.marks[s.id]

        def f(v: float | None) -> str:
            return "-" if v is None else f"{v:.1f}"

        inv = not s.invert if m.invert_toggled else s.invert
        return (
            f"servo {s.id} ({self.index + 1}/{len(self.robot.servos)}) {s.name}: at {self.angles[s.id]:.1f} deg, "
            f"step {self.step:g}; zero {f(m.zero)} lower {f(m.lower)} upper {f(m.upper)} invert {inv}"
        )

    def key(self, k: str) -> str:
        """Apply one key; returns the status line (or what went wrong) to show."""
        sid = self.servo
        m = self.marks[sid]
        if k in "+=d":
            self.angles[sid] += self.step
            self._move()
        elif k in "-a":
            self.angles[sid] -= self.step
            self._move()
        elif k in "123":
            self.step = STEPS[int(k) - 1]
        elif k == "z":
            m.zero = self.angles[sid]
        elif k == "[":
            m.lower = self.angles[sid]
        elif k == "]":
            m.upper = self.angles[sid]
        elif k == "i":
            m.invert_toggled = not m.invert_toggled
        elif k in "n\r\n":
            problem = self._check(sid)
            if problem:
                return problem
            if self.index + 1 < len(self.robot.servos):
                self.index += 1
                self._move()
            else:
                return "last servo: q saves, b goes back"
        elif k == "b":
            self.index = max(0, self.index - 1)
            self._move()
        elif k == "q":
            problems = [p for p in (self._check(s.id) for s in self.robot.servos) if p]
            if problems:
                return problems[0]
            self.done = self.saved = True
            return "saving"
        elif k == "x":
            self.done = True
            return "quit without saving"
        else:
            return HELP
        return self.status()

    def _check(self, sid: int) -> str | None:
        spec = next(s for s in self.robot.servos if s.id == sid)
        m = self.marks[sid]
        lo = spec.limits[0] if m.lower is None else m.lower + self.margin
        hi = spec.limits[1] if m.upper is None else m.upper - self.margin
        zero = spec.rest if m.zero is None else m.zero
        if not lo < hi:
            return f"servo {sid}: the lower stop must be below the upper stop by more than 2 x {self.margin:g} deg"
        if not lo <= zero <= hi:
            return f"servo {sid}: the zero pose {zero:.1f} must lie between the stops ({lo:.1f} .. {hi:.1f})"
        return None

    def values(self) -> dict[int, dict[str, object]]:
        """Per servo id, the robot-file keys to write: ``limits``, ``rest``, ``trim``, ``invert``."""
        out: dict[int, dict[str, object]] = {}
        for spec in self.robot.servos:
            m = self.marks[spec.id]
            keys: dict[str, object] = {}
            if m.lower is not None or m.upper is not None:
                lo = spec.limits[0] if m.lower is None else m.lower + self.margin
                hi = spec.limits[1] if m.upper is None else m.upper - self.margin
                keys["limits"] = [round(lo, 1), round(hi, 1)]
            invert = spec.invert != m.invert_toggled
            if m.zero is not None or m.invert_toggled:
                zero = spec.rest if m.zero is None else m.zero
                keys["trim"] = round(rest_trim(spec, zero, invert), 1)
                keys["rest"] = round(zero, 1)
            if m.invert_toggled:
                keys["invert"] = invert
            out[spec.id] = keys
        return out


def rest_trim(spec: ServoSpec, zero: float, invert: bool) -> float:
    """The trim that puts the servo at ``zero`` when the operator is in the rest pose, under ``invert``.

    The rest pose's angle is read back through the drive the robot uses by default (a servo that names a
    ``joint`` is driven by ``joint_zero + joint_gain * joint + trim``, the kinematic retargeter's; else by the
    paper's ``map()``); the new trim is what the new drive leaves between that angle's servo value and
    ``zero``. Without a change of ``invert`` both drives give the same trim.
    """
    if spec.joint is not None:
        joint = (spec.rest - spec.joint_zero - spec.trim) / spec.joint_gain
        gain = -spec.joint_scale if invert else spec.joint_scale
        return float(zero - spec.joint_zero - gain * joint)
    (in0, in1), (s0, s1) = spec.input_range, spec.servo_range
    out_old = (s1, s0) if spec.invert else (s0, s1)
    out_new = (s1, s0) if invert else (s0, s1)
    angle = processing_map(np.array(spec.rest - spec.trim), *out_old, in0, in1)
    return float(zero - processing_map(angle, in0, in1, *out_new))


def write_calibrated(source: Path, values: dict[int, dict[str, object]], out: Path) -> Robot:
    """A copy of robot file ``source`` with ``values`` set on its servos (by id), comments kept; the copy is
    loaded back as any robot file and returned. It is checked before it replaces ``out`` (which may be
    ``source`` itself, a copy calibrated before): nothing changes at ``out`` if it does not load."""
    import tomlkit

    doc = tomlkit.parse(source.read_text(encoding="utf-8"))
    tables = doc.get("servo")
    if tables is None:
        raise ParameterError(f"{source}: no [[servo]] tables to calibrate")
    for table in tables:
        for key, value in values.get(int(table["id"]), {}).items():
            table[key] = value
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(tomlkit.dumps(doc), encoding="utf-8")
    try:
        load_robot(tmp)
    except Exception:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(out)
    return load_robot(out)


__all__ = [
    "HELP", "JOG_SPEED", "MARGIN_DEG", "STEPS", "Calibration", "ServoMarks", "rest_trim", "write_calibrated",
]  # fmt: skip

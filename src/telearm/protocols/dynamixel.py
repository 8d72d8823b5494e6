"""Dynamixel Protocol 1.0 and 2.0, through ROBOTIS's own ``dynamixel-sdk`` (the ``[dynamixel]`` extra).

A frame's moves become one Sync Write of goal positions (and one of speeds, sent only when a servo's speed
changes); a servo's first move is preceded by Torque Enable, so a servo never commanded stays limp, as our
firmware keeps a channel detached. The packets (header, byte stuffing, CRC-16 or checksum) are built by the
SDK's own packet handlers, captured instead of written, so the bytes are exactly what the SDK would send.

Servo degrees are the servo's own dial: 0..300 on an AX-12A (position 0..1023), 0..360 on the 360-degree
models (0..4095); a robot file's ``limits`` are in those degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from telearm.errors import ExtraMissingError
from telearm.protocols.base import Reply
from telearm.protocols.dynamixel_tables import DEFAULT_MODEL, MODELS, DynamixelModel, Register
from telearm.servo_command import ServoCommand

INSTALL_HINT = "Dynamixel servos need the dynamixel extra: .venv/bin/pip install -e '.[dynamixel]'"
BROADCAST_ID = 0xFE
MAX_ID = 0xFC  # 252


def sdk() -> Any:
    """The ``dynamixel_sdk`` module, or a one-line hint when the extra is missing."""
    try:
        import dynamixel_sdk
    except ImportError as e:
        raise ExtraMissingError(f"{INSTALL_HINT} ({e})") from None
    return dynamixel_sdk


class _Capture:
    """Stands in for the SDK's PortHandler where it only transmits: keeps the bytes instead of writing."""

    def __init__(self) -> None:
        self.is_using = False
        self.buffer = bytearray()

    def clearPort(self) -> None:
        pass

    def writePort(self, packet: Sequence[int]) -> int:
        self.buffer += bytes(packet)
        return len(packet)


def little_endian(value: int, size: int) -> list[int]:
    return [(value >> (8 * k)) & 0xFF for k in range(size)]


class Dynamixel:
    """One Dynamixel bus as a :class:`~telearm.protocols.base.WireProtocol`. Keeps which servos are
    attached and each one's last speed, so use one object per bus."""

    has_checksum = False  # every packet carries its CRC/checksum; the robot file's option does not apply
    max_id = MAX_ID
    pulse_range_us = (0.0, math.inf)  # no pulses on the wire: a robot file's pulse_range_us is not used
    answers_every_line = False  # status packets are read by request/response (links.dynamixel_link)

    def __init__(self, version: int, model: str | None = None) -> None:
        name = model or DEFAULT_MODEL[version]
        try:
            self.model: DynamixelModel = MODELS[name]
        except KeyError:
            raise ValueError(f"unknown Dynamixel model {name!r}; known: {', '.join(MODELS)}") from None
        if self.model.protocol != version:
            raise ValueError(f"{name} speaks Protocol {self.model.protocol}.0, not {version}.0")
        self.version = version
        self.name = f"dynamixel{version}"
        self.angle_range = (0.0, self.model.range_deg)
        self.max_speed = self.model.max_speed_units * self.model.speed_unit_rpm * 6.0  # rpm -> deg/s
        self.packet_handler = sdk().PacketHandler(float(version))
        self.attached: set[int] = set()
        self._speed: dict[int, int] = {}

    # -- units -------------------------------------------------------------------------------------------

    def position(self, angle: float) -> int:
        """Servo degrees to the goal-position register, refusing what the dial cannot reach."""
        units = round(angle * self.model.units_per_degree())
        if not 0 <= units < self.model.position_units:
            raise ValueError(f"{self.model.name}: angle {angle} deg outside 0..{self.model.range_deg:g}")
        return units

    def angle(self, position: int) -> float:
        return position / self.model.units_per_degree()

    def speed_units(self, deg_per_s: float) -> int:
        """Degrees per second to the speed register (0: as fast as it goes, which 0 deg/s also means)."""
        if deg_per_s <= 0:
            return 0
        units = round(deg_per_s / 6.0 / self.model.speed_unit_rpm)  # deg/s / 6 = rpm
        return min(max(units, 1), self.model.max_speed_units)

    # -- packets -----------------------------------------------------------------------------------------

    def _sync_write(self, register: Register, values: dict[int, int]) -> bytes:
        port = _Capture()
        group = sdk().GroupSyncWrite(port, self.packet_handler, register.address, register.size)
        for servo_id, value in values.items():
            group.addParam(servo_id, little_endian(value, register.size))
        result = group.txPacket()
        if result != 0:
            raise ValueError(f"dynamixel-sdk refused the sync write: {self.packet_handler.getTxRxResult(result)}")
        return bytes(port.buffer)

    def torque(self, ids: Sequence[int], on: bool) -> bytes:
        """Torque Enable (attach) or disable (limp) for ``ids``, as one Sync Write."""
        if not ids:
            return b""
        for i in ids:
            (self.attached.add if on else self.attached.discard)(i)
        return self._sync_write(self.model.torque_enable, {i: int(on) for i in ids})

    def encode(self, commands: Sequence[ServoCommand], checksum: bool = False) -> bytes:
        if checksum:
            raise ValueError("Dynamixel packets always carry their own CRC/checksum; leave 'checksum' off")
        if not commands:
            return b""
        for c in commands:
            if not 0 <= c.servo_id <= MAX_ID:
                raise ValueError(f"Dynamixel id {c.servo_id} outside 0..{MAX_ID}")
        goals = {c.servo_id: self.position(c.angle) for c in commands}
        out = bytearray()
        speeds = {c.servo_id: self.speed_units(c.speed) for c in commands}
        changed = {i: u for i, u in speeds.items() if self._speed.get(i) != u}
        if changed:
            out += self._sync_write(self.model.speed, changed)
            self._speed.update(changed)
        new = [i for i in goals if i not in self.attached]
        out += self._sync_write(self.model.goal_position, goals)
        # Torque on after the first goal is in place, so a servo never jumps to a stale goal when attached.
        out += self.torque(new, True)
        return bytes(out)

    def status_query(self, checksum: bool = False) -> bytes | None:
        return None  # status is read by request/response through the SDK (links.dynamixel_link)

    def parse_reply(self, line: bytes) -> Reply | None:
        return None

    def watchdog_command(self, millis: int, checksum: bool = False) -> bytes | None:
        return None  # no command watchdog this host switches on (the X series' Bus Watchdog is not used)


def make_dynamixel1(model: str | None = None) -> Dynamixel:
    return Dynamixel(1, model)


def make_dynamixel2(model: str | None = None) -> Dynamixel:
    return Dynamixel(2, model)

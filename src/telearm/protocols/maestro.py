"""Pololu Maestro compact serial protocol (Maestro user's guide, section 5.e "Serial Servo Commands").

Set Target is ``0x84, channel, target & 0x7F, (target >> 7) & 0x7F`` with the target in quarter-microseconds;
Set Speed is ``0x87, channel, speed & 0x7F, (speed >> 7) & 0x7F`` in units of (0.25 us)/(10 ms), 0 meaning
unlimited. Set Speed is sent only when a channel's speed changes, so a steady stream costs 4 bytes a servo.
Servo ids are the Maestro's channels. The compact protocol has no checksum (its CRC mode is not used here).
"""

from __future__ import annotations

from collections.abc import Sequence

from telearm.protocols.base import Reply
from telearm.servo_command import ServoCommand

SET_TARGET = 0x84
SET_SPEED = 0x87
MAX_TARGET = (1 << 14) - 1  # 14 bits in two 7-bit data bytes
MAX_CHANNEL = 23  # the largest Maestro (Mini Maestro 24-channel)


def _seven_bit_pair(value: int) -> bytes:
    return bytes([value & 0x7F, (value >> 7) & 0x7F])


def set_target(channel: int, pulse_us: float) -> bytes:
    quarters = round(pulse_us * 4)
    if not 0 <= quarters <= MAX_TARGET or not 0 <= channel <= MAX_CHANNEL:
        raise ValueError(f"Maestro target {pulse_us} us on channel {channel} is out of range")
    return bytes([SET_TARGET, channel]) + _seven_bit_pair(quarters)


def set_speed(channel: int, units: int) -> bytes:
    if not 0 <= units <= MAX_TARGET:
        raise ValueError(f"Maestro speed {units} out of range")
    return bytes([SET_SPEED, channel]) + _seven_bit_pair(units)


class Maestro:
    """The compact protocol as a :class:`~telearm.protocols.base.WireProtocol`. Keeps each channel's last
    speed so it is sent only when it changes: use one object per link."""

    name = "maestro"
    max_id = MAX_CHANNEL
    has_checksum = False
    angle_range = (0.0, 180.0)
    max_speed = 1000.0  # the same ceiling as telearm-ascii: faster ramps are not a hobby servo's
    pulse_range_us = (0.0, MAX_TARGET / 4)  # 14-bit targets in quarter-microseconds
    answers_every_line = False

    def __init__(self) -> None:
        self._speed: dict[int, int] = {}

    def status_query(self, checksum: bool = False) -> bytes | None:
        return None

    def parse_reply(self, line: bytes) -> Reply | None:
        return None

    def watchdog_command(self, millis: int, checksum: bool = False) -> bytes | None:
        return None  # no command watchdog: the host cannot make this controller stop by itself

    def encode(self, commands: Sequence[ServoCommand], checksum: bool = False) -> bytes:
        if checksum:
            raise ValueError("the Maestro compact protocol is used without CRC")
        out = bytearray()
        for c in commands:
            # us/s -> quarter-microseconds per 10 ms: * 4 / 100.
            units = round(c.speed_us_per_s * 4 / 100)
            if self._speed.get(c.servo_id) != units:
                out += set_speed(c.servo_id, units)
                self._speed[c.servo_id] = units
            out += set_target(c.servo_id, c.pulse_us)
        return bytes(out)

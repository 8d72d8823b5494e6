"""Lynxmotion SSC-32 / SSC-32U ASCII commands, for users who drive their servos with that board.

One command group per frame: ``#<ch>P<pw>S<spd>`` for every servo, then a carriage return; the board starts
all the moves of a group together when the CR arrives (SSC-32U user guide, "Command Group"). ``<pw>`` is
the pulse width in microseconds and ``<spd>`` the speed in microseconds per second; servo ids are the
board's channels (0..31). The SSC-32 sends no reply to moves and has no checksum.
"""

from __future__ import annotations

from collections.abc import Sequence

from telearm.protocols.base import Reply
from telearm.servo_command import ServoCommand

MAX_CHANNEL = 31  # SSC-32U user guide: channels 0 to 31


def encode_group(commands: Sequence[ServoCommand], with_checksum: bool = False) -> bytes:
    """One command group. A speed of 0 (as fast as possible) omits ``S``: the SSC-32's "no speed limit"."""
    if with_checksum:
        raise ValueError("the SSC-32 protocol has no checksum")
    parts = []
    for c in commands:
        if not 0 <= c.servo_id <= MAX_CHANNEL:
            raise ValueError(f"SSC-32 channel {c.servo_id} outside 0..{MAX_CHANNEL}")
        part = f"#{c.servo_id}P{round(c.pulse_us)}"
        if c.speed_us_per_s > 0:
            part += f"S{max(1, round(c.speed_us_per_s))}"
        parts.append(part)
    return ("".join(parts) + "\r").encode("ascii")


class Ssc32:
    """The SSC-32 command groups as a :class:`~telearm.protocols.base.WireProtocol`: no replies to moves."""

    name = "ssc32"
    max_id = MAX_CHANNEL
    has_checksum = False
    angle_range = (0.0, 180.0)
    max_speed = 1000.0  # the same ceiling as telearm-ascii: faster ramps are not a hobby servo's
    pulse_range_us = (500.0, 2500.0)  # SSC-32U user guide: 500 to 2500 us
    answers_every_line = False

    def encode(self, commands: Sequence[ServoCommand], checksum: bool = False) -> bytes:
        return encode_group(commands, checksum)

    def status_query(self, checksum: bool = False) -> bytes | None:
        return None

    def parse_reply(self, line: bytes) -> Reply | None:
        return None

    def watchdog_command(self, millis: int, checksum: bool = False) -> bytes | None:
        return None  # no command watchdog: the host cannot make this controller stop by itself

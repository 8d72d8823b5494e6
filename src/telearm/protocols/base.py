"""What every wire protocol offers the pipeline and the link, and the controller replies they share.

A protocol is an object (not a bare function) because some keep state (the Maestro sends a channel's speed
only when it changes) and because the link needs more than the encoder: how to ask the controller for its
state, and how to read what comes back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from telearm.servo_command import ServoCommand


@dataclass(frozen=True)
class ChannelState:
    """One servo as the controller reports it: where it is, where it is going, whether it is driven."""

    servo_id: int
    current: float
    target: float
    attached: bool


@dataclass(frozen=True)
class Reply:
    """One line from a controller."""

    kind: str  # "OK", "ERR", "POS", "VER", "EVT"
    count: int = 0
    code: str = ""
    channels: tuple[ChannelState, ...] = ()
    text: str = ""


class WireProtocol(Protocol):
    """Commands to bytes for one kind of servo controller, and what the host reads back from it.

    A stateless protocol may also have ``encode_table(servo_ids, angles, speeds, checksum)``: every frame of a
    batch chunk at once, as text (``telearm_ascii.encode_table``); the batch then uses it instead of ``encode``
    frame by frame."""

    name: str
    #: The highest servo id (channel number) the protocol can carry; ids start at 0.
    max_id: int
    #: Whether the protocol has a per-frame checksum (a robot file may ask for it only then).
    has_checksum: bool
    #: The servo degrees it can carry (a robot file's ``limits`` must lie inside).
    angle_range: tuple[float, float]
    #: The fastest ramp a robot file may ask for, in servo degrees per second.
    max_speed: float
    #: The pulse widths (us) a robot file's ``pulse_range_us`` must stay within.
    pulse_range_us: tuple[float, float]
    #: Whether the controller answers every line (the link then paces on the answers, not only the baud).
    answers_every_line: bool

    def encode(self, commands: Sequence[ServoCommand], checksum: bool = False) -> bytes:
        """One frame's moves as the bytes to write; raises ValueError for what the controller would reject."""
        ...

    def status_query(self, checksum: bool = False) -> bytes | None:
        """The bytes that ask the controller for every channel's state, or None if it has no such query."""
        ...

    def parse_reply(self, line: bytes) -> Reply | None:
        """One line from the controller; None when the protocol sends no replies; ValueError on garbage."""
        ...

    def watchdog_command(self, millis: int, checksum: bool = False) -> bytes | None:
        """The bytes that make the controller stop on its own after ``millis`` ms without a move (0: off), or
        None if it has no command watchdog. Every live path sends it at start (docs/safety.md)."""
        ...

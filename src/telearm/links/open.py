"""The link a robot's protocol needs: line-based controllers over SerialLink, a Dynamixel bus over the SDK."""

from __future__ import annotations

from collections.abc import Sequence

from telearm.links.base import Link
from telearm.protocols import WireProtocol
from telearm.protocols.dynamixel import Dynamixel


def open_link(port: str, baud: int, protocol: WireProtocol, ids: Sequence[int] = ()) -> Link:
    """Open ``port`` for ``protocol``; ``ids`` are the robot's servos (a Dynamixel bus reads their state)."""
    if isinstance(protocol, Dynamixel):
        from telearm.links.dynamixel_link import DynamixelLink

        return DynamixelLink(port, baud, protocol, ids)
    from telearm.links.serial_link import SerialLink

    return SerialLink(port, baud, protocol=protocol)

"""The link a robot's protocol needs: line-based controllers over SerialLink, a Dynamixel bus over the SDK."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from telearm.links.base import Link
from telearm.protocols import WireProtocol
from telearm.protocols.dynamixel import Dynamixel


def open_link(
    port: str,
    baud: int,
    protocol: WireProtocol,
    ids: Sequence[int] = (),
    *,
    checksum: bool = False,
    handshake_s: float | None = 1.0,
    watchdog_ms: int | None = None,
    safe_state: Callable[[], bytes] | None = None,
) -> Link:
    """Open ``port`` for ``protocol``; ``ids`` are the robot's servos (a Dynamixel bus reads their state).

    For line-based controllers the :class:`~telearm.links.serial_link.SerialLink` does a handshake at open
    (``handshake_s``), switches the command watchdog on (``watchdog_ms``) and resends ``safe_state()`` after
    a reconnect (docs/safety.md); a Dynamixel bus has neither watchdog nor handshake here.
    """
    if isinstance(protocol, Dynamixel):
        from telearm.links.dynamixel_link import DynamixelLink

        return DynamixelLink(port, baud, protocol, ids)
    from telearm.links.serial_link import SerialLink

    return SerialLink(
        port,
        baud,
        protocol=protocol,
        checksum=checksum,
        handshake_s=handshake_s,
        watchdog_ms=watchdog_ms,
        safe_state=safe_state,
    )

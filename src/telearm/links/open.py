"""The link a robot's protocol needs: line-based controllers over SerialLink, a Dynamixel bus over the SDK."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence

from telearm.errors import ParameterError
from telearm.links.base import Link
from telearm.protocols import MODEL_PROTOCOLS, WireProtocol, make_protocol
from telearm.protocols.dynamixel import Dynamixel
from telearm.servo import Robot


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


@contextlib.contextmanager
def emulated_controller_for(robot: Robot, kind: str = "auto") -> Iterator[tuple[str, str]]:
    """(port path, controller name) of an emulated controller fit for ``robot``: an emulated Dynamixel bus for a
    Dynamixel robot; else our firmware in simavr (``kind`` "avr", or "auto" where simavr is there) or the
    Python emulator ("emulator")."""
    if robot.protocol in MODEL_PROTOCOLS:
        from telearm.links.dynamixel_bus import emulated_dynamixel_bus

        model = make_protocol(robot.protocol, robot.model).model  # type: ignore[attr-defined]
        with emulated_dynamixel_bus(model.name, tuple(s.id for s in robot.servos)) as (port, _bus):
            yield port, f"emulated Dynamixel bus ({model.name})"
        return
    if kind in ("avr", "auto"):
        from telearm.links.avr import avr_available, avr_controller

        ok, why = avr_available()
        if ok:
            with avr_controller() as port:
                yield port, "AVR firmware in simavr"
            return
        if kind == "avr":
            raise ParameterError(f"--controller avr is not available: {why}")
    from telearm.links.emulator import emulated_controller

    with emulated_controller() as (port, _ctl):
        yield port, "Python emulated controller"

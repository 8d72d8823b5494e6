"""Commands -> bytes, one module per controller protocol; ``make_protocol(name)`` picks one for a robot file.

* ``telearm-ascii``: the paper's ``<servo id + angle + speed>`` made exact (docs/protocol.md, our firmware);
* ``ssc32``: Lynxmotion SSC-32 / SSC-32U command groups;
* ``maestro``: Pololu Maestro compact protocol.
"""

from __future__ import annotations

from collections.abc import Callable

from telearm.protocols.base import ChannelState, Reply, WireProtocol
from telearm.protocols.maestro import Maestro
from telearm.protocols.ssc32 import Ssc32
from telearm.protocols.telearm_ascii import TelearmAscii

__all__ = ["PROTOCOLS", "ChannelState", "Reply", "WireProtocol", "make_protocol"]

#: Every protocol a robot file can name, by that name. Each call makes a fresh object (some keep state).
PROTOCOLS: dict[str, Callable[[], WireProtocol]] = {
    "telearm-ascii": TelearmAscii,
    "ssc32": Ssc32,
    "maestro": Maestro,
}


def make_protocol(name: str) -> WireProtocol:
    """A fresh protocol object for ``name``; ValueError naming the known ones otherwise."""
    try:
        factory = PROTOCOLS[name]
    except KeyError:
        raise ValueError(f"unknown protocol {name!r}; known: {', '.join(PROTOCOLS)}") from None
    return factory()

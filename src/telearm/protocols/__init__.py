"""Commands -> bytes, one module per controller protocol; ``make_protocol(name)`` picks one for a robot file.

* ``telearm-ascii``: the paper's ``<servo id + angle + speed>`` made exact (docs/protocol.md, our firmware);
* ``ssc32``: Lynxmotion SSC-32 / SSC-32U command groups;
* ``maestro``: Pololu Maestro compact protocol;
* ``dynamixel1`` / ``dynamixel2``: ROBOTIS Dynamixel Protocol 1.0 (AX, MX) / 2.0 (X series), through the
  ``dynamixel-sdk`` (the ``[dynamixel]`` extra); a robot file names the servo ``model``.
"""

from __future__ import annotations

from collections.abc import Callable

from telearm.protocols.base import ChannelState, Reply, WireProtocol
from telearm.protocols.dynamixel import make_dynamixel1, make_dynamixel2
from telearm.protocols.maestro import Maestro
from telearm.protocols.ssc32 import Ssc32
from telearm.protocols.telearm_ascii import TelearmAscii

__all__ = ["MODEL_PROTOCOLS", "PROTOCOLS", "ChannelState", "Reply", "WireProtocol", "make_protocol"]

#: Every protocol a robot file can name, by that name. Each call makes a fresh object (some keep state).
PROTOCOLS: dict[str, Callable[[], WireProtocol]] = {
    "telearm-ascii": TelearmAscii,
    "ssc32": Ssc32,
    "maestro": Maestro,
    "dynamixel1": make_dynamixel1,
    "dynamixel2": make_dynamixel2,
}
#: The protocols whose robot files may name a servo model (``[robot] model``).
MODEL_PROTOCOLS = ("dynamixel1", "dynamixel2")


def make_protocol(name: str, model: str | None = None) -> WireProtocol:
    """A fresh protocol object for ``name`` (and the servo ``model`` where the protocol has models);
    ValueError naming the known ones otherwise."""
    try:
        factory = PROTOCOLS[name]
    except KeyError:
        raise ValueError(f"unknown protocol {name!r}; known: {', '.join(PROTOCOLS)}") from None
    if name in MODEL_PROTOCOLS:
        return make_dynamixel1(model) if name == "dynamixel1" else make_dynamixel2(model)
    if model is not None:
        raise ValueError(f"protocol {name!r} has no servo models (got model {model!r})")
    return factory()

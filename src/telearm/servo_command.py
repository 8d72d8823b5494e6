"""``ServoCommand``: the value the servo map hands to a wire protocol (one servo's target for one frame)."""

from __future__ import annotations

from typing import NamedTuple


class ServoCommand(NamedTuple):
    """One servo's target: degrees on the servo, the matching pulse width, and the ramp speed.

    ``speed`` is in servo degrees per second (protocol v1); ``speed_us_per_s`` is the same speed as pulse
    width change per second, for protocols that count in microseconds (SSC-32, Maestro). 0 means no limit.

    A named tuple rather than a frozen dataclass: as immutable, and built eight times a frame on the live path,
    where a frozen dataclass's ``__init__`` costs several times more.
    """

    servo_id: int
    angle: float
    pulse_us: float
    speed: float
    speed_us_per_s: float = 0.0

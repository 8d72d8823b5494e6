"""``ServoCommand``: the value the servo map hands to a wire protocol (one servo's target for one frame)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ServoCommand:
    """One servo's target: degrees on the servo, the matching pulse width, and the ramp speed.

    ``speed`` is in servo degrees per second (protocol v1); ``speed_us_per_s`` is the same speed as pulse
    width change per second, for protocols that count in microseconds (SSC-32, Maestro). 0 means no limit.
    """

    servo_id: int
    angle: float
    pulse_us: float
    speed: float
    speed_us_per_s: float = 0.0

"""Dynamixel control tables: the registers telearm uses, per servo model, and their units.

Addresses, sizes and units are from the ROBOTIS e-Manual control tables of each model (Protocol 1.0:
AX-12A and MX-28/MX-64 with 1.0 firmware; Protocol 2.0: the X series, e.g. XL430-W250, XM430-W350). Kept
apart from the protocol logic so adding a model is adding a row.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypedDict


@dataclass(frozen=True)
class Register:
    """One control-table item: its address and its size in bytes (little-endian on the wire)."""

    address: int
    size: int


@dataclass(frozen=True)
class DynamixelModel:
    """What telearm needs to know of a model: its protocol, its position scale, and where things live."""

    name: str
    protocol: int  # 1 or 2
    #: Goal/present position units over the full dial: position = angle / range_deg * (units - 1) for 1.0
    #: AX (0..1023 over 0..300 deg), angle / 360 * units for the 360-degree models (0..4095).
    position_units: int
    range_deg: float
    #: One unit of the speed register in revolutions per minute (0 means "as fast as possible").
    speed_unit_rpm: float
    max_speed_units: int
    torque_enable: Register
    goal_position: Register
    #: Moving Speed (1.0) or Profile Velocity (2.0).
    speed: Register
    present_position: Register
    #: Hardware Error Status (2.0); None on 1.0, where errors come in every status packet's error byte.
    hardware_error: Register | None

    def units_per_degree(self) -> float:
        return (self.position_units - 1) / self.range_deg if self.range_deg < 360 else self.position_units / 360.0


# Protocol 1.0 status-packet error bits and Protocol 2.0 Hardware Error Status bits (e-Manual).
P1_ERROR_BITS = {
    0: "VOLTAGE",
    1: "ANGLE_LIMIT",
    2: "OVERHEAT",
    3: "RANGE",
    4: "CHECKSUM",
    5: "OVERLOAD",
    6: "INSTRUCTION",
}
P2_HARDWARE_ERROR_BITS = {0: "VOLTAGE", 2: "OVERHEAT", 3: "ENCODER", 4: "SHOCK", 5: "OVERLOAD"}


class _Layout(TypedDict):
    """The part of a model its protocol generation fixes: the registers and the speed register's range."""

    protocol: int
    max_speed_units: int
    torque_enable: Register
    goal_position: Register
    speed: Register
    present_position: Register
    hardware_error: Register | None


# Written as data, not built by functions at import time: the rows are checked value by value against the
# e-Manual by tests/protocols/test_dynamixel.py.
#: AX and MX with 1.0 firmware: Torque Enable 24, Goal Position 30, Moving Speed 32 (1..1023), Present
#: Position 36, each 2 bytes but the first.
_PROTOCOL1: _Layout = {
    "protocol": 1,
    "max_speed_units": 1023,
    "torque_enable": Register(24, 1),
    "goal_position": Register(30, 2),
    "speed": Register(32, 2),
    "present_position": Register(36, 2),
    "hardware_error": None,
}
#: X series on 2.0: 0..4095 over 360 deg; Torque Enable 64, Hardware Error Status 70, Profile Velocity 112
#: (0.229 rpm a unit, up to 32767), Goal Position 116, Present Position 132.
_PROTOCOL2: _Layout = {
    "protocol": 2,
    "max_speed_units": 32767,
    "torque_enable": Register(64, 1),
    "goal_position": Register(116, 4),
    "speed": Register(112, 4),
    "present_position": Register(132, 4),
    "hardware_error": Register(70, 1),
}

MODELS: dict[str, DynamixelModel] = {
    # 0..1023 over 0..300 deg
    "AX-12A": DynamixelModel("AX-12A", position_units=1024, range_deg=300.0, speed_unit_rpm=0.111, **_PROTOCOL1),
    # with Protocol 1.0 firmware, as on Poppy's arms
    "MX-28": DynamixelModel("MX-28", position_units=4096, range_deg=360.0, speed_unit_rpm=0.114, **_PROTOCOL1),
    "MX-64": DynamixelModel("MX-64", position_units=4096, range_deg=360.0, speed_unit_rpm=0.114, **_PROTOCOL1),
    "XL430-W250": DynamixelModel(
        "XL430-W250", position_units=4096, range_deg=360.0, speed_unit_rpm=0.229, **_PROTOCOL2
    ),
    "XM430-W350": DynamixelModel(
        "XM430-W350", position_units=4096, range_deg=360.0, speed_unit_rpm=0.229, **_PROTOCOL2
    ),
}

#: The model a robot file gets when it names only the protocol.
DEFAULT_MODEL = {1: "AX-12A", 2: "XM430-W350"}

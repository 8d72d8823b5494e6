"""Dynamixel packets: the e-Manual's example bytes, units, and what a frame of moves becomes."""

from __future__ import annotations

import pytest

pytest.importorskip("dynamixel_sdk", reason="the dynamixel extra is not installed")

from telearm.links.dynamixel_bus import crc16, p1_checksum, stuff, unstuff
from telearm.protocols import make_protocol
from telearm.protocols.dynamixel import Dynamixel
from telearm.servo import RobotFileError, parse_robot
from telearm.servo_command import ServoCommand


def test_crc_and_checksum_match_the_emanual_examples() -> None:
    # Protocol 2.0 e-Manual, "Ping" example: FF FF FD 00 01 03 00 01 19 4E (CRC 0x4E19, little-endian).
    assert crc16(bytes.fromhex("FFFFFD0001030001")) == 0x4E19
    # Protocol 1.0 e-Manual, "Ping" example: FF FF 01 02 01 FB.
    assert p1_checksum(bytes.fromhex("010201")) == 0xFB


def test_byte_stuffing_round_trips() -> None:
    body = bytes.fromhex("FFFFFD00FFFFFDFD")
    assert stuff(bytes.fromhex("FFFFFD")) == bytes.fromhex("FFFFFDFD")
    assert unstuff(stuff(body)) == body


def test_units_of_each_model() -> None:
    ax, x = Dynamixel(1, "AX-12A"), Dynamixel(2, "XM430-W350")
    assert ax.position(150.0) == 512 and ax.position(300.0) == 1023 and ax.position(0.0) == 0
    assert x.position(180.0) == 2048 and x.position(90.0) == 1024
    assert abs(x.angle(x.position(123.4)) - 123.4) <= 360 / 4096 / 2
    with pytest.raises(ValueError, match=r"outside 0\.\.300"):
        ax.position(301.0)
    # 60 deg/s = 10 rpm: 10 / 0.229 = 43.7 -> 44 units of Profile Velocity; 0 stays "no limit".
    assert x.speed_units(60.0) == 44 and x.speed_units(0.0) == 0
    assert ax.speed_units(1e6) == 1023  # clipped to the register's range


def test_a_frame_is_speed_then_goals_then_torque_for_new_servos() -> None:
    x = Dynamixel(2, "XM430-W350")
    cmds = [ServoCommand(1, 180.0, 0.0, 60.0), ServoCommand(2, 90.0, 0.0, 60.0)]
    first = x.encode(cmds)
    # Three sync writes (instruction 0x83 to the broadcast id 0xFE): profile velocity (112), goal position
    # (116), torque enable (64).
    starts = [i for i in range(len(first)) if first[i : i + 4] == b"\xff\xff\xfd\x00"]
    assert [first[i + 4] for i in starts] == [0xFE, 0xFE, 0xFE]
    assert [first[i + 7] for i in starts] == [0x83, 0x83, 0x83]
    assert [first[i + 8] | first[i + 9] << 8 for i in starts] == [112, 116, 64]
    # Goal-position params: id 1 -> 2048 (00 08 00 00), id 2 -> 1024 (00 04 00 00).
    assert bytes.fromhex("01 00080000 02 00040000") in first
    # Same speed, same servos: only the goals.
    again = x.encode(cmds)
    assert again.count(b"\xff\xff\xfd\x00") == 1 and bytes.fromhex("01 00080000") in again
    assert x.attached == {1, 2}
    assert x.torque([1, 2], False).count(b"\xff\xff\xfd\x00") == 1 and x.attached == set()


def test_robot_files_choose_protocol_and_model() -> None:
    robot = parse_robot(
        {
            "robot": {"protocol": "dynamixel1", "model": "MX-28"},
            "servo": [{"id": 200, "angle": "right.alpha", "limits": [10, 350], "rest": 180}],
        }
    )
    assert robot.model == "MX-28" and robot.servos[0].limits == (10.0, 350.0)
    with pytest.raises(RobotFileError, match="'limits' must satisfy 0 <= low < high <= 300"):
        parse_robot({"robot": {"protocol": "dynamixel1"}, "servo": [{"id": 1, "angle": "a", "limits": [0, 320]}]})
    with pytest.raises(RobotFileError, match=r"MX-28 speaks Protocol 1\.0, not 2\.0"):
        parse_robot({"robot": {"protocol": "dynamixel2", "model": "MX-28"}, "servo": [{"id": 1, "angle": "a"}]})
    with pytest.raises(RobotFileError, match="unknown Dynamixel model 'MX-99'"):
        parse_robot({"robot": {"protocol": "dynamixel1", "model": "MX-99"}, "servo": [{"id": 1, "angle": "a"}]})
    with pytest.raises(RobotFileError, match="'model' is for dynamixel1, dynamixel2 only"):
        parse_robot({"robot": {"protocol": "ssc32", "model": "MX-28"}, "servo": [{"id": 1, "angle": "a"}]})
    with pytest.raises(RobotFileError, match=r"'id' must be an integer 0\.\.252"):
        parse_robot({"robot": {"protocol": "dynamixel2"}, "servo": [{"id": 253, "angle": "a"}]})
    assert make_protocol("dynamixel2").name == "dynamixel2"


def test_control_tables_are_the_emanuals() -> None:
    """Addresses and sizes from the ROBOTIS e-Manual pages of each model (control table, RAM area)."""
    from telearm.protocols.dynamixel_tables import DEFAULT_MODEL, MODELS, Register

    p1 = (Register(24, 1), Register(30, 2), Register(32, 2), Register(36, 2), None)
    p2 = (Register(64, 1), Register(116, 4), Register(112, 4), Register(132, 4), Register(70, 1))
    expected = {
        "AX-12A": (1, 1024, 300.0, 0.111, 1023, *p1),
        "MX-28": (1, 4096, 360.0, 0.114, 1023, *p1),
        "MX-64": (1, 4096, 360.0, 0.114, 1023, *p1),
        "XL430-W250": (2, 4096, 360.0, 0.229, 32767, *p2),
        "XM430-W350": (2, 4096, 360.0, 0.229, 32767, *p2),
    }
    assert set(MODELS) == set(expected) and DEFAULT_MODEL == {1: "AX-12A", 2: "XM430-W350"}
    for name, m in MODELS.items():
        got = (m.protocol, m.position_units, m.range_deg, m.speed_unit_rpm, m.max_speed_units, m.torque_enable,
               m.goal_position, m.speed, m.present_position, m.hardware_error)  # fmt: skip
        assert (m.name, got) == (name, expected[name])
    assert MODELS["AX-12A"].units_per_degree() == 1023 / 300 and MODELS["MX-28"].units_per_degree() == 4096 / 360


def test_ids_dial_and_speed_edges() -> None:
    ax, x = Dynamixel(1, "AX-12A"), Dynamixel(2, "XM430-W350")
    assert x.encode([]) == b"" and x.torque([], True) == b""
    for servo_id in (0, 252):
        assert x.encode([ServoCommand(servo_id, 90.0, 0.0, 0.0)]).count(b"\xff\xff\xfd\x00") == 3
    for servo_id in (-1, 253):
        with pytest.raises(ValueError, match=rf"^Dynamixel id {servo_id} outside 0\.\.252$"):
            x.encode([ServoCommand(servo_id, 90.0, 0.0, 0.0)])
    with pytest.raises(ValueError, match=r"^Dynamixel packets always carry their own CRC/checksum"):
        x.encode([ServoCommand(1, 90.0, 0.0, 0.0)], True)
    assert x.position(359.9) == 4095 and ax.position(300.0) == 1023
    with pytest.raises(ValueError, match=r"^XM430-W350: angle 360\.0 deg outside 0\.\.360$"):
        x.position(360.0)  # 4096 is past the last position
    with pytest.raises(ValueError, match=r"^AX-12A: angle -0\.5 deg outside 0\.\.300$"):
        ax.position(-0.5)
    assert x.speed_units(0.5) == 1  # slower than one unit is still a limit, not "as fast as it goes"
    assert x.speed_units(-3.0) == 0 and ax.speed_units(6 * 0.111 * 2) == 2
    with pytest.raises(ValueError, match=r"^unknown Dynamixel model 'MX-999'; known: AX-12A, MX-28, MX-64"):
        Dynamixel(1, "MX-999")
    with pytest.raises(ValueError, match=r"^XM430-W350 speaks Protocol 2\.0, not 1\.0$"):
        Dynamixel(1, "XM430-W350")
    assert (x.version, x.name, x.angle_range, ax.angle_range) == (2, "dynamixel2", (0.0, 360.0), (0.0, 300.0))
    assert x.status_query() is None and x.parse_reply(b"anything") is None


def test_a_speed_change_for_some_servos_is_one_sync_write_of_those() -> None:
    x = Dynamixel(2, "XM430-W350")
    x.encode([ServoCommand(1, 90.0, 0.0, 60.0), ServoCommand(2, 90.0, 0.0, 60.0)])
    out = x.encode([ServoCommand(1, 90.0, 0.0, 120.0), ServoCommand(2, 90.0, 0.0, 60.0)])
    starts = [i for i in range(len(out)) if out[i : i + 4] == b"\xff\xff\xfd\x00"]
    assert [out[i + 8] | out[i + 9] << 8 for i in starts] == [112, 116]  # speed, then goals; no torque
    speed_packet = out[starts[0] : starts[1]]
    assert bytes([1]) + (87).to_bytes(4, "little") in speed_packet  # 120 deg/s = 20 rpm = 87 units, id 1 only
    assert bytes([2]) + (44).to_bytes(4, "little") not in speed_packet

"""SSC-32 and Pololu Maestro encoders against the byte examples in their manufacturers' manuals."""

from __future__ import annotations

import pytest

from telearm.filters import make_filter
from telearm.pipeline import Pipeline
from telearm.protocols import make_protocol
from telearm.protocols.maestro import Maestro, set_speed, set_target
from telearm.protocols.ssc32 import encode_group
from telearm.servo import RobotFileError, parse_robot
from telearm.servo_command import ServoCommand
from telearm.vectorize import PaperVectorizer


def test_ssc32_manual_examples() -> None:
    # SSC-32U user guide: "#5P1500S750<cr>" and the group "#5 P1600 #10 P750 ... <cr>".
    assert encode_group([ServoCommand(5, 90.0, 1500.0, 0.0, 750.0)]) == b"#5P1500S750\r"
    assert (
        encode_group([ServoCommand(5, 0, 1600.0, 0, 0), ServoCommand(10, 0, 750.0, 0, 0)]) == b"#5P1600#10P750\r"
    )
    with pytest.raises(ValueError):
        encode_group([ServoCommand(32, 0, 1500.0, 0, 0)])


def test_maestro_manual_examples() -> None:
    # Maestro user's guide 5.e: channel 2 to 1500 us is 0x84 0x02 0x70 0x2E; speed 140 on channel 5 is
    # 0x87 0x05 0x0C 0x01 (140 x 0.25 us / 10 ms = 3.5 us/ms).
    assert set_target(2, 1500.0) == bytes([0x84, 0x02, 0x70, 0x2E])
    assert set_speed(5, 140) == bytes([0x87, 0x05, 0x0C, 0x01])
    enc = Maestro().encode
    first = enc([ServoCommand(5, 90.0, 1500.0, 0.0, 3500.0)])
    assert first == bytes([0x87, 0x05, 0x0C, 0x01, 0x84, 0x05, 0x70, 0x2E])
    # Same speed again: only the target is sent.
    assert enc([ServoCommand(5, 90.0, 1500.0, 0.0, 3500.0)]) == bytes([0x84, 0x05, 0x70, 0x2E])


def test_robot_file_picks_the_protocol() -> None:
    robot = parse_robot(
        {"robot": {"protocol": "ssc32"}, "servo": [{"id": 0, "angle": "right.alpha", "speed": 90}]}
    )
    pipe = Pipeline(PaperVectorizer(), make_filter("none"), robot)
    assert pipe.shutdown_bytes() == b"#0P1500S333\r"  # rest 90 deg = 1500 us; 30 deg/s = 333 us/s
    with pytest.raises(RobotFileError, match="protocol"):
        parse_robot({"robot": {"protocol": "dynamixel"}, "servo": [{"id": 0, "angle": "a"}]})
    with pytest.raises(ValueError):
        make_protocol("dynamixel")


def test_maestro_ranges_are_its_channels_and_14_bit_values() -> None:
    top = (1 << 14) - 1
    assert set_target(0, 0.0) == bytes([0x84, 0, 0, 0])
    assert set_target(23, top / 4) == bytes([0x84, 23, 0x7F, 0x7F])  # the largest target on the last channel
    assert set_speed(0, 0) == bytes([0x87, 0, 0, 0]) and set_speed(1, top) == bytes([0x87, 1, 0x7F, 0x7F])
    for channel, pulse in ((24, 1500.0), (-1, 1500.0), (0, (top + 1) / 4), (0, -0.25)):
        with pytest.raises(ValueError, match=rf"^Maestro target {pulse} us on channel {channel} is out of range$"):
            set_target(channel, pulse)
    for units in (-1, top + 1):
        with pytest.raises(ValueError, match=rf"^Maestro speed {units} out of range$"):
            set_speed(0, units)


def test_maestro_sends_each_changed_speed_once_per_channel_in_one_frame() -> None:
    enc = Maestro().encode
    two = [ServoCommand(1, 0.0, 1000.0, 0.0, 2500.0), ServoCommand(2, 0.0, 2000.0, 0.0, 0.0)]
    first = bytes([0x87, 1, 100, 0, 0x84, 1, 0x20, 0x1F])  # 2500 us/s = 100 units; 1000 us = 4000 quarters
    assert enc(two) == first + bytes([0x87, 2, 0, 0, 0x84, 2, 0x40, 0x3E])
    with pytest.raises(ValueError, match=r"^the Maestro compact protocol is used without CRC$"):
        enc(two, True)


def test_ssc32_channels_speeds_and_no_checksum() -> None:
    assert encode_group([ServoCommand(31, 0.0, 2500.0, 0.0, 1.0)]) == b"#31P2500S1\r"
    assert encode_group([ServoCommand(0, 0.0, 500.0, 0.0, 1.4)]) == b"#0P500S1\r"
    assert encode_group([ServoCommand(0, 0.0, 500.0, 0.0, 0.4)]) == b"#0P500S1\r"  # a slow speed stays a limit
    assert encode_group([ServoCommand(0, 0.0, 500.0, 0.0, 2.0)]) == b"#0P500S2\r"
    for channel in (32, -1):
        with pytest.raises(ValueError, match=rf"^SSC-32 channel {channel} outside 0\.\.31$"):
            encode_group([ServoCommand(channel, 0.0, 1500.0, 0.0, 0.0)])
    with pytest.raises(ValueError, match=r"^the SSC-32 protocol has no checksum$"):
        encode_group([ServoCommand(0, 0.0, 1500.0, 0.0, 0.0)], True)


def test_the_board_objects_send_no_status_query_and_read_no_replies() -> None:
    from telearm.protocols.ssc32 import Ssc32

    cmds = [ServoCommand(5, 90.0, 1500.0, 0.0, 750.0)]
    s, m = Ssc32(), Maestro()
    assert s.encode(cmds) == encode_group(cmds) == b"#5P1500S750\r"
    with pytest.raises(ValueError, match=r"^the SSC-32 protocol has no checksum$"):
        s.encode(cmds, True)
    for p in (s, m):
        assert p.status_query() is None and p.status_query(True) is None and p.parse_reply(b"OK 1\n") is None

"""Robot files and the paper's map(): ranges, inversion, trim, limits, and errors that name the place."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.servo import RobotFileError, ServoMap, load_robot, parse_robot, processing_map

ROOT = Path(__file__).parents[1]


def test_processing_map_matches_its_definition() -> None:
    # map(value, start1, stop1, start2, stop2) = start2 + (stop2 - start2) * (value - start1) / (stop1 - start1)
    assert processing_map(np.float64(50.0), 0.0, 100.0, 0.0, 180.0) == pytest.approx(90.0)
    assert processing_map(np.float64(30.0), 20.0, 40.0, 180.0, 0.0) == pytest.approx(90.0)
    assert processing_map(np.float64(150.0), 0.0, 100.0, 0.0, 10.0) == pytest.approx(15.0)  # unclamped


def test_telebot_is_the_papers_robot() -> None:
    robot = load_robot(ROOT / "robots" / "telebot.toml")
    assert [s.id for s in robot.servos] == list(range(1, 9))
    assert robot.channels == PAPER_CHANNELS
    assert robot.baud == 115200 and robot.protocol == "telearm-ascii"


def test_map_inversion_trim_and_limits() -> None:
    robot = parse_robot(
        {
            "servo": [
                {"id": 1, "angle": "a", "input_range": [0, 90], "servo_range": [0, 180]},
                {"id": 2, "angle": "a", "input_range": [0, 90], "servo_range": [0, 180], "invert": True},
                {"id": 3, "angle": "b", "trim": 5.0, "limits": [10, 170], "rest": 90},
            ]
        }
    )
    m = ServoMap(robot, ("a", "b"))
    deg, clamped = m.apply(np.array([[45.0, 168.0], [0.0, 2.0], [100.0, np.nan]]))
    np.testing.assert_allclose(deg[0], [90.0, 90.0, 170.0])
    np.testing.assert_allclose(deg[1], [0.0, 180.0, 10.0])
    assert deg[2, 0] == 180.0 and deg[2, 1] == 0.0 and np.isnan(deg[2, 2])
    assert clamped.tolist() == [[False, False, True], [False, False, True], [True, True, False]]
    np.testing.assert_allclose(m.pulses(np.array([0.0, 90.0, 180.0])), [500.0, 1500.0, 2500.0])


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("", "[[servo]]"),
        ('[[servo]]\nangle = "a"\n', "'id'"),
        ('[[servo]]\nid = 1\nangle = "a"\n[[servo]]\nid = 1\nangle = "b"\n', "duplicate id 1"),
        ("[[servo]]\nid = 1\n", "'angle'"),
        ('[[servo]]\nid = 1\nangle = "a"\nlimits = [0, 200]\n', "'limits'"),
        ('[[servo]]\nid = 1\nangle = "a"\nspeed = "fast"\n', "'speed' must be a number"),
        ('[[servo]]\nid = 1\nangle = "a"\nrest = 190\nlimits = [0, 180]\n', "'rest'"),
        ('[[servo]]\nid = 1\nangle = "a"\nspin = 1\n', "unknown keys ['spin']"),
        ("[[servo]\nid = 1\n", "not valid TOML"),
    ],
)
def test_robot_file_errors_name_file_and_key(tmp_path: Path, text: str, needle: str) -> None:
    p = tmp_path / "r.toml"
    p.write_text(text)
    with pytest.raises(RobotFileError) as e:
        load_robot(p)
    assert "r.toml" in str(e.value) and needle in str(e.value)


# -- issue 13: a robot file the protocol or the safety rules cannot honour stops at load --------------------

_SERVO = '[[servo]]\nid = 1\nangle = "a"\n'


@pytest.mark.parametrize(
    ("text", "needles"),
    [
        ("[safety]\nrest_speed = 0\n" + _SERVO, ["[safety]", "'rest_speed'", "above 0", "1000"]),
        ("[safety]\nrest_speed = 1500\n" + _SERVO, ["'rest_speed'", "at most 1000 deg/s (telearm-ascii)", "1500"]),
        ("[safety]\nrest_after_s = -1\n" + _SERVO, ["[safety]", "'rest_after_s'", ">= 0", "-1"]),
        ('[robot]\nchecksum = "no"\n' + _SERVO, ["[robot]", "'checksum'", "true or false", "'no'"]),
        ('[robot]\nprotocol = "ssc32"\nchecksum = true\n' + _SERVO, ["'checksum'", "ssc32 protocol has no"]),
        ("[robot]\nbaud = 0\n" + _SERVO, ["[robot]", "'baud'", "positive integer", "got 0"]),
        ("[robot]\nbaud = -9600\n" + _SERVO, ["'baud'", "-9600"]),
        ('[robot]\nbaud = "fast"\n' + _SERVO, ["'baud'", "'fast'"]),
        (_SERVO + "pulse_range_us = [2500, 500]\n", ["servo #1", "'pulse_range_us'", "low < high", "invert"]),
        (_SERVO + "pulse_range_us = [-100, 2500]\n", ["'pulse_range_us'", "200 <= low", "-100"]),
        (_SERVO + "pulse_range_us = [500, 9000]\n", ["'pulse_range_us'", "<= 2500 us"]),
        ('[robot]\nprotocol = "ssc32"\n' + _SERVO + "pulse_range_us = [400, 2500]\n", ["500 <= low", "ssc32"]),
        (_SERVO + 'invert = "yes"\n', ["servo #1", "'invert'", "true or false"]),
        ("[saftey]\nrest_speed = 10\n" + _SERVO, ["top level", "'saftey'", "did you mean 'safety'", "allowed:"]),
        ("[safety]\nrest_afer_s = 2\n" + _SERVO, ["[safety]", "'rest_afer_s'", "did you mean 'rest_after_s'"]),
        ("[robot]\nprotocl = \"ssc32\"\n" + _SERVO, ["[robot]", "'protocl'", "did you mean 'protocol'"]),
        ("[defaults]\nsped = 30\n" + _SERVO, ["[defaults]", "'sped'", "did you mean 'speed'"]),
        ("[defaults]\nid = 3\n" + _SERVO, ["[defaults]", "'id'"]),
        (_SERVO + "limts = [0, 90]\n", ["servo #1", "'limts'", "did you mean 'limits'"]),
        ('safety = 3\n' + _SERVO, ["[safety] must be a table"]),
        ("servo = [1, 2]\n", ["servo #1 must be a table"]),
        ('[robot]\nprotocol = "ssc32"\n[[servo]]\nid = 32\nangle = "a"\n', ["'id'", "0..31", "ssc32", "got 32"]),
        ('[robot]\nprotocol = "maestro"\n[[servo]]\nid = 24\nangle = "a"\n', ["'id'", "0..23", "maestro"]),
        ('[[servo]]\nid = 100\nangle = "a"\n', ["'id'", "0..99", "telearm-ascii"]),
        ('[[servo]]\nid = true\nangle = "a"\n', ["'id'", "got True"]),
        ('[robot]\nprotocol = "dynamixel"\n' + _SERVO, ["'protocol'", "telearm-ascii, ssc32, maestro"]),
    ],
)
def test_robot_file_values_the_link_cannot_carry(tmp_path: Path, text: str, needles: list[str]) -> None:
    p = tmp_path / "bad-robot.toml"
    p.write_text(text)
    with pytest.raises(RobotFileError) as e:
        load_robot(p)
    msg = str(e.value)
    assert msg.startswith(str(p)), msg
    for needle in needles:
        assert needle in msg, (needle, msg)


def test_kinematics_keys_and_arm_sections_are_known(tmp_path: Path) -> None:
    text = (
        '[arm.right]\nchain = "x"\n'
        "[defaults]\njoint_scale = -1.0\n"
        '[[servo]]\nid = 1\nangle = "a"\njoint = "right.shoulder_pitch"\njoint_zero = 90.0\njoint_scale = 1.0\n'
    )
    p = tmp_path / "arm.toml"
    p.write_text(text)
    robot = load_robot(p)
    assert robot.servos[0].channel == "a"


def test_the_edges_of_what_is_allowed_load(tmp_path: Path) -> None:
    p = tmp_path / "edge.toml"
    p.write_text(
        '[robot]\nprotocol = "ssc32"\nbaud = 9600\nchecksum = false\n'
        "[safety]\nrest_after_s = 0\nrest_speed = 1000\n"
        '[[servo]]\nid = 0\nangle = "a"\npulse_range_us = [500, 2500]\n'
        '[[servo]]\nid = 31\nangle = "b"\ninvert = true\n'
    )
    robot = load_robot(p)
    assert [s.id for s in robot.servos] == [0, 31] and robot.baud == 9600 and robot.rest_after_s == 0.0


def test_a_directory_or_an_unreadable_file_is_a_clear_error(tmp_path: Path) -> None:
    binary = tmp_path / "robot.toml"
    binary.write_bytes(b"\xff\xfe[robot]\n")
    cases = [(tmp_path, "is a directory"), (binary, "not a text file")]
    if Path("/proc/self/mem").exists():  # a file that exists and cannot be read, even by root
        cases.append((Path("/proc/self/mem"), "cannot read the robot file"))
    for path, needle in cases:
        with pytest.raises(RobotFileError) as e:
            load_robot(path)
        assert str(path) in str(e.value) and needle in str(e.value)


def test_joint_channels_drive_servos_through_the_joint_drive():
    robot = parse_robot(
        {
            "servo": [
                {"id": 1, "angle": "a", "joint": "right.j1", "joint_zero": 180.0, "joint_scale": -1, "trim": 2},
                {"id": 2, "angle": "b", "joint": "right.j2", "limits": [10.0, 170.0], "invert": True},
            ]
        }
    )
    by_joint = ServoMap(robot, ("right.j2", "right.j1"))
    assert by_joint.by_joint
    out, clamped = by_joint.apply(np.array([[100.0, 30.0], [-30.0, 0.0]]))
    # servo 1: 180 - j1 + trim; servo 2, inverted: 90 - j2; both clamped to their limits
    np.testing.assert_allclose(out, [[152.0, 10.0], [180.0, 120.0]])
    np.testing.assert_array_equal(clamped, [[False, True], [True, False]])
    by_angle = ServoMap(robot, ("a", "b"))  # the paper's path is unchanged
    assert not by_angle.by_joint
    np.testing.assert_allclose(by_angle.unclamped(np.array([30.0, 30.0])), [32.0, 150.0])


def test_joint_drive_defaults_come_from_the_defaults_table():
    robot = parse_robot({
        "defaults": {"joint_zero": 180.0, "joint_scale": -1.0},
        "servo": [{"id": 1, "angle": "a", "joint": "right.j1"}, {"id": 2, "angle": "b", "joint_scale": 2.0,
                                                                  "joint": "right.j2"}],
    })  # fmt: skip
    assert [(s.joint_zero, s.joint_scale) for s in robot.servos] == [(180.0, -1.0), (180.0, 2.0)]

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

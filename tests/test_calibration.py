"""Guided calibration: keys move only the servo being calibrated; the marks become a robot file that loads."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from telearm.calibration import MARGIN_DEG, Calibration, write_calibrated
from telearm.kinematics import load_robot_model
from telearm.links.emulator import emulated_controller
from telearm.protocols import make_protocol
from telearm.protocols.telearm_ascii import LineParser
from telearm.servo import ServoMap, load_robot

ROOT = Path(__file__).resolve().parents[1]
TELEBOT = ROOT / "robots" / "telebot.toml"


def _session(sent: list[bytes]) -> Calibration:
    robot = load_robot(TELEBOT)
    return Calibration(robot, make_protocol(robot.protocol), sent.append)


def _moves(line: bytes) -> list[tuple[int, float]]:
    parsed = LineParser(frozenset(range(100))).feed(line)
    return [(m.servo_id, m.tenths / 10) for p in parsed for m in p.moves]


def test_keys_jog_only_the_current_servo_slowly() -> None:
    sent: list[bytes] = []
    cal = _session(sent)
    assert _moves(sent[0]) == [(1, 90.0)]  # the first servo goes to its rest pose, alone
    for k in "+++1-":  # 3 x 2 deg up, then step 0.5, half a degree down
        cal.key(k)
    assert _moves(sent[-1]) == [(1, 95.5)] and b",30>" in sent[-1]  # 30 deg/s, the jog speed
    assert "servo 1 (1/8)" in cal.status() and "at 95.5 deg" in cal.status()
    cal.key("n")
    assert _moves(sent[-1]) == [(2, 180.0)]
    for _ in range(5):
        cal.key("+")  # 180 is the top of a hobby servo's range: it stays there
    assert _moves(sent[-1]) == [(2, 180.0)]


def test_marks_become_trim_rest_limits_and_invert(tmp_path: Path) -> None:
    sent: list[bytes] = []
    cal = _session(sent)
    # Servo 1: zero pose at 93 deg, stops at 10 and 170.
    for k in "3-" * 8 + "[":  # 90 - 80 = 10
        cal.key(k)
    for k in "3" + "+" * 16 + "]":  # 10 + 160 = 170
        cal.key(k)
    for k in "3" + "-" * 8 + "2" + "-" * 3 + "1" + "++" + "z":  # 170 - 80 - 6 + 1 = 85
        cal.key(k)
    cal.key("n")
    cal.key("i")  # servo 2 turns the wrong way: inverted, zero where it was (rest 180)
    assert cal.key("q") == "saving" and cal.saved
    values = cal.values()
    assert values[1] == {"limits": [10 + MARGIN_DEG, 170 - MARGIN_DEG], "trim": -5.0, "rest": 85.0}
    # Servo 2 drives the shoulder roll as 180 - roll (docs/kinematics.md): at rest the roll is 0, so once
    # inverted (180 + roll) it still needs no trim to sit at 180.
    assert values[2] == {"trim": 0.0, "rest": 180.0, "invert": True}
    assert all(values[i] == {} for i in range(3, 9))
    out = tmp_path / "telebot.calibrated.toml"
    robot = write_calibrated(TELEBOT, values, out)
    assert robot.servos[0].limits == (12.0, 168.0) and robot.servos[0].trim == -5.0
    text = out.read_text()
    assert "# The paper's robot" in text  # the file's comments are kept
    # What the calibration promises: the robot's rest pose, through the joint drive the default retargeter
    # uses, now puts each servo on its marked zero.
    before = load_robot(TELEBOT)
    q_rest = load_robot_model(before).servo_to_joints(np.array([x.rest for x in before.servos]))
    after = load_robot_model(robot)
    servo = after.joints_to_servo(q_rest)
    assert servo[0] == pytest.approx(85.0) and servo[1] == pytest.approx(180.0)
    assert servo[2:] == pytest.approx([x.rest for x in before.servos[2:]])
    # A robot of servos alone (no joints) is calibrated through the paper's map instead.
    plain = ServoMap(robot, robot.channels)
    assert plain.apply(np.array([90.0, 180.0, 90.0, 90.0, 90.0, 180.0, 90.0, 90.0]))[0][0] == pytest.approx(85.0)


def test_bad_marks_are_refused_and_nothing_is_saved() -> None:
    cal = _session([])
    cal.key("]")  # upper stop at 90 ...
    for k in "3+[":  # ... lower stop at 100: upside down
        cal.key(k)
    assert "the lower stop must be below the upper stop" in cal.key("n")
    assert "lower stop" in cal.key("q") and not cal.saved and cal.index == 0


def test_a_copy_that_would_not_load_is_not_left_behind(tmp_path: Path) -> None:
    out = tmp_path / "bad.toml"
    with pytest.raises(ValueError, match=r"'rest' 200\.0 is outside its limits"):
        write_calibrated(TELEBOT, {1: {"rest": 200.0}}, out)
    assert not out.exists()


def test_the_command_drives_a_controller_from_piped_keys(tmp_path: Path) -> None:
    """``telearm calibrate`` as a user runs it, keys on standard input, against a real pty."""
    out = tmp_path / "cal.toml"
    with emulated_controller() as (port, ctl):
        proc = subprocess.run(
            [sys.executable, "-m", "telearm.cli", "calibrate", "--robot", str(TELEBOT), "--port", port, "--out",
             str(out)],
            input="3++z n q", capture_output=True, text=True, timeout=60, cwd=ROOT,
        )  # fmt: skip
        time.sleep(0.2)
        channels = ctl.snapshot()
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout and load_robot(out).servos[0].rest == 110.0
    assert channels[1].target == 110.0 and channels[2].target == 180.0  # servo 1 jogged, then servo 2 to rest
    assert [channels[i].attached for i in range(1, 9)] == [True, True] + [False] * 6  # nothing else moved


def test_a_servo_without_a_joint_is_trimmed_through_the_papers_map() -> None:
    from telearm.servo import parse_robot

    robot = parse_robot({"servo": [{"id": 2, "angle": "right.beta", "rest": 180.0}]})
    cal = Calibration(robot, make_protocol(robot.protocol), [].append)
    cal.key("i")
    # The rest pose (Beta 180) maps onto 180; inverted it maps onto 0, so a trim of 180 keeps it at 180.
    assert cal.values()[2] == {"trim": 180.0, "rest": 180.0, "invert": True}

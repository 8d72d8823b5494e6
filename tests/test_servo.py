"""Robot files and the paper's map(): ranges, inversion, trim, limits, and errors that name the place."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.servo import RobotFileError, ServoMap, ServoSpec, load_robot, parse_robot, processing_map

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
def _servo(**keys: object) -> dict[str, object]:
    return {"id": 1, "angle": "a"} | keys


def test_every_servo_key_and_default_reaches_the_spec() -> None:
    robot = parse_robot(
        {
            "robot": {"name": "arm", "baud": 57600, "checksum": True, "protocol": "telearm-ascii"},
            "safety": {"rest_after_s": 0.25, "rest_speed": 12.5},
            "defaults": {"input_range": [10, 170], "servo_range": [20, 160], "limits": [5, 175], "invert": True,
                         "trim": -2.5, "speed": 45, "rest": 80, "pulse_range_us": [600, 2400]},
            "servo": [
                _servo(),
                _servo(id=2, name="elbow", input_range=[0, 90], servo_range=[0, 90], limits=[1, 179], invert=False,
                       trim=1.5, speed=0, rest=100, pulse_range_us=[1000, 2000]),
            ],
        },
        file="robots/arm.toml",
    )
    first, second = robot.servos
    assert (robot.name, robot.baud, robot.checksum, robot.protocol) == ("arm", 57600, True, "telearm-ascii")
    assert (robot.rest_after_s, robot.rest_speed, robot.source) == (0.25, 12.5, "robots/arm.toml")
    assert first == ServoSpec(1, "servo 1", "a", (10.0, 170.0), (20.0, 160.0), (5.0, 175.0), True, -2.5, 45.0,
                              80.0, (600.0, 2400.0))  # fmt: skip
    assert second == ServoSpec(2, "elbow", "a", (0.0, 90.0), (0.0, 90.0), (1.0, 179.0), False, 1.5, 0.0, 100.0,
                               (1000.0, 2000.0))  # fmt: skip


def test_what_a_bare_robot_file_means() -> None:
    robot = parse_robot({"servo": [_servo()]}, file="robots/tiny.toml")
    assert robot.name == "tiny" and robot.protocol == "telearm-ascii" and robot.baud == 115200
    assert not robot.checksum and (robot.rest_after_s, robot.rest_speed) == (1.0, 30.0)
    assert robot.servos[0] == ServoSpec(1, "servo 1", "a")
    assert ServoSpec(1, "s", "a") == ServoSpec(
        1, "s", "a", (0.0, 180.0), (0.0, 180.0), (0.0, 180.0), False, 0.0, 120.0, 90.0, (500.0, 2500.0)
    )


def test_pulse_width_is_linear_over_the_servos_own_range() -> None:
    spec = ServoSpec(1, "s", "a", pulse_range_us=(1000.0, 2000.0))
    assert [spec.pulse_us(a) for a in (0.0, 45.0, 90.0, 180.0)] == [1000.0, 1250.0, 1500.0, 2000.0]
    robot = parse_robot({"servo": [_servo(pulse_range_us=[1000, 2000]), _servo(id=2)]})
    m = ServoMap(robot, ("a",))
    np.testing.assert_allclose(m.pulses(np.array([45.0, 45.0])), [1250.0, 1000.0])
    (c1, c2) = m.commands(np.array([45.0, 45.0]), np.array([90.0, 36.0]))
    assert (c1.servo_id, c1.angle, c1.pulse_us, c1.speed, c1.speed_us_per_s) == (1, 45.0, 1250.0, 90.0, 500.0)
    assert (c2.servo_id, c2.pulse_us, c2.speed, c2.speed_us_per_s) == (2, 1000.0, 36.0, 400.0)
    c1, c2 = m.commands(np.array([0.0, 180.0]))  # the servos' own speeds by default
    assert (c1.speed, c2.speed, c2.pulse_us) == (120.0, 120.0, 2500.0)


def test_servo_map_follows_channel_names_not_positions() -> None:
    robot = parse_robot({"servo": [_servo(angle="b"), _servo(id=7, angle="a", rest=10)]})
    m = ServoMap(robot, ("a", "b"))
    assert m.columns.tolist() == [1, 0] and m.ids.tolist() == [1, 7] and m.rest.tolist() == [90.0, 10.0]
    deg, _ = m.apply(np.array([30.0, 60.0]))
    assert deg.tolist() == [60.0, 30.0]
    with pytest.raises(ValueError, match=r"robot r needs angle channels \['c'\], not among \('a', 'b'\)"):
        ServoMap(parse_robot({"servo": [_servo(angle="c")]}, file="r.toml"), ("a", "b"))


@pytest.mark.parametrize(
    "servo",
    [_servo(id=0), _servo(id=99), _servo(speed=0), _servo(speed=1000), _servo(limits=[0, 180], rest=0),
     _servo(limits=[10, 20], rest=20), _servo(limits=[0, 0.5], rest=0.25), _servo(input_range=[180, 0])],
)  # fmt: skip
def test_edge_values_are_accepted(servo: dict[str, object]) -> None:
    assert len(parse_robot({"servo": [servo]}).servos) == 1


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"servo": []}, "expected one or more [[servo]] tables"),
        ({"servo": {"id": 1}}, "expected one or more [[servo]] tables"),
        ({"servo": [_servo(id=100)]},
         "servo #1: 'id' must be an integer 0..99 (the channels telearm-ascii can carry), got 100"),
        ({"servo": [_servo(id=-1)]}, "servo #1: 'id' must be an integer 0..99"),
        ({"servo": [_servo(id="1")]}, "servo #1: 'id' must be an integer 0..99"),
        ({"servo": [_servo(), _servo(id=2, angle=3)]}, "servo #2: 'angle' must name an angle channel"),
        ({"servo": [_servo(speed=1000.5)]}, "servo #1: 'speed' must be 0..1000 deg/s (telearm-ascii), got 1000.5"),
        ({"servo": [_servo(speed=-1)]}, "servo #1: 'speed' must be 0..1000 deg/s"),
        ({"servo": [_servo(trim=True)]}, "servo #1: 'trim' must be a number, got True"),
        ({"servo": [_servo(rest=float("nan"))]}, "servo #1: 'rest' must be a number, got nan"),
        ({"servo": [_servo(limits=[10, 10], rest=10)]}, "servo #1: 'limits' must satisfy 0 <= low < high <= 180"),
        ({"servo": [_servo(limits=[-1, 90], rest=10)]}, "'limits' must satisfy 0 <= low < high <= 180"),
        ({"servo": [_servo(limits=[10, 20], rest=20.5)]}, "'rest' 20.5 is outside its limits (10.0, 20.0)"),
        ({"servo": [_servo(limits=[10, 20], rest=9.5)]}, "'rest' 9.5 is outside its limits (10.0, 20.0)"),
        ({"servo": [_servo(input_range=[5, 5])]}, "servo #1: 'input_range' must not be empty"),
        ({"servo": [_servo(servo_range=[0, 90, 180])]},
         "servo #1: 'servo_range' must be a pair of numbers [low, high], got [0, 90, 180]"),
        ({"servo": [_servo(pulse_range_us=[500, float("inf")])]}, "servo #1: 'pulse_range_us' must be a pair"),
        ({"servo": [_servo(limits="0..180")]},
         "servo #1: 'limits' must be a pair of numbers [low, high], got '0..180'"),
        ({"servo": [_servo(input_range=[0, "90"])]}, "servo #1: 'input_range' must be a pair of numbers"),
        ({"robot": {"protocol": "dynamixel"}, "servo": [_servo()]},
         "[robot]: 'protocol' must be one of telearm-ascii, "),
        ({"safety": {"rest_after_s": "1s"}, "servo": [_servo()]}, "[safety]: 'rest_after_s' must be a number"),
        ({"safety": {"rest_speed": None}, "servo": [_servo()]}, "[safety]: 'rest_speed' must be a number"),
        ({"defaults": {"speed": "fast"}, "servo": [_servo()]}, "servo #1: 'speed' must be a number, got 'fast'"),
    ],
)  # fmt: skip
def test_robot_file_errors_say_where_and_what(data: dict[str, object], message: str) -> None:
    with pytest.raises(RobotFileError) as e:
        parse_robot(data, file="robots/x.toml")
    assert str(e.value).startswith("robots/x.toml: ") and message in str(e.value)


def test_missing_robot_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(RobotFileError, match=r"^/.*/nothing\.toml: no such robot file$"):
        load_robot(tmp_path / "nothing.toml")


def test_robot_file_is_read_as_utf8(tmp_path: Path) -> None:
    p = tmp_path / "r.toml"
    p.write_bytes('[robot]\nname = "bras été"\n[[servo]]\nid = 1\nangle = "a"\n'.encode())
    assert load_robot(p).name == "bras été"


def test_a_robot_without_a_file_is_named_as_such_in_errors() -> None:
    with pytest.raises(RobotFileError, match=r"^<robot>: expected one or more \[\[servo\]\] tables$"):
        parse_robot({})


# -- the rules one by one (mutation testing, issue 17) ---------------------------------------------------------


def test_an_input_range_away_from_zero_maps_linearly_frame_and_batch() -> None:
    """map() of [20, 40] onto [30, 150], by hand: 20 -> 30, 25 -> 60, 40 -> 150 (and reversed when inverted)."""
    robot = parse_robot({"servo": [
        {"id": 1, "angle": "a", "input_range": [20, 40], "servo_range": [30, 150]},
        {"id": 2, "angle": "a", "input_range": [20, 40], "servo_range": [30, 150], "invert": True},
    ]})  # fmt: skip
    m = ServoMap(robot, ("a",))
    assert m.robot is robot
    deg, _ = m.apply(np.array([[20.0], [25.0], [40.0]]))
    np.testing.assert_allclose(deg, [[30.0, 150.0], [60.0, 120.0], [150.0, 30.0]])
    for a, want in ((20.0, [30.0, 150.0]), (25.0, [60.0, 120.0]), (40.0, [150.0, 30.0])):
        out, clamped = m.apply_frame([a])
        np.testing.assert_allclose(out, want)
        assert clamped == [False, False]


def test_a_value_exactly_on_a_limit_is_not_clamped() -> None:
    robot = parse_robot({"servo": [{"id": 1, "angle": "a", "limits": [10, 170]}]})
    m = ServoMap(robot, ("a",))
    for a, flag in ((10.0, False), (170.0, False), (9.5, True), (170.5, True)):
        out, clamped = m.apply_frame([a])
        assert clamped == [flag] and out == [min(max(a, 10.0), 170.0)], a
        _, c = m.apply(np.array([a]))
        assert c.tolist() == [flag], a


def test_commands_skip_only_the_servos_without_a_finite_target() -> None:
    robot = parse_robot({"servo": [_servo(id=i, angle=f"a{i}") for i in (1, 2, 3)]})
    m = ServoMap(robot, ("a1", "a2", "a3"))
    sent = m.commands_frame([90.0, float("nan"), 45.0], [10.0, 20.0, 30.0], only_finite=True)
    assert [(c.servo_id, c.angle) for c in sent] == [(1, 90.0), (3, 45.0)]
    every = m.commands_frame([90.0, float("nan"), 45.0], [10.0, 20.0, 30.0])  # the default: one per servo
    assert [c.servo_id for c in every] == [1, 2, 3]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"servo": [_servo(joint_zero=90)]},
         "servo #1: ['joint_zero'] need 'joint' (the arm joint this servo drives)"),
        ({"servo": [_servo(joint_scale=2)]},
         "servo #1: ['joint_scale'] need 'joint' (the arm joint this servo drives)"),
        ({"servo": [_servo(joint="elbow")]},
         "servo #1: 'joint' must name an arm joint (\"right.elbow\"), got 'elbow'"),
        ({"servo": [_servo(joint="right.elbow", joint_scale=0)]}, "servo #1: 'joint_scale' must not be 0"),
        ({"servo": [_servo(joint="right.elbow", joint_scale="x")]}, "servo #1: 'joint_scale' must be a number"),
        ({"servo": [_servo(joint="right.elbow", joint_zero="x")]}, "servo #1: 'joint_zero' must be a number"),
        ({"servo": [_servo()], "extra": 1}, "top level: unknown keys ['extra']"),
        ({"robot": {"nmae": "x"}, "servo": [_servo()]}, "[robot]: unknown keys ['nmae' (did you mean 'name'?)]; "
                                                        "allowed: baud, checksum, model, name, protocol"),
        ({"defaults": {"colour": 1}, "servo": [_servo()]}, "[defaults]: unknown keys ['colour']"),
        ({"robot": {"checksum": 1}, "servo": [_servo()]}, "[robot]: 'checksum' must be true or false"),
        ({"safety": {"rest_speed": 0}, "servo": [_servo()]}, "[safety]: 'rest_speed' must be above 0"),
        ({"servo": [_servo(pulse_range_us=[1500, 1500])]}, "servo #1: 'pulse_range_us' must satisfy"),
    ],
)  # fmt: skip
def test_robot_file_errors_name_the_key_exactly(data: dict[str, object], message: str) -> None:
    with pytest.raises(RobotFileError) as e:
        parse_robot(data, file="robots/x.toml")
    assert str(e.value).startswith("robots/x.toml: ") and message in str(e.value)


def test_small_values_that_are_allowed_load() -> None:
    robot = parse_robot({"robot": {"baud": 1}, "safety": {"rest_speed": 0.5}, "servo": [_servo()],
                         "urdf": {"file": "x.urdf"}})  # fmt: skip
    assert robot.baud == 1 and robot.rest_speed == 0.5 and robot.extra == {"urdf": {"file": "x.urdf"}}

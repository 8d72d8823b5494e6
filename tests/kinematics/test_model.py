import tomllib
from pathlib import Path

import numpy as np
import pytest

from telearm.kinematics import load_robot_model, model_from_robot
from telearm.servo import RobotFileError, ServoMap, parse_robot
from telearm.vectorize.paper import PAPER_AXIS, angle_between

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
TELEBOT = tomllib.loads((ROBOTS / "telebot.toml").read_text())


def test_telebot_has_the_papers_arms(telebot):
    joints = ("shoulder_pitch", "shoulder_roll", "arm_rotation", "elbow")
    assert telebot.joint_channels == tuple(f"{side}.{j}" for side in ("right", "left") for j in joints)
    assert [s.joint for s in telebot.robot.servos] == list(telebot.joint_channels)


def test_servo_to_joints_inverts_the_joint_drive(telebot):
    m = ServoMap(telebot.robot, telebot.joint_channels)
    assert m.by_joint
    rng = np.random.default_rng(10)
    q = {side: rng.uniform(arm.lower, arm.upper, size=(50, 4)) for side, arm in telebot.arms.items()}
    deg = np.degrees(np.concatenate([q["right"], q["left"]], axis=-1))
    servo, clamped = m.apply(deg)
    assert not clamped.any()
    back = telebot.servo_to_joints(servo)
    for side in q:
        np.testing.assert_allclose(back[side], q[side], atol=1e-12)
    np.testing.assert_allclose(telebot.joints_to_servo(q), servo, atol=1e-9)


def _paper(seg):
    """The paper's four angles of FK segments (Alpha, Beta from the upper arm; Gamma, Delta from the forearm)."""
    u, f = seg.upper, seg.fore
    return np.stack([
        angle_between(u[..., [1, 2]], PAPER_AXIS), angle_between(u[..., [0, 1]], PAPER_AXIS),
        angle_between(f[..., [0, 2]], PAPER_AXIS), angle_between(f[..., [1, 2]], PAPER_AXIS),
    ], axis=-1)  # fmt: skip


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize(
    ("servo", "joint", "lo", "hi", "others"),
    [
        (0, 0, -85.0, 85.0, [0.0, 0.0, 30.0, 0.0]),  # Servo-1: Alpha with roll 0
        (0, 0, -85.0, 85.0, [0.0, 40.0, 30.0, 0.0]),  # ... and with any roll: Alpha ignores sideways motion
        (1, 1, 5.0, 175.0, [0.0, 0.0, 30.0, 0.0]),  # Servo-2: Beta with pitch 0
        (2, 2, 0.0, 85.0, [0.0, 0.0, 0.0, 60.0]),  # Servo-3: Gamma, arm down, elbow bent forward
        (3, 3, 5.0, 85.0, [0.0, 0.0, 0.0, 0.0]),  # Servo-4: Delta, arm down, rotation 0
    ],
)
def test_paper_angles_and_joints_send_the_same_servo_value(telebot, side, servo, joint, lo, hi, others):
    """Where the paper's unsigned angle describes the pose unambiguously, map() of it and the joint drive of
    the pose agree: the sign and zero derivation of robots/telebot.toml."""
    arm = telebot.arms[side]
    deg = np.linspace(lo, hi, 35)
    q = np.tile(np.radians(others), (deg.size, 1))
    q[:, joint] = np.radians(deg)
    k = 4 * ("right", "left").index(side) + servo
    by_paper, _ = ServoMap(telebot.robot, ("right.alpha", "right.beta", "right.gamma", "right.delta",
                                           "left.alpha", "left.beta", "left.gamma", "left.delta")).apply(
        np.tile(_paper(arm.fk(q)), 2))  # fmt: skip
    qs = {s: (q if s == side else np.zeros_like(q)) for s in ("right", "left")}
    by_joint = telebot.joints_to_servo(qs)
    np.testing.assert_allclose(by_paper[:, k], by_joint[:, k], atol=1e-9)


def test_joint_limits_are_narrowed_to_what_the_servo_may_do():
    data = tomllib.loads((ROBOTS / "telebot.toml").read_text())
    data["servo"][3]["limits"] = [60.0, 150.0]  # Servo-4: elbow -30..60 degrees
    m = model_from_robot(parse_robot(data, "x.toml"))
    np.testing.assert_allclose(np.degrees(m.arms["right"].lower[3]), -30.0)
    np.testing.assert_allclose(np.degrees(m.arms["right"].upper[3]), 60.0)
    np.testing.assert_allclose(np.degrees(m.arms["left"].upper[3]), 90.0)
    data["servo"][1]["limits"] = [100.0, 180.0]  # Servo-2, scale -1: roll 0..80
    m = model_from_robot(parse_robot(data, "x.toml"))
    np.testing.assert_allclose(np.degrees(m.arms["right"].upper[1]), 80.0)


def A(d):
    return d["arm"]["right"]


def J(d):
    return A(d)["joints"]


def _broken(change):
    data = tomllib.loads((ROBOTS / "telebot.toml").read_text())
    change(data)
    return data


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: A(d).pop("forearm"), r"\[arm.right\]: missing 'forearm'"),
        (lambda d: A(d).update(reach=1), r"\[arm.right\]: unknown keys \['reach'\]"),
        (lambda d: A(d).update(upper_arm=[0, 0]), r"\[arm.right\]: 'upper_arm' must be three numbers"),
        (lambda d: J(d)[1].update(axis=[0, 0, 0]), r"joint 'shoulder_roll': 'axis' must not"),
        (lambda d: J(d)[3].update(limits=[90, -90]), r"joint 'elbow': 'limits' must be"),
        (lambda d: J(d)[3].pop("limits"), r"joint 'elbow': missing 'limits'"),
        (lambda d: J(d)[0].update(at="hip"), r"joint 'shoulder_pitch': 'at' must be"),
        (lambda d: J(d)[0].update(at="elbow"), r"\[arm.right\]: 'joints' must list the upper"),
        (lambda d: J(d)[2].update(name="elbow"), r"duplicate joint name 'elbow'"),
        (lambda d: d["arm"].update(middle=A(d)), r"\[arm.middle\]: the arm must be one of right, left"),
        (lambda d: d["servo"][0].update(joint="right.wrist"), r"servo id 1: 'joint' 'right.wrist' is not"),
        (lambda d: d["servo"][1].update(joint="right.shoulder_pitch"), r"servo id 2: joint 'right.shoulder_pitch"),
        (lambda d: d["servo"][3].update(joint_zero=300.0), r"servo id 4: its limits .* joint 'right.elbow'"),
        (lambda d: d.pop("arm"), r"no \[arm.right\] / \[arm.left\] sections"),
    ],
)
def test_bad_chain_sections_name_the_file_section_and_key(change, message):
    with pytest.raises(RobotFileError, match=message) as e:
        model_from_robot(parse_robot(_broken(change), "robots/broken.toml"))
    assert str(e.value).startswith("robots/broken.toml: ")


@pytest.mark.parametrize(
    ("servo", "message"),
    [
        ({"joint": 3}, r"servo #1: 'joint' must name an arm joint"),
        ({"joint": "elbow"}, r"servo #1: 'joint' must name an arm joint"),
        ({"joint": "right.elbow", "joint_scale": 0}, r"servo #1: 'joint_scale' must not be 0"),
        ({"joint": "right.elbow", "joint_zero": "a"}, r"servo #1: 'joint_zero' must be a number"),
        ({"joint_zero": 90.0}, r"servo #1: \['joint_zero'\] need 'joint'"),
    ],
)
def test_bad_servo_joint_keys(servo, message):
    with pytest.raises(RobotFileError, match=message):
        parse_robot({"servo": [{"id": 1, "angle": "right.delta", **servo}]}, "r.toml")


def test_load_robot_model_reads_a_path_or_a_robot(telebot):
    again = load_robot_model(str(ROBOTS / "telebot.toml"))
    assert again.joint_channels == telebot.joint_channels
    assert load_robot_model(telebot.robot).name == "Telebot"


def test_a_joint_at_a_point_names_its_segment():
    data = tomllib.loads((ROBOTS / "telebot.toml").read_text())
    data["arm"]["right"]["joints"][3].update(at=[0.2, -0.3, 0.0], segment="fore")  # the elbow point, written out
    same = model_from_robot(parse_robot(data, "x.toml")).arms["right"]
    ref = model_from_robot(parse_robot(TELEBOT, "x.toml")).arms["right"]
    q = np.random.default_rng(13).uniform(-1, 1, size=(20, 4))
    np.testing.assert_allclose(same.fk(q).wrist, ref.fk(q).wrist, atol=1e-12)
    data["arm"]["right"]["joints"][3].pop("segment")
    with pytest.raises(RobotFileError, match=r"joint 'elbow': a joint 'at' a point needs segment"):
        model_from_robot(parse_robot(data, "x.toml"))


def test_an_inverted_servo_turns_its_joint_the_other_way():
    data = tomllib.loads((ROBOTS / "telebot.toml").read_text())
    data["servo"][3]["invert"] = True  # Servo-4, mounted the other way round: servo = 90 - elbow
    m = model_from_robot(parse_robot(data, "x.toml"))
    q = {"right": np.radians([[0.0, 0.0, 0.0, 30.0]]), "left": np.zeros((1, 4))}
    servo = m.joints_to_servo(q)
    np.testing.assert_allclose(servo[0, 3], 60.0)
    mapped, _ = ServoMap(m.robot, m.joint_channels).apply(np.degrees(np.concatenate([q["right"], q["left"]], -1)))
    np.testing.assert_allclose(mapped, servo)
    np.testing.assert_allclose(m.servo_to_joints(servo)["right"], q["right"], atol=1e-12)

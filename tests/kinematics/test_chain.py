import numpy as np
import pytest

from telearm.kinematics import ArmChain

DOWN = np.array([0.0, -1.0, 0.0])
FORWARD = np.array([0.0, 0.0, -1.0])  # z = x cross y points backward: forward is -z
OUT_RIGHT = np.array([1.0, 0.0, 0.0])


def test_zero_pose_hangs_both_segments_straight_down(telebot):
    for arm in telebot.arms.values():
        seg = arm.fk(np.zeros(4))
        np.testing.assert_allclose(seg.upper, DOWN, atol=1e-12)
        np.testing.assert_allclose(seg.fore, DOWN, atol=1e-12)
        np.testing.assert_allclose(seg.elbow - seg.shoulder, 0.30 * DOWN, atol=1e-12)
        np.testing.assert_allclose(seg.wrist - seg.elbow, 0.28 * DOWN, atol=1e-12)


@pytest.mark.parametrize(
    ("q_deg", "upper", "fore"),
    [
        ([90, 0, 0, 0], FORWARD, FORWARD),  # shoulder pitch + is forward
        ([-90, 0, 0, 0], -FORWARD, -FORWARD),
        ([0, 90, 0, 0], OUT_RIGHT, OUT_RIGHT),  # shoulder roll + is outward
        ([0, 180, 0, 0], -DOWN, -DOWN),  # ... up to overhead
        ([0, 0, 0, 90], DOWN, FORWARD),  # elbow + bends forward
        ([0, 0, 90, 90], DOWN, OUT_RIGHT),  # arm rotation + turns the bent forearm outward
        ([90, 90, 0, 0], OUT_RIGHT, OUT_RIGHT),  # roll after pitch: the arm sweeps the horizontal plane
    ],
)
def test_right_arm_signs(telebot, q_deg, upper, fore):
    seg = telebot.arms["right"].fk(np.radians(q_deg))
    np.testing.assert_allclose(seg.upper, upper, atol=1e-12)
    np.testing.assert_allclose(seg.fore, fore, atol=1e-12)


def test_left_arm_mirrors_the_right(telebot):
    rng = np.random.default_rng(2)
    q = rng.uniform(-3, 3, size=(100, 4))
    right, left = telebot.arms["right"].fk(q), telebot.arms["left"].fk(q)
    mirror = np.array([-1.0, 1.0, 1.0])
    for name in ("upper", "fore", "elbow", "wrist", "shoulder"):
        np.testing.assert_allclose(getattr(left, name), getattr(right, name) * mirror, atol=1e-12)


def test_fk_is_vectorised_over_leading_axes(telebot):
    arm = telebot.arms["right"]
    q = np.random.default_rng(3).uniform(-2, 2, size=(3, 5, 4))
    seg = arm.fk(q)
    assert seg.upper.shape == seg.fore.shape == seg.elbow.shape == seg.wrist.shape == (3, 5, 3)
    one = arm.fk(q[1, 2])
    np.testing.assert_allclose(seg.fore[1, 2], one.fore, atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(seg.upper, axis=-1), 1.0, atol=1e-12)
    assert arm.joint_positions(q).shape == (3, 5, 4, 3)


def test_joint_positions_follow_the_chain(telebot):
    arm = telebot.arms["right"]
    q = np.radians([30.0, 40.0, 50.0, 60.0])
    pos = arm.joint_positions(q)
    seg = arm.fk(q)
    np.testing.assert_allclose(pos[:3], np.broadcast_to(seg.shoulder, (3, 3)), atol=1e-12)
    np.testing.assert_allclose(pos[3], seg.elbow, atol=1e-12)


def test_jacobian_matches_finite_differences(telebot):
    arm = telebot.arms["left"]
    q = np.radians([20.0, 35.0, 70.0, 40.0])
    _, jac = arm.jacobian(q)
    h = 1e-6
    for j in range(4):
        dq = np.zeros(4)
        dq[j] = h
        a, b = arm.fk(q + dq), arm.fk(q - dq)
        num = np.concatenate([a.upper - b.upper, a.fore - b.fore]) / (2 * h)
        np.testing.assert_allclose(jac[:, j], num, atol=1e-7)


def test_a_pose_of_the_wrong_length_is_refused(telebot):
    with pytest.raises(ValueError, match="4 joint angles"):
        telebot.arms["right"].fk(np.zeros(3))


def test_chain_checks_its_shapes():
    with pytest.raises(ValueError, match="axes"):
        ArmChain("right", ("right.a",), np.zeros((2, 3)), np.zeros((1, 3)), np.zeros(3), np.zeros(3),
                 np.zeros(3), 1, np.zeros(1), np.zeros(1))  # fmt: skip

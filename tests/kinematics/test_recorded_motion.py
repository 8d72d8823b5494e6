"""Both robots follow a real recorded take (the bundled KERAAL Kinect CTK sample) without a flip."""

from pathlib import Path

import numpy as np
import pytest

from telearm.kinematics import load_robot_model, solve_path

ROOT = Path(__file__).resolve().parents[2]


def _angles(a, b):
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


@pytest.fixture(scope="module")
def segments(take_segments):
    return take_segments[1]


@pytest.mark.parametrize("robot", ["telebot.toml", "poppy_humanoid/poppy.toml"])
def test_a_recorded_take_drives_both_arms_without_flips(segments, robot):
    if "poppy" in robot:
        pytest.importorskip("urchin", reason="the 'urdf' extra (urchin) is not installed")
    model = load_robot_model(ROOT / "robots" / robot)
    for side, arm in model.arms.items():
        upper, fore = (v / np.linalg.norm(v, axis=-1, keepdims=True) for v in segments[side])
        r = solve_path(arm, upper, fore)
        assert arm.within_limits(r.q).all()
        fk = arm.fk(r.q)
        # The reported error is the robot's: forward kinematics of the solution against the operator.
        miss = np.maximum(_angles(fk.upper, upper), _angles(fk.fore, fore))
        np.testing.assert_allclose(miss, np.degrees(r.error), atol=1e-6)
        assert r.reachable.mean() > 0.75
        for robot_seg, operator_seg in ((fk.upper, upper), (fk.fore, fore)):
            turn = _angles(robot_seg[1:], robot_seg[:-1])
            still = _angles(operator_seg[1:], operator_seg[:-1]) < 5.0
            assert not np.any((turn > 30.0) & still), "a flip: the robot's segment jumped, the operator's did not"

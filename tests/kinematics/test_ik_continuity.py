"""Continuity in joint space: where the limits cut a branch off, no servo swings the arm round in one frame."""

import math
from pathlib import Path

import numpy as np
import pytest

from telearm.kinematics import Continuity, load_robot_model, solve_path
from telearm.vectorize.kinematic import KinematicRetargeter

ROOT = Path(__file__).resolve().parents[2]
RULE = Continuity()


def _with_rule(rule: Continuity | None = RULE):
    model = load_robot_model(ROOT / "robots" / "telebot.toml")
    for arm in model.arms.values():
        arm.solver.continuity = rule
    return model


@pytest.fixture(scope="module")
def telebot():
    return _with_rule()


def test_the_rule_is_off_by_default():
    assert load_robot_model(ROOT / "robots" / "telebot.toml").arms["right"].solver.continuity is None


def _runs(frames: np.ndarray) -> list[int]:
    """Lengths of the runs of consecutive frame numbers."""
    if not len(frames):
        return []
    breaks = np.flatnonzero(np.diff(frames) > 1)
    return np.diff(np.concatenate([[-1], breaks, [len(frames) - 1]])).tolist()


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_take_that_flipped_moves_no_joint_more_than_the_step(telebot, take_segments, side):
    arm = telebot.arms[side]
    upper, fore = take_segments[1][side]
    nearest = solve_path(arm, upper, fore)
    held = solve_path(arm, upper, fore, continuous=True)
    # the nearest candidate swings the arm round in one frame here (frames 20/154 right, 3/4/30/155/... left)
    assert np.abs(np.diff(nearest.q, axis=0)).max() > math.radians(150.0)
    assert np.abs(np.diff(held.q, axis=0)).max() <= RULE.max_step + 1e-12
    assert arm.within_limits(held.q).all()
    # The pose error bound: the rule misses by more than hold_error only where the nearest candidate does too,
    # or on the frames of a switch between branches (a half turn at max_step a frame: a few frames at a time).
    worse = np.flatnonzero((held.error > RULE.hold_error) & (nearest.error <= RULE.hold_error))
    assert 0 < len(worse) <= 10
    assert max(_runs(worse)) <= math.ceil(math.pi / RULE.max_step)
    assert np.median(held.error) < 1e-6


def test_the_retargeter_commands_no_joint_step_over_the_bound(take_segments):
    seq = take_segments[0]
    va = KinematicRetargeter(_with_rule())
    values = va.sequence(seq).values
    steps = np.abs(np.diff(values, axis=0))
    assert np.nanmax(steps) <= math.degrees(RULE.max_step) + 1e-9
    va.reset()  # frame by frame, the same
    np.testing.assert_array_equal(np.array([va.frame(s).values for s in seq]), values)


def test_without_the_rule_the_retargeter_flips(take_segments):
    seq = take_segments[0]
    values = KinematicRetargeter(_with_rule(None)).sequence(seq).values
    assert np.nanmax(np.abs(np.diff(values, axis=0))) > 150.0


def _solve(arm, q_target_deg, prev):
    t = arm.fk(np.radians(q_target_deg))
    u, f = tuple(t.upper.tolist()), tuple(t.fore.tolist())
    one_shot = arm.solve(t.upper, t.fore, prev)
    q, reached, err = arm.solver.solve_one(u, f, prev.tolist(), 0.05, 0.05, continuous=True)
    return one_shot, np.array(q), reached, err


def test_a_branch_that_still_reaches_within_the_bound_is_kept(telebot):
    """Hysteresis: the previous branch missing by under hold_error wins over an exact one half a turn away."""
    arm = telebot.arms["right"]
    prev = np.radians([20.0, 5.0, 0.0, 30.0])
    one_shot, q, reached, err = _solve(arm, [25.0, 10.0, 160.0, -20.0], prev)
    assert one_shot.error < 1e-9 and abs(one_shot.q[2] - prev[2]) > math.radians(150.0)
    assert np.abs(q - prev).max() <= RULE.max_step and 0.0 < err <= RULE.hold_error
    assert not reached  # it is not the exact pose, and says so
    assert abs(q[2] - prev[2]) < math.radians(1.0)


def test_a_branch_much_better_is_moved_to_by_the_step(telebot):
    arm = telebot.arms["right"]
    prev = np.radians([20.0, 5.0, 0.0, 30.0])
    one_shot, q, _, err = _solve(arm, [21.0, 13.0, 147.0, -39.0], prev)
    assert one_shot.error < 1e-9
    assert err > RULE.hold_error  # the previous branch could not hold it: the arm sets off
    assert np.abs(q - prev).max() == pytest.approx(RULE.max_step)
    assert q[2] - prev[2] == pytest.approx(RULE.max_step)  # towards the rotation of the exact pose
    # the next frames get there, no joint moving more than the step
    path = [prev, q]
    for _ in range(6):
        path.append(_solve(arm, [21.0, 13.0, 147.0, -39.0], path[-1])[1])
    path = np.array(path)
    assert np.abs(np.diff(path, axis=0)).max() <= RULE.max_step + 1e-12
    t = arm.fk(np.radians([21.0, 13.0, 147.0, -39.0]))
    assert arm.solver.error(path[-1].tolist(), tuple(t.upper.tolist()), tuple(t.fore.tolist())) < 1e-6

import numpy as np
import pytest

from telearm.kinematics import solve_path
from telearm.kinematics.ik import subproblem2
from telearm.kinematics.rotation import rotate, unit


def angle(a, b):
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def _regular_poses(arm, n, seed, margin=0.15):
    """Random poses inside the limits, away from the two singular poses (straight elbow, gimbal lock)."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(arm.lower + margin, arm.upper - margin, size=(4 * n, 4))
    seg = arm.fk(q)
    straight = angle(seg.upper, seg.fore)
    lock = np.linalg.norm(np.cross(seg.upper, arm.axes[0]), axis=-1)  # sine of the angle to the first axis
    keep = (np.abs(np.sin(straight)) > 0.2) & (lock > 0.2)
    return q[keep][:n]


@pytest.mark.parametrize("side", ["right", "left"])
def test_round_trip_on_random_reachable_poses_is_exact(telebot, side):
    arm = telebot.arms[side]
    assert arm.solver.closed_form and arm.solver.exact
    q = _regular_poses(arm, 2000, seed=4)
    seg = arm.fk(q)
    r = arm.solve(seg.upper, seg.fore, q_prev=q + np.random.default_rng(5).normal(0, 0.05, q.shape))
    assert r.reachable.all()
    assert r.error.max() < 1e-9
    assert arm.within_limits(r.q).all()
    back = arm.fk(r.q)
    assert angle(back.upper, seg.upper).max() < 1e-9 and angle(back.fore, seg.fore).max() < 1e-9
    # Started next to the true pose, it finds that pose, not another branch with the same directions.
    np.testing.assert_allclose(r.q, q, atol=1e-7)


def test_any_reachable_pose_round_trips_within_the_singular_tolerance(telebot):
    arm = telebot.arms["right"]
    q = np.random.default_rng(6).uniform(arm.lower, arm.upper, size=(5000, 4))
    seg = arm.fk(q)
    r = arm.solve(seg.upper, seg.fore, singular_tol=0.05)
    assert r.reachable.all() and arm.within_limits(r.q).all()
    assert r.error.max() <= 0.05


def test_solve_broadcasts_over_leading_axes(telebot):
    arm = telebot.arms["right"]
    q = _regular_poses(arm, 12, seed=7).reshape(3, 4, 4)
    seg = arm.fk(q)
    r = arm.solve(seg.upper * 3.0, seg.fore * 0.5, q_prev=q)  # directions need not be unit
    assert r.q.shape == (3, 4, 4) and r.reachable.shape == (3, 4) and r.error.shape == (3, 4)
    np.testing.assert_allclose(r.q, q, atol=1e-7)


def _max_step(q):
    return np.abs(np.diff(q, axis=0)).max()


def test_straight_elbow_holds_the_arm_rotation(telebot):
    """The forearm swings through straight: the rotation keeps its value, the elbow passes through 0."""
    arm = telebot.arms["right"]
    s = np.linspace(-0.6, 0.6, 241)
    upper = np.broadcast_to([0.0, -1.0, 0.0], (s.size, 3))
    fore = unit(np.stack([0.6 * s, -np.ones_like(s), -0.8 * s], axis=-1))
    r = solve_path(arm, upper, fore, q0=np.radians([0.0, 0.0, 40.0, -20.0]))
    assert r.reachable.all()
    assert r.error.max() < 1e-9
    np.testing.assert_allclose(np.degrees(r.q[:, 2]), np.degrees(np.arctan2(0.6, 0.8)), atol=1e-6)
    assert _max_step(r.q) < 0.01  # the path moves the forearm by 0.3 degrees a frame


def test_forearm_passing_beside_straight_never_jumps_its_direction(telebot):
    arm = telebot.arms["right"]
    s = np.linspace(-0.5, 0.5, 401)
    upper = np.broadcast_to([0.0, -1.0, 0.0], (s.size, 3))
    fore = unit(np.stack([s, -np.ones_like(s), np.full_like(s, 0.03)], axis=-1))
    r = solve_path(arm, upper, fore, q0=np.radians([0.0, 0.0, 5.0, -26.0]))
    seg = arm.fk(r.q)
    assert r.reachable.all() and r.error.max() <= 0.05
    assert angle(seg.fore[1:], seg.fore[:-1]).max() < 0.05  # operator's step: 0.0025 rad


def test_gimbal_lock_keeps_the_shoulder_pitch(telebot):
    """The upper arm sweeps the horizontal plane through straight out to the side, where pitch is free."""
    arm = telebot.arms["right"]
    phi = np.radians(np.linspace(-60, 60, 241))
    upper = np.stack([np.cos(phi), np.zeros_like(phi), -np.sin(phi)], axis=-1)
    bent = rotate(np.array([0.0, 1.0, 0.0]), phi, np.array([0.0, 0.0, -1.0]))  # forearm ahead of the arm
    q0 = arm.solve(upper[0], bent[0]).q
    r = solve_path(arm, upper, bent, q0=q0)
    assert r.reachable.all() and r.error.max() <= 0.05
    np.testing.assert_allclose(r.q[:, 0], q0[0], atol=1e-9)
    assert _max_step(r.q) < 0.05  # the path's step is 0.009 rad


def test_no_fold_where_the_paper_folds(telebot):
    """Arm swinging from backward through down to forward, forearm bent ahead: Alpha's 0 and 180 are no edge."""
    arm = telebot.arms["right"]
    th = np.radians(np.linspace(-85, 85, 341))
    upper = np.stack([np.zeros_like(th), -np.cos(th), -np.sin(th)], axis=-1)
    fore = np.stack([np.zeros_like(th), -np.cos(th + 0.8), -np.sin(th + 0.8)], axis=-1)
    r = solve_path(arm, upper, fore, q0=np.radians([-85.0, 0.0, 0.0, 45.0]))
    assert r.reachable.all() and r.error.max() < 1e-9
    np.testing.assert_allclose(r.q[:, 0], th, atol=1e-9)
    assert np.all(np.diff(r.q[:, 0]) > 0)


def test_out_of_reach_gives_the_nearest_pose_inside_the_limits(telebot):
    """Telebot's roll is 0..180 (Servo-2 = Beta = 180 at the hanging arm): a right arm across the body is
    out of reach; the nearest reachable upper arm is straight down, 30 degrees off."""
    arm = telebot.arms["right"]
    a = np.radians(30.0)
    upper = np.array([-np.sin(a), -np.cos(a), 0.0])
    r = arm.solve(upper, upper)
    assert not r.reachable
    assert arm.within_limits(r.q)
    seg = arm.fk(r.q)
    np.testing.assert_allclose(angle(seg.upper, upper), a, atol=1e-3)
    np.testing.assert_allclose(r.error, a, atol=1e-3)


def test_unreachable_frames_can_be_counted(telebot):
    arm = telebot.arms["right"]
    rng = np.random.default_rng(8)
    upper = unit(rng.normal(size=(500, 3)))
    fore = unit(rng.normal(size=(500, 3)))
    r = arm.solve(upper, fore)
    assert arm.within_limits(r.q).all()
    out = ~r.reachable
    assert 0 < out.sum() < 500
    assert (r.error[out] > 0.05).all() and (r.error[~out] <= 0.05).all()
    # Every upper arm across the body (x < 0 for the right arm, beyond the tolerance) is out of reach.
    assert out[upper[:, 0] < -0.06].all()


def test_missing_directions_hold_the_previous_pose(telebot):
    arm = telebot.arms["right"]
    prev = np.radians([10.0, 20.0, 30.0, 40.0])
    r = arm.solve(np.full(3, np.nan), np.array([0.0, -1.0, 0.0]), q_prev=prev)
    np.testing.assert_array_equal(r.q, prev)
    assert not r.reachable and np.isnan(r.error)


def test_subproblem2_solves_both_branches():
    rng = np.random.default_rng(9)
    a1, a2 = unit(rng.normal(size=3)), unit(rng.normal(size=3))
    p = unit(rng.normal(size=3))
    t1, t2 = 0.7, -1.9
    q = rotate(a1, np.array(t1), rotate(a2, np.array(t2), p))
    branches, defined = subproblem2(tuple(a1), tuple(a2), tuple(p), tuple(q))
    assert len(branches) == 2 and defined > 0.1
    for s1, s2 in branches:
        np.testing.assert_allclose(rotate(a1, np.array(s1), rotate(a2, np.array(s2), p)), q, atol=1e-12)
    assert any(np.isclose(np.cos(s1 - t1), 1.0) and np.isclose(np.cos(s2 - t2), 1.0) for s1, s2 in branches)


def test_any_other_chain_is_solved_by_least_squares():
    """Three joints (a ball-less shoulder and an elbow): no closed form; least squares from the previous pose
    follows a smooth reachable path exactly."""
    from telearm.kinematics.arm_section import parse_arm

    arm = parse_arm("three.toml", "right", {
        "upper_arm": [0.0, -0.3, 0.0], "forearm": [0.0, -0.25, 0.0],
        "joints": [
            {"name": "pitch", "axis": [1.0, 0.0, 0.0], "limits": [-120.0, 120.0]},
            {"name": "roll", "axis": [0.0, 0.0, 1.0], "limits": [-30.0, 150.0]},
            {"name": "elbow", "axis": [1.0, 0.0, 0.0], "at": "elbow", "limits": [0.0, 140.0]},
        ],
    })  # fmt: skip
    assert not arm.solver.closed_form
    t = np.linspace(0.0, 1.0, 120)[:, None]
    q_true = np.radians([10.0, 20.0, 30.0]) + t * np.radians([60.0, 50.0, 70.0])
    seg = arm.fk(q_true)
    r = solve_path(arm, seg.upper, seg.fore, q0=q_true[0])
    assert r.reachable.all() and r.error.max() < 1e-6
    np.testing.assert_allclose(r.q, q_true, atol=1e-5)

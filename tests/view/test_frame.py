"""One frame as the view's record: round trip, sizes, bones per joint set, arm states and robot points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.kinematics import load_robot_model
from telearm.pipeline import HOLDING, IDLE, RESTING, TRACKING
from telearm.skeleton import BLAZEPOSE, CANONICAL
from telearm.view.frame import ATOMIC_WRITE, ViewLayout, decode, encode
from telearm.view.robot_pose import arm_state, marker_positions, marker_radii

ROOT = Path(__file__).resolve().parents[2]

TELEBOT = ROOT / "robots" / "telebot.toml"


def _layout(joint_set: str = CANONICAL.name) -> ViewLayout:
    return ViewLayout(joint_set, ("right.a", "right.b", "left.a"), (1, 2, 5, 6), str(TELEBOT))


def test_a_record_comes_back_as_it_was_sent():
    layout = _layout()
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(25, 3))
    pos[4] = np.nan
    conf = rng.uniform(size=25)
    raw, filt = np.array([1.0, np.nan, 3.0]), np.array([1.5, 2.5, 3.5])
    servo = np.array([90.0, np.nan, 10.0, 170.0])
    states = (TRACKING, IDLE, HOLDING, RESTING)
    rec = encode(12.5, pos, conf, raw, filt, servo, states)
    assert len(rec) == layout.nbytes <= ATOMIC_WRITE
    f = decode(layout, rec)
    assert f.t == 12.5 and f.states == states
    np.testing.assert_array_equal(f.positions, pos)
    np.testing.assert_array_equal(f.confidence, conf)
    np.testing.assert_array_equal(f.raw, raw)
    np.testing.assert_array_equal(f.filtered, filt)
    np.testing.assert_array_equal(f.servo, servo)


def test_a_record_of_the_wrong_size_is_refused():
    layout = _layout()
    with pytest.raises(ValueError, match=f"expected {layout.nbytes} bytes, got 8"):
        decode(layout, b"\0" * 8)


def test_the_layout_survives_json_and_refuses_unknown_joint_sets():
    layout = _layout()
    assert ViewLayout.from_json(layout.to_json()) == layout
    with pytest.raises(ValueError, match="unknown joint set 'kinect_v9'"):
        ViewLayout.from_json(layout.to_json().replace("canonical", "kinect_v9"))


def test_bones_follow_the_joint_set_and_arms_are_marked():
    kinect = _layout().bones()
    blaze = _layout(BLAZEPOSE.name).bones()
    # Kinect has a spine, so no shoulder-hip sides; BlazePose has no spine, so only those join its torso.
    assert len(kinect) == 20 and len(blaze) == 12
    js = BLAZEPOSE
    pairs = {(js.names[a], js.names[b]) for a, b, _ in blaze}
    assert ("Left_shoulder", "Left_hip") in pairs
    sides = [side for _, _, side in kinect]
    assert sides.count("right") == 3 and sides.count("left") == 3


def test_an_arm_is_tracking_if_any_of_its_servos_is_else_holding_else_resting():
    model = load_robot_model(TELEBOT)
    states = (HOLDING, TRACKING, IDLE, IDLE, RESTING, IDLE, IDLE, IDLE)
    assert arm_state(model, states) == {"right": TRACKING, "left": RESTING}
    assert arm_state(model, (IDLE,) * 8) == {"right": IDLE, "left": IDLE}


def test_robot_markers_follow_the_servos_sent_and_each_has_its_own_radius():
    model = load_robot_model(TELEBOT)
    radii = marker_radii(model)
    assert len(set(radii.values())) == len(radii) == 14
    rest = marker_positions(model, np.full(8, np.nan))  # never sent: the chain's zero pose
    moved = np.full(8, np.nan)
    moved[3] = 30.0  # right elbow (servo 4) bent, nothing else sent
    bent = marker_positions(model, moved)
    assert np.linalg.norm(bent["/robot/right/wrist"] - rest["/robot/right/wrist"]) > 0.1
    for name in ("/robot/right/shoulder", "/robot/right/elbow", "/robot/left/wrist"):
        np.testing.assert_allclose(bent[name], rest[name])


def test_the_loop_puts_any_joint_set_on_the_canonical_joints_in_one_reused_record():
    from telearm.angles import Angles
    from telearm.pipeline import FrameResult
    from telearm.skeleton import CANONICAL_JOINTS, KINECT_V1, Skeleton
    from telearm.view.frame import CanonicalRecords

    layout = ViewLayout(CANONICAL.name, ("a", "b"), (1, 2), "")
    records = CanonicalRecords(layout)
    pos = np.arange(len(KINECT_V1) * 3, dtype=np.float64).reshape(-1, 3)
    conf = np.linspace(0.1, 1.0, len(KINECT_V1))
    sk = Skeleton(2.0, pos, conf, KINECT_V1)
    result = FrameResult(2.0, Angles(2.0, np.array([1.0, 2.0]), np.ones(2), ("a", "b")), np.array([3.0, 4.0]),
                         np.array([90.0, np.nan]), (), b"", (TRACKING, IDLE), 0)  # fmt: skip
    f = decode(layout, records.fill(sk, result))
    for k, name in enumerate(CANONICAL_JOINTS):
        if KINECT_V1.has(name):
            np.testing.assert_array_equal(f.positions[k], pos[KINECT_V1.index(name)])
            assert f.confidence[k] == conf[KINECT_V1.index(name)]
        else:  # e.g. the hand tips: Kinect v1 has none
            assert np.isnan(f.positions[k]).all() and f.confidence[k] == 0.0
    assert f.raw.tolist() == [1.0, 2.0] and f.filtered.tolist() == [3.0, 4.0] and f.states == (TRACKING, IDLE)
    with pytest.raises(ValueError, match="need the canonical joint set"):
        CanonicalRecords(_layout(BLAZEPOSE.name))


def test_a_joint_the_next_set_lacks_does_not_keep_the_last_sets_value():
    """The record is reused: after a canonical frame, a Kinect v1 frame must not show the canonical frame's
    hand tips (Kinect v1 has none), and back again every joint is the canonical frame's own."""
    from telearm.angles import Angles
    from telearm.pipeline import FrameResult
    from telearm.skeleton import CANONICAL_JOINTS, KINECT_V1, Skeleton
    from telearm.view.frame import CanonicalRecords

    layout = ViewLayout(CANONICAL.name, ("a",), (1,), "")
    records = CanonicalRecords(layout)
    result = FrameResult(0.0, Angles(0.0, np.array([1.0]), np.ones(1), ("a",)), np.array([1.0]),
                         np.array([90.0]), (), b"", (TRACKING,), 0)  # fmt: skip
    full = Skeleton(0.0, np.ones((len(CANONICAL), 3)), np.ones(len(CANONICAL)), CANONICAL)
    v1 = Skeleton(0.0, np.full((len(KINECT_V1), 3), 2.0), np.full(len(KINECT_V1), 0.5), KINECT_V1)
    lacks = [k for k, n in enumerate(CANONICAL_JOINTS) if not KINECT_V1.has(n)]
    assert lacks
    for sk in (full, v1, v1, full, v1):
        f = decode(layout, records.fill(sk, result))
        if sk is full:
            assert (f.positions == 1.0).all() and (f.confidence == 1.0).all()
        else:
            assert np.isnan(f.positions[lacks]).all() and (f.confidence[lacks] == 0.0).all()
            has = [k for k in range(len(CANONICAL_JOINTS)) if k not in lacks]
            assert (f.positions[has] == 2.0).all() and (f.confidence[has] == 0.5).all()

"""The kinematic retargeter on Telebot's arms: joint angles whose forward kinematics is the operator's pose."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pose"))
from pose_skeletons import person, rot

from telearm.filters import make_filter
from telearm.kinematics import load_robot_model
from telearm.pipeline import HOLDING, TRACKING, Pipeline
from telearm.servo import load_robot
from telearm.skeleton import CANONICAL, Skeleton, SkeletonSequence
from telearm.vectorize import make_retargeter
from telearm.vectorize.kinematic import KinematicRetargeter

ROOT = Path(__file__).resolve().parents[2]
ROBOT = load_robot(ROOT / "robots" / "telebot.toml")
MODEL = load_robot_model(ROBOT)


def _u(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def _fk(values: np.ndarray) -> np.ndarray:
    """Directions (4, 3) of the robot's segments at joint angles ``values`` (degrees, channel order)."""
    out = []
    k = 0
    for side in ("right", "left"):
        chain = MODEL.arms[side]
        seg = chain.fk(np.radians(values[k : k + chain.n_joints]))
        out += [seg.upper, seg.fore]
        k += chain.n_joints
    return np.array(out)


#: Reachable poses for Telebot (elbow bent at most 90 degrees): (right upper, right fore, left upper, left fore)
POSES = [
    ((0, -1, 0), (0, -1, 0), (0, -1, 0), (0, -1, 0)),  # hanging
    ((0, -1, -1), (0, 0, -1), (0, -1, -1), (0, 0, -1)),  # reaching forward, elbows bent
    ((1, 0, 0), (1, 0.3, -0.5), (-1, 0, 0), (-1, 0.3, -0.5)),  # arms out to the sides
    ((0.3, -1, -0.4), (0.2, -0.2, -1), (-0.5, -1, 0.2), (-0.9, -0.4, -0.4)),  # asymmetric
]


@pytest.mark.parametrize("pose", POSES)
@pytest.mark.parametrize("heading", [0.0, 60.0])
def test_the_robot_points_where_the_operator_points(pose, heading: float) -> None:
    pos, conf = person(*pose, rotation=rot("y", heading))
    va = KinematicRetargeter(MODEL)
    values, c = va.step(0.0, pos, conf, CANONICAL)
    assert (c == 1).all() and va.last_unreachable == 0
    np.testing.assert_allclose(_fk(values), [_u(d) for d in pose], atol=1e-6)


def test_channels_are_the_robots_joints_and_the_paper_stays_selectable() -> None:
    va, f = make_retargeter("kinematic", ROBOT, "telearm")
    assert va.channels == MODEL.joint_channels and f.name == "none"
    assert va.direction_filter.fold_angles is False  # type: ignore[attr-defined]
    paper, pf = make_retargeter("paper", ROBOT, "telearm")
    assert paper.channels[0] == "right.alpha" and pf.name == "telearm"
    with pytest.raises(ValueError, match="paper's angles only"):
        make_retargeter("kinematic", ROBOT, "paper-lkf")


def _sweep(n: int = 90) -> SkeletonSequence:
    """The right forearm swings from bent forward, through straight (the singular pose), to bent outward."""
    frames = []
    for a in np.linspace(-1.2, 1.2, n):
        fore = (np.sin(max(a, 0.0)), -np.cos(a), -np.sin(max(-a, 0.0)))
        frames.append(person(upper_r=(0, -1, 0), fore_r=fore))
    pos = np.stack([f[0] for f in frames])
    conf = np.stack([f[1] for f in frames])
    return SkeletonSequence(np.arange(n) / 30.0, pos, conf, CANONICAL)


def test_no_flip_through_the_straight_elbow_and_stream_equals_batch() -> None:
    seq = _sweep()
    va = KinematicRetargeter(MODEL)
    batch = va.sequence(seq)
    va.reset()
    stream = np.array([va.frame(s).values for s in seq])
    np.testing.assert_array_equal(batch.values, stream)
    dirs = np.array([_fk(v) for v in batch.values])
    step = np.degrees(np.arccos(np.clip(np.sum(dirs[1:] * dirs[:-1], axis=-1), -1, 1)))
    assert step.max() < 5.0  # the operator's forearm moves 1.6 degrees a frame: so does the robot's
    # The upper-arm rotation is free at the straight elbow: it turns there (to bend outward), and only there.
    elbow = batch.values[:, va.channels.index("right.elbow")]
    jumps = np.flatnonzero(np.abs(np.diff(batch.values[:, :4], axis=0)).max(axis=1) > 10.0)
    assert len(jumps) <= 1 and all(min(abs(elbow[i]), abs(elbow[i + 1])) < 5.0 for i in jumps)


def test_a_rejected_wrist_holds_the_joints_that_need_the_forearm_only() -> None:
    seq = _sweep(40)
    pos = seq.positions.copy()
    w = CANONICAL.index("WristRight")
    pos[20:25, w] += [0.0, 0.0, -0.8]  # 80 cm off for 5 frames
    va = KinematicRetargeter(MODEL)
    out = va.sequence(SkeletonSequence(seq.timestamps, pos, seq.confidence, CANONICAL))
    n_up = MODEL.arms["right"].n_upper
    right = [i for i, c in enumerate(va.channels) if c.startswith("right.")]
    assert (out.confidence[20:25, right[:n_up]] == 1).all()  # the upper arm is still tracked
    assert (out.confidence[20:25, right[n_up:]] == 0).all() and np.isnan(out.values[20:25, right[n_up:]]).all()
    assert va.events_per_frame()["rejected"][20:25].tolist() == [1] * 5
    # through the pipeline: those servos hold their last command, the others track
    pipe = Pipeline(va, make_filter("none"), ROBOT)
    b = pipe.run_batch(SkeletonSequence(seq.timestamps, pos, seq.confidence, CANONICAL))
    servo_of = {s.joint: k for k, s in enumerate(ROBOT.servos)}
    for ch in va.channels[n_up:4]:
        k = servo_of[ch]
        assert all(b.states[i][k] == HOLDING for i in range(20, 25))
        assert (b.servo[20:25, k] == b.servo[19, k]).all()
    assert b.states[22][servo_of["right.shoulder_pitch"]] == TRACKING
    assert b.counters.rejected == 5 and b.rejected[20:25].tolist() == [1] * 5


def test_out_of_reach_is_the_nearest_pose_and_counted() -> None:
    # The forearm folded back up along the upper arm: Telebot's elbow bends 90 degrees at most.
    pos, conf = person(fore_r=(0, 1, -0.1))
    va = KinematicRetargeter(MODEL)
    values, _ = va.step(0.0, pos, conf, CANONICAL)
    assert va.last_unreachable == 1 and va.counters.unreachable == {"right": 1, "left": 0}
    fore = _fk(values)[1]
    assert np.all(np.isfinite(values)) and np.dot(fore, _u((0, 1, -0.1))) > np.cos(np.radians(100))
    lo = np.concatenate([MODEL.arms[s].lower for s in ("right", "left")])
    hi = np.concatenate([MODEL.arms[s].upper for s in ("right", "left")])
    assert np.all(np.radians(values) >= lo - 1e-9) and np.all(np.radians(values) <= hi + 1e-9)


def test_compute_without_timestamps_and_a_bad_frame() -> None:
    pos, conf = person()
    va = KinematicRetargeter(MODEL)
    v, c = va.compute(np.stack([pos, pos]), np.stack([conf, conf]), CANONICAL)
    assert v.shape == (2, 8) and (c == 1).all()
    bad = pos.copy()
    bad[:] = np.nan
    values = va.frame(Skeleton(1.0, bad, conf, CANONICAL))
    assert np.isnan(values.values).all() and (values.confidence == 0).all()


def test_the_pipeline_live_and_batch_send_the_same_bytes() -> None:
    from telearm.formats import read_skeletons

    seq = read_skeletons(ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt")
    make = lambda: Pipeline(*make_retargeter("kinematic", ROBOT, "telearm"), ROBOT)  # noqa: E731
    batch = make().run_batch(seq)
    live = make()
    frames = [live.process(s) for s in seq]
    assert [f.data for f in frames] == batch.data
    assert live.safety.counters.rejected == batch.counters.rejected > 0
    assert [f.rejected for f in frames] == batch.rejected.tolist()
    assert [f.unreachable for f in frames] == batch.unreachable.tolist()


def test_hostile_frames_never_crash_the_loop_nor_leave_the_limits() -> None:
    from telearm.skeleton import KINECT_V2

    pipe = Pipeline(*make_retargeter("kinematic", ROBOT, "telearm"), ROBOT)
    rng = np.random.default_rng(1)
    for i in range(200):
        pos = rng.normal(size=(25, 3))
        kind = i % 5
        if kind == 1:
            pos[rng.integers(0, 25, 5)] = np.inf
        elif kind == 2:
            pos *= 1e300
        elif kind == 3:
            pos[:] = 0.0
        elif kind == 4:
            pos[rng.integers(0, 25, 3)] = np.nan
        r = pipe.process(Skeleton(i / 30.0, pos, rng.choice([0.0, 0.5, 1.0], size=25), KINECT_V2))
        sent = np.isfinite(r.servo)
        assert np.all(r.servo[sent] >= pipe.map.lower[sent]) and np.all(r.servo[sent] <= pipe.map.upper[sent])
    assert pipe.safety.counters.rejected > 0

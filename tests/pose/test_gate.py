"""The tracking-failure gate: learned lengths and human speed limits, on constructed and real failures."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pose_skeletons import person

from telearm.formats import read_skeletons
from telearm.pose import TrackingGate, arm_pose
from telearm.skeleton import CANONICAL, SkeletonSequence

W_L = CANONICAL.index("WristLeft")
E_R = CANONICAL.index("ElbowRight")


def _walk(n: int = 60, fps: float = 30.0) -> SkeletonSequence:
    """A slow right-arm raise, 2 s, lengths constant."""
    frames = [person(upper_r=(np.sin(a), -np.cos(a), 0.0)) for a in np.linspace(0.0, 1.5, n)]
    pos = np.stack([f[0] for f in frames])
    conf = np.stack([f[1] for f in frames])
    return SkeletonSequence(np.arange(n) / fps, pos, conf, CANONICAL)


def test_clean_motion_is_never_rejected_and_lengths_are_learned() -> None:
    g = TrackingGate()
    _, per_frame = g.run(_walk())
    assert per_frame.sum() == 0 and g.counters.rejected == 0
    np.testing.assert_allclose(g.reference, [0.28, 0.25, 0.28, 0.25, 0.36], atol=1e-9)


def test_a_wrist_that_jumps_is_rejected_until_an_arm_could_have_got_there() -> None:
    seq = _walk()
    pos = seq.positions.copy()
    pos[30:, W_L] += [0.0, 0.0, -0.8]  # the left wrist 80 cm off from frame 30 on (its forearm breaks too)
    pos[30:40, W_L] = seq.positions[30:40, W_L] + [0.0, 0.0, -0.8]
    pos[40:, W_L] = seq.positions[40:, W_L]  # and back after 10 frames
    g = TrackingGate()
    gated, per_frame = g.run(SkeletonSequence(seq.timestamps, pos, seq.confidence, CANONICAL))
    assert (gated.confidence[30:40, W_L] == 0).all()  # every off frame rejected
    assert (gated.confidence[40:, W_L] == 1).all()  # back where it was: accepted at once
    assert per_frame[30:40].tolist() == [1] * 10 and per_frame[:30].sum() == 0
    assert g.counters.rejected_frames == 10 and g.counters.per_joint["WristLeft"] == 10
    pose = arm_pose(gated.positions, gated.confidence, CANONICAL)
    assert (pose.confidence[30:40, 3] == 0).all() and (pose.confidence[30:40, :3] == 1).all()


def test_a_collapsed_forearm_blames_the_wrist_and_a_broken_upper_and_forearm_the_elbow() -> None:
    seq = _walk()
    pos = seq.positions.copy()
    elbow = pos[:, CANONICAL.index("ElbowLeft")]
    pos[25, W_L] = elbow[25] + [0.0, -0.04, 0.0]  # a 4 cm forearm (KERAAL CTK frame 80 has one)
    pos[35, E_R] += [0.0, 0.0, -0.03]  # a small elbow shift that breaks nothing: kept
    pos[45, E_R] = pos[45, CANONICAL.index("ShoulderRight")] + [0.02, -0.02, 0.0]  # elbow inside the shoulder
    g = TrackingGate(max_speed=(100.0, 100.0, 100.0))  # lengths alone
    gated, _ = g.run(SkeletonSequence(seq.timestamps, pos, seq.confidence, CANONICAL))
    assert gated.confidence[25, W_L] == 0 and gated.confidence[25, CANONICAL.index("ElbowLeft")] == 1
    assert gated.confidence[35, E_R] == 1
    assert gated.confidence[45, E_R] == 0 and gated.confidence[45, CANONICAL.index("WristRight")] == 1
    assert g.counters.rejected_length == 2 and g.counters.rejected_speed == 0


def test_a_real_fast_move_is_accepted_once_an_arm_could_have_made_it() -> None:
    seq = _walk()
    pos = seq.positions.copy()
    pos[30:, W_L] += [0.0, 0.0, -0.1]
    pos[30:, CANONICAL.index("ElbowLeft")] += [0.0, 0.0, -0.1]
    pos[30:, CANONICAL.index("ShoulderLeft")] += [0.0, 0.0, -0.1]  # the whole left arm steps 10 cm: fine
    _, per_frame = TrackingGate(max_speed=(1.0, 1.0, 1.0), slack=0.0).run(
        SkeletonSequence(seq.timestamps, pos, seq.confidence, CANONICAL)
    )
    # at 1 m/s a 10 cm step needs 0.1 s = 3 frames: rejected for frames 30, 31, then accepted
    assert per_frame[30] > 0 and per_frame[33:].sum() == 0


def test_bad_parameters() -> None:
    with pytest.raises(ValueError):
        TrackingGate(max_speed=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError):
        TrackingGate(length_tolerance=1.5)


def test_msr_bend_where_the_skeleton_mirrors_itself(shared_data: Path) -> None:
    # MSR Action3D a13_s01_e03 ("bend"): while the subject bends, the tracker swaps the shoulders between frames
    # 25 and 26 (the right one moves 0.9 m in 1/15 s, 14 m/s; the left wrist ends up 1.1 m from where it was
    # relative to the shoulder centre). The gate rejects both shoulders (and the right elbow) there, so both
    # upper arms are unconfident, and takes them back within a few frames, once the allowance covers the jump.
    seq = read_skeletons(shared_data / "kinect_v1" / "msr_action3d" / "a13_s01_e03_skeleton3D.txt")
    sr, sl = seq.joint_set.index("ShoulderRight"), seq.joint_set.index("ShoulderLeft")
    assert np.linalg.norm(seq.positions[26, sr] - seq.positions[25, sr]) * 15 > 10.0
    g = TrackingGate()
    gated, per_frame = g.run(seq)
    assert gated.confidence[26, sr] == 0 and gated.confidence[26, sl] == 0
    assert (arm_pose(gated.positions[26], gated.confidence[26], seq.joint_set).confidence[:3] == 0).all()
    assert per_frame[30:].sum() == 0
    assert g.counters.rejected_frames <= 10  # of 46: the failure, not the recording


def test_keraal_ctk_collapsed_forearm(project_data: Path) -> None:
    # KERAAL CTK frame 80: the Kinect's right forearm is 4 cm long (its median is 23 cm) for one frame.
    seq = read_skeletons(project_data / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt")
    e, w = seq.joint_set.index("ElbowRight"), seq.joint_set.index("WristRight")
    assert np.linalg.norm(seq.positions[80, w] - seq.positions[80, e]) < 0.06
    g = TrackingGate()
    gated, per_frame = g.run(seq)
    assert gated.confidence[80, w] == 0
    assert per_frame.sum() <= 10  # of 197 frames: a clean take otherwise


@pytest.mark.parametrize("name", ["P1_1_1_p06.csv", "P1_1_1_p19.csv"])
def test_clean_msrc12_takes_pass(shared_data: Path, name: str) -> None:
    g = TrackingGate()
    _, per_frame = g.run(read_skeletons(shared_data / "kinect_v1" / "msrc12" / name))
    assert per_frame.sum() == 0

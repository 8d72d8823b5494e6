"""The torso frame and the arm pose have one definition: a live frame (floats) and a recording (arrays) agree
to the bit, directions, confidences and lengths."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.cli import DEMO_RECORDING
from telearm.formats import read_skeletons
from telearm.pose.arm_pose import arm_pose, arm_pose_frame
from telearm.skeleton import BLAZEPOSE, SkeletonSequence


def _damaged(seq: SkeletonSequence, seed: int) -> SkeletonSequence:
    rng = np.random.default_rng(seed)
    pos, conf = seq.positions.copy(), seq.confidence.copy()
    t, j = conf.shape
    pos[rng.random((t, j)) < 0.05] = np.nan
    pos[rng.random((t, j)) < 0.05] = 0.0
    conf[rng.random((t, j)) < 0.08] = 0.0
    conf[rng.random((t, j)) < 0.1] = 0.5
    return SkeletonSequence(seq.timestamps, pos, conf, seq.joint_set)


def _assert_same(seq: SkeletonSequence) -> None:
    whole = arm_pose(seq.positions, seq.confidence, seq.joint_set)
    frames = [arm_pose_frame(seq.positions[i], seq.confidence[i], seq.joint_set) for i in range(len(seq))]
    np.testing.assert_array_equal(np.stack([f.directions for f in frames]), whole.directions)
    np.testing.assert_array_equal(np.stack([f.confidence for f in frames]), whole.confidence)
    np.testing.assert_array_equal(np.stack([f.lengths for f in frames]), whole.lengths)


@pytest.mark.parametrize("seed", [None, 1, 2])
def test_live_frames_and_the_recording_agree_to_the_bit(seed: int | None) -> None:
    seq = read_skeletons(DEMO_RECORDING)
    if seed is not None:  # joints lost: the spine, the hips (shoulder fallback), arm joints
        seq = _damaged(seq, seed)
    _assert_same(seq)


def test_a_set_without_a_spine_agrees_too() -> None:
    rng = np.random.default_rng(5)
    pos = rng.normal(0.0, 0.3, (30, len(BLAZEPOSE), 3)) + [0.0, 0.0, 2.0]
    seq = SkeletonSequence(np.arange(30) / 30.0, pos, np.ones((30, len(BLAZEPOSE))), BLAZEPOSE)
    _assert_same(seq)
    _assert_same(_damaged(seq, 9))

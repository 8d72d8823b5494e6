"""The VA's one definition: a live frame (Python floats) and a recording (numpy arrays) give the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.cli import DEMO_RECORDING
from telearm.formats import read_skeletons
from telearm.skeleton import BLAZEPOSE, SkeletonSequence
from telearm.vectorize.paper import PaperVectorizer


def _frame_by_frame(va: PaperVectorizer, seq: SkeletonSequence) -> tuple[np.ndarray, np.ndarray]:
    out = [va.compute(seq.positions[i], seq.confidence[i], seq.joint_set) for i in range(len(seq))]
    return np.stack([v for v, _ in out]), np.stack([c for _, c in out])


def _damaged(seq: SkeletonSequence) -> SkeletonSequence:
    """The recording with joints lost the ways sensors lose them: NaN, all zeros, confidence 0, inferred."""
    rng = np.random.default_rng(7)
    pos, conf = seq.positions.copy(), seq.confidence.copy()
    t, j = conf.shape
    pos[rng.random((t, j)) < 0.05] = np.nan
    pos[rng.random((t, j)) < 0.05] = 0.0
    conf[rng.random((t, j)) < 0.05] = 0.0
    conf[rng.random((t, j)) < 0.1] = 0.5
    return SkeletonSequence(seq.timestamps, pos, conf, seq.joint_set)


@pytest.mark.parametrize("compensate", [True, False])
@pytest.mark.parametrize("damage", [False, True])
def test_one_frame_and_the_recording_give_the_same_bits(compensate: bool, damage: bool) -> None:
    seq = read_skeletons(DEMO_RECORDING)
    seq = _damaged(seq) if damage else seq
    va = PaperVectorizer(compensate_rotation=compensate)
    values, conf = va.compute(seq.positions, seq.confidence, seq.joint_set)
    live_values, live_conf = _frame_by_frame(va, seq)
    np.testing.assert_array_equal(live_values, values)  # NaN where NaN, every other value to the bit
    np.testing.assert_array_equal(live_conf, conf)
    assert np.isfinite(values).mean() > (0.3 if damage else 0.99)  # the comparison is about real angles


def test_a_set_without_a_spine_takes_the_same_path_live_and_batch() -> None:
    """BlazePose has no spine joints: the torso axis is mid-shoulders over mid-hips, in both paths."""
    rng = np.random.default_rng(3)
    n = 40
    pos = rng.normal(0.0, 0.3, (n, len(BLAZEPOSE), 3)) + [0.0, 0.0, 2.0]
    seq = SkeletonSequence(np.arange(n) / 30.0, pos, np.ones((n, len(BLAZEPOSE))), BLAZEPOSE)
    va = PaperVectorizer()
    values, conf = va.compute(seq.positions, seq.confidence, seq.joint_set)
    live_values, live_conf = _frame_by_frame(va, seq)
    np.testing.assert_array_equal(live_values, values)
    np.testing.assert_array_equal(live_conf, conf)
    assert np.isfinite(values).all()

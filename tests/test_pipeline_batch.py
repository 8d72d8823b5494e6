"""run_batch sends what process sends, also while servos rest at their own speed."""

from __future__ import annotations

from telearm.filters import make_filter
from telearm.pipeline import RESTING, Pipeline
from telearm.skeleton import CANONICAL, Skeleton, SkeletonSequence
from telearm.vectorize import PaperVectorizer
from test_pipeline import ROBOT, pose


def test_batch_bytes_equal_live_bytes_through_hold_and_rest() -> None:
    frames = [pose(i / 30, i / 10) for i in range(10)]
    lost = pose(0.0)
    lost.confidence[:] = 0.0
    frames += [Skeleton(i / 30, lost.positions, lost.confidence, CANONICAL) for i in range(10, 40)]
    seq = SkeletonSequence.from_frames(frames)
    batch = Pipeline(PaperVectorizer(), make_filter("none"), ROBOT).run_batch(seq)
    live = Pipeline(PaperVectorizer(), make_filter("none"), ROBOT)
    assert [live.process(sk).data for sk in seq] == batch.data
    assert batch.states[-1][0] == RESTING and b",20>" in batch.data[-1]  # the rest speed is on the wire

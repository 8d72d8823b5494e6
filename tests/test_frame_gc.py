"""The live loop's garbage collection: never inside a frame, still done between frames, the collector left as
the loop found it."""

from __future__ import annotations

import gc
import itertools
from collections.abc import Iterator

import pytest

from telearm.cli import DEMO_RECORDING
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.formats import read_skeletons
from telearm.frame_gc import collect_between_frames
from telearm.pipeline import FrameResult, LiveSummary, Pipeline, run_live
from telearm.skeleton import Skeleton


def pipeline() -> Pipeline:
    return build_pipeline(PipelineSpec(retarget="paper"))


class _Cycle:
    def __init__(self) -> None:
        self.me = self


class Sink:
    def write(self, data: bytes) -> None:
        pass


class CyclingPipeline(Pipeline):
    """The real pipeline, whose every frame also leaves 3 000 reference cycles behind: enough to cross gen 0's
    threshold in every frame."""

    inside = False

    def process(self, skeleton: Skeleton) -> FrameResult:
        CyclingPipeline.inside = True
        try:
            for _ in range(3000):
                _Cycle()
            return super().process(skeleton)
        finally:
            CyclingPipeline.inside = False


@pytest.fixture
def collections() -> Iterator[list[tuple[int, bool]]]:
    """Every collection started while the test runs: (generation, whether a frame was being processed)."""
    seen: list[tuple[int, bool]] = []

    def note(phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            seen.append((info["generation"], CyclingPipeline.inside))

    gc.callbacks.append(note)
    try:
        yield seen
    finally:
        gc.callbacks.remove(note)


def test_no_collection_starts_inside_a_frame_and_the_cycles_are_collected(collections) -> None:
    base = pipeline()
    pipe = CyclingPipeline(base.vectorizer, base.filter, base.robot)
    frames = list(read_skeletons(DEMO_RECORDING))[:40]
    kept: list[FrameResult] = []

    def on_frame(result: FrameResult, _summary: LiveSummary) -> None:
        kept.append(result)

    def cycles_alive() -> int:
        return sum(isinstance(o, _Cycle) for o in gc.get_objects())

    assert gc.isenabled()
    summary = run_live(pipe, frames, Sink(), on_frame)
    assert summary.frames == 40 and len(kept) == 40
    assert collections, "the loop ran no collection at all"
    assert not [g for g, inside in collections if inside], "a collection started in the middle of a frame"
    assert {g for g, _ in collections} >= {0, 1}  # the thresholds' schedule, older generations included
    # 120 000 cycles were made; what is left alive is at most the last frame's, not the run's
    assert cycles_alive() <= 3000
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_a_frame_that_raises_still_gives_the_collector_back() -> None:
    def frames() -> Iterator[Skeleton]:
        yield from list(read_skeletons(DEMO_RECORDING))[:3]
        raise RuntimeError("the source broke")

    with pytest.raises(RuntimeError, match="source broke"):
        run_live(pipeline(), frames(), Sink())
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_a_program_that_switched_the_collector_off_keeps_it_off() -> None:
    gc.disable()
    try:
        with collect_between_frames() as collect:
            assert not gc.isenabled() and gc.get_freeze_count() == 0
            collect()  # nothing to do, and nothing is switched on
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_full_collections_grow_apart_as_the_heap_grows(collections) -> None:
    """A run that keeps what it makes (as a live run keeps its frames): each full collection comes after more
    frames than the one before, as CPython's own rule spaces them, not at a fixed count."""
    kept: list[list[int]] = []
    full_at: list[int] = []
    with collect_between_frames() as collect:
        for frame in range(4000):
            kept.extend([i] for i in range(300))
            before = len(collections)
            collect()
            if any(g == 2 for g, _ in collections[before:]):
                full_at.append(frame)
    assert len(full_at) >= 3
    gaps = [b - a for a, b in itertools.pairwise(full_at)]
    assert all(b >= a for a, b in itertools.pairwise(gaps)), full_at
    assert gaps[-1] > gaps[0]

"""Python's garbage collector kept off the live frame path: its pauses land between frames instead.

A live run keeps what it produced (status, recordings, the frames a ``live`` command returns), so the heap
grows with the run and an automatic collection, which starts at whichever allocation crosses a threshold,
can stop a frame in the middle of its work for milliseconds. Here the objects that exist before the loop are
frozen (setup, imported modules, models: never traversed again) and automatic collection is off while the
loop runs; after each frame has gone out the loop calls ``collect()``, which runs the generation CPython
would have run by then, by its own rules. Collections still happen about as often; they just wait for the
moment the loop would wait anyway (the next frame).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Callable, Iterator


class _Schedule:
    """When a collection is due, by CPython's own rules: generation 0 at ``threshold0`` new objects, 1 after
    ``threshold1`` collections of 0, and 2 after ``threshold2`` of 1, but only once the objects added since the
    last full collection reach a quarter of those it left (so that a heap that grows with the run, as a live
    run's does, is not walked ever more often). The added objects are counted as ``threshold0`` per
    generation-0 collection, an upper bound."""

    def __init__(self) -> None:
        self.survivors = len(gc.get_objects(generation=2))
        self.young = 0  # generation-0 collections since the last full one

    def __call__(self) -> None:
        t0, t1, t2 = gc.get_threshold()
        c0, c1, c2 = gc.get_count()
        if t0 == 0 or c0 < t0:  # threshold 0: automatic collection switched off by the program
            return
        self.young += 1
        if c2 >= t2 and 4 * t0 * self.young > self.survivors:
            gc.collect(2)
            self.survivors, self.young = len(gc.get_objects(generation=2)), 0
        else:
            gc.collect(1 if c1 >= t1 else 0)


def _nothing() -> None:
    return None


@contextlib.contextmanager
def collect_between_frames() -> Iterator[Callable[[], None]]:
    """Within the block, automatic collection is off and the pre-existing heap frozen; call the function
    yielded after each frame. A program that switched the collector off itself gets it left off (and a
    function that does nothing)."""
    if not gc.isenabled():
        yield _nothing
        return
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield _Schedule()
    finally:
        gc.enable()
        gc.unfreeze()

"""Python's garbage collector kept off the live frame path: its pauses land between frames instead.

A live run keeps what it produced (status, recordings, the frames a ``live`` command returns), so the heap
grows with the run and an automatic collection, which starts at whichever allocation crosses a threshold,
can stop a frame in the middle of its work for milliseconds. Here the objects that exist before the loop are
frozen (setup, imported modules, models: never traversed again) and automatic collection is off while the
loop runs; after each frame has gone out the loop calls ``collect()``, which runs the generation CPython
would have run by then, on its own thresholds. Collections still happen as often; they just wait for the
moment the loop would wait anyway (the next frame).
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Callable, Iterator


def _collect_due() -> None:
    """The collection CPython's thresholds call for now, if any (the oldest generation that is due)."""
    t0, t1, t2 = gc.get_threshold()
    c0, c1, c2 = gc.get_count()
    if t0 == 0 or c0 < t0:  # threshold 0: automatic collection switched off by the program
        return
    gc.collect(2 if c2 >= t2 else 1 if c1 >= t1 else 0)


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
        yield _collect_due
    finally:
        gc.enable()
        gc.unfreeze()

"""What the live loop asks of a source: skeletons to iterate, and (for live ones) a way to ask it to end.

A recording replayed with its timing is a plain iterator of skeletons; a camera, a sensor or a network
socket is a :class:`LiveSource` too, so Ctrl-C can end it at the next frame and writers finish cleanly.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Protocol, runtime_checkable

from telearm.skeleton import Skeleton


@runtime_checkable
class Source(Protocol):
    """Anything that yields skeletons in time order."""

    def __iter__(self) -> Iterator[Skeleton]: ...


@runtime_checkable
class LiveSource(Source, Protocol):
    """A source that runs until told to stop: ``stop()`` ends the iteration at the next frame."""

    def stop(self) -> None: ...

"""What the live commands ask of a link to a servo controller: bytes out, parsed replies back.

:class:`~telearm.pipeline.ByteSink` is the part the real-time loop needs (``write``); a :class:`Link`
also reports what the controller said, so the commands can settle, count replies and show them.
"""

from __future__ import annotations

from collections import Counter
from typing import Protocol, Self

from telearm.protocols import Reply, WireProtocol


class Link(Protocol):
    """A serial port, pseudo-terminal or emulator carrying one protocol's bytes."""

    name: str
    counts: Counter[str]

    @property
    def protocol(self) -> WireProtocol:
        """The protocol whose bytes the link carries (and whose replies it reads)."""
        ...

    def write(self, data: bytes) -> None: ...

    def replies(self) -> list[Reply]:
        """Replies received since the last call."""
        ...

    def request(self, data: bytes, kind: str, timeout: float = 1.0) -> Reply:
        """Write ``data`` and wait for the first reply of ``kind``; TimeoutError if none comes."""
        ...

    def read_state(self, timeout: float = 1.0) -> Reply | None:
        """Every channel's state as the controller reports it (a ``POS`` reply), or None if it cannot say
        (no status query in its protocol, or no answer in time)."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...

"""SIGTERM (systemd, docker, ``kill``) ends a live run the way Ctrl-C does: rest pose sent, port closed.

Python turns SIGINT into :class:`KeyboardInterrupt` and leaves SIGTERM to kill the process on the spot,
servos where they were. :func:`graceful_signals` makes SIGTERM (and SIGHUP, a closed terminal) raise
:class:`Terminated`, a ``KeyboardInterrupt``, in the main thread, so every live loop's Ctrl-C path (rest
pose, watchdog off, port closed) runs for them too. Exit codes of ``telearm run`` / ``demo`` are documented
in docs/safety.md.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType


class Terminated(KeyboardInterrupt):
    """A termination signal arrived; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def graceful_signals(signums: tuple[int, ...] = (signal.SIGTERM, signal.SIGHUP)) -> Iterator[list[int]]:
    """For the block, the given signals raise :class:`Terminated`; yields the list of signals received.

    Only the first signal raises (a second one while the rest pose is being sent is recorded, not raised,
    so the shutdown path is not cut short). Outside the main thread this does nothing.
    """
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum: int, frame: FrameType | None) -> None:
        received.append(signum)
        if len(received) == 1:
            raise Terminated(signum)

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)

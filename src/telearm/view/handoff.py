"""The hand-off from the real-time loop to the view: a pipe that the loop never waits on.

The loop writes one fixed-size record per frame to a non-blocking pipe (``O_NONBLOCK``); the view's own
process reads them. When the view is slow, stalled or gone the pipe is full or broken, the write fails at
once and the frame is counted as dropped: the loop's work and timing do not depend on the view. The pipe keeps
its default size (64 KiB on Linux: about two seconds of frames), so a view that is only a little behind loses
nothing; the reader drains what is there and draws the newest (the older ones feed the plots).
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass

from telearm.view.frame import ATOMIC_WRITE, ViewFrame, ViewLayout, decode


@dataclass
class HandoffCounts:
    sent: int = 0
    #: frames not handed over because the view was behind (pipe full) or gone (pipe closed)
    dropped: int = 0
    closed: bool = False


class FrameSender:
    """The loop's end: ``send`` never blocks; what cannot be written now is dropped and counted."""

    def __init__(self, fd: int, layout: ViewLayout) -> None:
        if layout.nbytes > ATOMIC_WRITE:
            raise ValueError(
                f"view: a frame of {layout.joint_set} with {len(layout.channels)} channels and "
                f"{len(layout.servo_ids)} servos is {layout.nbytes} bytes, more than one atomic pipe write "
                f"({ATOMIC_WRITE})"
            )
        os.set_blocking(fd, False)
        self.fd = fd
        self.layout = layout
        self.counts = HandoffCounts()

    def send(self, record: bytes | memoryview) -> bool:
        """Hand one record over; False (counted) when the view cannot take it now."""
        if self.counts.closed:
            self.counts.dropped += 1
            return False
        try:
            os.write(self.fd, record)
        except BlockingIOError:
            self.counts.dropped += 1
            return False
        except (BrokenPipeError, OSError):  # the view is gone: stop trying, keep counting
            self.counts.closed = True
            self.counts.dropped += 1
            return False
        self.counts.sent += 1
        return True

    def close(self) -> None:
        if not self.counts.closed:
            self.counts.closed = True
            with contextlib.suppress(OSError):
                os.close(self.fd)


class FrameReceiver:
    """The view's end: whole records from whatever has arrived."""

    def __init__(self, fd: int, layout: ViewLayout) -> None:
        self.fd = fd
        self.layout = layout
        self._buf = bytearray()
        self.eof = False

    def drain(self) -> list[ViewFrame]:
        """Every whole record readable now (the fd non-blocking, or readable); sets ``eof`` when the loop
        closed."""
        try:
            chunk = os.read(self.fd, 1 << 16)
        except BlockingIOError:
            return []
        if not chunk:
            self.eof = True
            return []
        self._buf += chunk
        n = self.layout.nbytes
        whole = len(self._buf) // n
        frames = [decode(self.layout, bytes(self._buf[i * n : (i + 1) * n])) for i in range(whole)]
        del self._buf[: whole * n]
        return frames

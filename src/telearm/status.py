"""The one-line live status of a running loop, shared by every live command (demo, run, record, replay).

It shows the frame count, frames per second, latency (capture to bytes out where the source knows its
capture time, else the loop's own per-frame cost), each arm's tracking state and angles, the tracking
failures rejected and the arm-frames out of the robot's reach so far, bytes sent, and the serial link's state
(lost and retrying, reconnected, frames dropped to keep the newest).
On a terminal it redraws in place ten times a second; elsewhere (logs, CI) it prints a line a second.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import numpy as np

from telearm.pipeline import TRACKING, FrameResult, LiveSummary


class LiveStatus:
    """Call it with each frame's result; ``total`` (0 if unknown) is the number of frames expected."""

    def __init__(self, total: int = 0, source: Any = None, quiet: bool = False, link: Any = None) -> None:
        self.total = total
        self.source = source
        self.link = link  # anything with ``status().line()`` (a SerialLink): its state joins the line
        self.quiet = quiet
        self.tty = sys.stdout.isatty()
        self._last = 0.0
        self._times: list[float] = []
        self.latency_s: list[float] = []
        self.rejected = 0  #: arm joints the tracking gate kept from the servos so far
        self.unreachable = 0  #: arm-frames out of the robot's reach so far

    def __call__(self, r: FrameResult, s: LiveSummary) -> None:
        now = time.perf_counter()
        captured = getattr(self.source, "last_capture", float("nan"))
        self.latency_s.append(now - captured if np.isfinite(captured) else (s.cost_s[-1] if s.cost_s else 0.0))
        self._times.append(now)
        self.rejected += r.rejected
        self.unreachable += r.unreachable
        if self.quiet:
            return
        if now - self._last < (0.1 if self.tty else 1.0) and s.frames != self.total:
            return
        self._last = now
        print(("\r" if self.tty else "") + self.line(r, s), end="" if self.tty else "\n", flush=True)

    def line(self, r: FrameResult, s: LiveSummary) -> str:
        now = self._times[-1] if self._times else time.perf_counter()
        recent = [t for t in self._times if now - t <= 2.0]
        fps = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and recent[-1] > recent[0] else 0.0
        lat = float(np.median(self.latency_s[-30:])) * 1e3 if self.latency_s else 0.0
        arms = []
        for arm in ("right", "left"):
            idx = [i for i, c in enumerate(r.raw.channels) if c.startswith(arm + ".")]
            if not any(r.raw.confidence[i] > 0 for i in idx):
                arms.append(f"{arm[0].upper()} lost" + " " * 19)
                continue
            vals = "/".join(
                "  -  " if not np.isfinite(r.raw.values[i]) else f"{r.raw.values[i]:5.1f}" for i in idx
            )
            arms.append(f"{arm[0].upper()} {vals}")
        state = "tracking" if any(st == TRACKING for st in r.states) else (r.states[0] if r.states else "-")
        of = f"/{self.total}" if self.total else ""
        return (
            f"frame {s.frames:5d}{of}  t={r.timestamp:7.2f}s  {fps:5.1f} fps  latency {lat:5.1f} ms  {state:8s}  "
            f"{arms[0]}  {arms[1]}  rejected {self.rejected}  out of reach {self.unreachable}  "
            f"bytes {s.bytes_sent}"
        ) + self._link_part()

    def _link_part(self) -> str:
        status = getattr(self.link, "status", None)
        if status is None:
            return ""
        return "  " + str(status().line())

    def end(self) -> None:
        """Finish the redrawn line on a terminal."""
        if self.tty and not self.quiet:
            print()

"""The operator's live status line: what was sent, and what the robot says it did with it.

It shows the frames sent and their rate, the robot's mode (tracking, holding, resting, or no robot heard),
the link's round trip and one-way latency, the robot's servo targets, the frames the robot refused by
reason, the serial link's state and the controller's replies. On a terminal it redraws in place ten times
a second; elsewhere (logs, CI) it prints a line a second.
"""

from __future__ import annotations

import math
import sys
import time

from telearm.net.messages import ArmFrame
from telearm.net.operator_station import LinkFigures, OperatorSummary

#: A robot state older than this means the robot is not heard any more.
STATE_STALE_S = 1.0


def _fmt_ms(v: float) -> str:
    return "  -  " if not math.isfinite(v) else f"{v:5.1f}"


def status_line(summary: OperatorSummary, figures: LinkFigures, fps: float, now: float) -> str:
    st = figures.robot
    if st is None:
        return f"sent {summary.sent:5d}  {fps:5.1f} fps  robot: not heard yet ({summary.waiting} frames waiting)"
    mode = st.mode if now - figures.last_state_mono <= STATE_STALE_S else "not heard"
    targets = "/".join("-" if not math.isfinite(v) else f"{v:.0f}" for v in st.targets)
    dropped = ",".join(f"{k} {v}" for k, v in sorted(st.dropped.items())) or "none"
    replies = ",".join(f"{k} {v}" for k, v in sorted(st.replies.items())) or "none"
    return (
        f"sent {summary.sent:5d}  {fps:5.1f} fps  robot {mode:9s} rtt {_fmt_ms(figures.recent_rtt_ms())} ms  "
        f"one-way {_fmt_ms(st.one_way_ms)} ms  servos {targets}  refused {dropped}  link {st.link or '-'} "
        f"drops {st.link_drops}  replies {replies}"
    )


class OperatorStatus:
    """Call it with each published frame; prints the status line at a readable rate."""

    def __init__(self, figures: LinkFigures, quiet: bool = False) -> None:
        self.figures = figures
        self.quiet = quiet
        self.tty = sys.stdout.isatty()
        self._last = 0.0
        self._times: list[float] = []

    def __call__(self, frame: ArmFrame | None, summary: OperatorSummary) -> None:
        now = time.monotonic()
        self._times.append(now)
        del self._times[:-120]
        if self.quiet or now - self._last < (0.1 if self.tty else 1.0):
            return
        self._last = now
        recent = [t for t in self._times if now - t <= 2.0]
        fps = (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and recent[-1] > recent[0] else 0.0
        line = status_line(summary, self.figures, fps, now)
        print(("\r" if self.tty else "") + line, end="" if self.tty else "\n", flush=True)

    def end(self) -> None:
        if self.tty and not self.quiet:
            print()

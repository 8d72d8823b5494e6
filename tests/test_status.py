"""The live status line: what it shows for a tracked frame and for a lost arm."""

from __future__ import annotations

import numpy as np

from telearm.angles import PAPER_CHANNELS, Angles
from telearm.pipeline import FrameResult, LiveSummary
from telearm.status import LiveStatus


def frame(conf_left: float) -> FrameResult:
    values = np.array([90.0, 180.0, 45.5, 120.0, 10.0, 20.0, 30.0, 40.0])
    conf = np.array([1.0] * 4 + [conf_left] * 4)
    states = ("tracking",) * 4 + (("tracking",) * 4 if conf_left else ("holding",) * 4)
    return FrameResult(1.5, Angles(1.5, values, conf, PAPER_CHANNELS), values, values, (), b"", states, 0)


def test_line_shows_angles_state_and_bytes() -> None:
    status = LiveStatus(total=197, quiet=True)
    s = LiveSummary(frames=12, bytes_sent=1224, cost_s=[0.0002])
    status(frame(1.0), s)
    line = status.line(frame(1.0), s)
    assert "frame    12/197" in line and "tracking" in line and "bytes 1224" in line
    assert " 90.0/180.0/ 45.5/120.0" in line and " 10.0/ 20.0/ 30.0/ 40.0" in line
    assert "latency   0.2 ms" in line


def test_lost_arm_is_shown_as_lost() -> None:
    status = LiveStatus(quiet=True)
    s = LiveSummary(frames=3)
    line = status.line(frame(0.0), s)
    assert "L lost" in line and "R  90.0" in line


def test_the_status_line_shows_the_links_state() -> None:
    from telearm.links.emulator import emulated_controller
    from telearm.links.serial_link import SerialLink

    with emulated_controller() as (port, _ctl), SerialLink(port) as link:
        status = LiveStatus(0, None, quiet=True, link=link)
        r = frame(1.0)
        status(r, LiveSummary(frames=1))
        assert status.line(r, LiveSummary(frames=1)).endswith("link connected, dropped 0")

"""The robot's acceptance rules: newest frame of the current session, takeover, late and replayed frames."""

from __future__ import annotations

import numpy as np

from telearm.net.gate import MAX_AGE_S, FrameGate
from telearm.net.messages import ArmFrame, new_id

MS = 1_000_000


def _frame(session: str, robot: str, seq: int, mono_ns: int = 0) -> ArmFrame:
    return ArmFrame(
        session, robot, seq, 0, 0.0, ("right.alpha",), np.array([90.0]), np.array([1.0]), mono_ns=mono_ns
    )


def test_only_newer_frames_of_the_current_session_pass() -> None:
    boot, a = new_id(), new_id()
    gate = FrameGate(boot)
    assert gate.offer(_frame(a, boot, 0), 0).reason == "first"
    assert gate.offer(_frame(a, boot, 2), 1 * MS).accepted
    late = gate.offer(_frame(a, boot, 1), 2 * MS)  # reordered: older than the newest accepted
    dup = gate.offer(_frame(a, boot, 2), 3 * MS)
    assert (late.accepted, late.reason, dup.accepted, dup.reason) == (False, "stale", False, "stale")
    assert gate.offer(_frame(a, boot, 3), 4 * MS).accepted
    assert gate.refused == {"stale": 2}


def test_a_frame_much_later_than_usual_is_refused_whatever_the_clocks_offset() -> None:
    boot, a = new_id(), new_id()
    gate = FrameGate(boot)
    offset = 2**62  # the sender's monotonic clock has nothing to do with the robot's: only differences count
    for k in range(30):  # 30 frames a second, each taking 1..3 ms
        assert gate.offer(_frame(a, boot, k, k * 33 * MS), offset + k * 33 * MS + (1 + k % 3) * MS).accepted
    # frame 30 was held up on the way (a link buffering through an outage) and arrives 2 s late
    burst = gate.offer(_frame(a, boot, 30, 30 * 33 * MS), offset + 30 * 33 * MS + 2000 * MS)
    still_behind = gate.offer(_frame(a, boot, 31, 31 * 33 * MS), offset + 31 * 33 * MS + 2001 * MS + 2 * MS)
    assert (burst.accepted, burst.reason) == (False, "late")
    assert not still_behind.accepted  # still 2 s behind the quickest: refused until frames come in time again
    fresh = gate.offer(_frame(a, boot, 32, 32 * 33 * MS), offset + 32 * 33 * MS + 2 * MS)
    assert fresh.accepted
    # a constant extra delay (a slower route) is not lateness: only the excess over the quickest counts
    slow = [
        gate.offer(_frame(a, boot, 33 + k, (33 + k) * 33 * MS), offset + (33 + k) * 33 * MS + 100 * MS)
        for k in range(3)
    ]
    assert MAX_AGE_S * 1000 > 100 and all(v.accepted for v in slow)


def test_a_new_session_takes_over_and_the_old_one_is_locked_out() -> None:
    boot, a, b = new_id(), new_id(), new_id()
    gate = FrameGate(boot)
    gate.offer(_frame(a, boot, 500, 10**15), 5 * MS)
    v = gate.offer(_frame(b, boot, 0, 7), 6 * MS)  # the operator restarted: numbering and clock start again
    assert (v.accepted, v.reason, v.previous_session) == (True, "takeover", a)
    assert gate.offer(_frame(b, boot, 1, 8), 7 * MS).accepted
    old = gate.offer(_frame(a, boot, 501, 10**15 + 1), 8 * MS)  # the old session (or a replay) never comes back
    assert (old.accepted, old.reason) == (False, "retired_session")
    assert gate.takeovers == 1 and gate.session == b


def test_frames_for_another_robot_run_are_refused() -> None:
    boot, a = new_id(), new_id()
    gate = FrameGate(boot)
    before_restart = gate.offer(_frame(a, new_id(), 0), 0)  # recorded before this robot station started
    unaddressed = gate.offer(_frame(a, "", 0), 0)
    assert (before_restart.reason, unaddressed.reason) == ("other_robot", "no_robot_id")
    assert gate.session == ""

"""The robot's acceptance rules: newest frame of the current session, takeover, replay refused."""

from __future__ import annotations

import numpy as np

from telearm.net.gate import FrameGate
from telearm.net.messages import ArmFrame, new_id


def _frame(session: str, robot: str, seq: int, sent_ns: int = 0) -> ArmFrame:
    return ArmFrame(session, robot, seq, sent_ns, 0.0, ("right.alpha",), np.array([90.0]), np.array([1.0]))


def test_only_newer_frames_of_the_current_session_pass() -> None:
    boot, a = new_id(), new_id()
    gate = FrameGate(boot)
    assert gate.offer(_frame(a, boot, 0)).reason == "first"
    assert gate.offer(_frame(a, boot, 2)).accepted
    late = gate.offer(_frame(a, boot, 1))  # reordered: older than the newest accepted
    dup = gate.offer(_frame(a, boot, 2))
    assert (late.accepted, late.reason, dup.accepted, dup.reason) == (False, "stale", False, "stale")
    assert gate.offer(_frame(a, boot, 3)).accepted
    assert gate.refused == {"stale": 2}


def test_the_senders_clock_is_not_looked_at() -> None:
    boot, a = new_id(), new_id()
    gate = FrameGate(boot)
    assert gate.offer(_frame(a, boot, 0, sent_ns=2**62)).accepted
    assert gate.offer(_frame(a, boot, 1, sent_ns=0)).accepted  # a clock that jumped back changes nothing


def test_a_new_session_takes_over_and_the_old_one_is_locked_out() -> None:
    boot, a, b = new_id(), new_id(), new_id()
    gate = FrameGate(boot)
    gate.offer(_frame(a, boot, 500))
    v = gate.offer(_frame(b, boot, 0))  # the operator restarted: its numbering starts again
    assert (v.accepted, v.reason, v.previous_session) == (True, "takeover", a)
    assert gate.offer(_frame(b, boot, 1)).accepted
    old = gate.offer(_frame(a, boot, 501))  # the old session (or a replay of it) never comes back
    assert (old.accepted, old.reason) == (False, "retired_session")
    assert gate.takeovers == 1 and gate.session == b


def test_frames_for_another_robot_run_are_refused() -> None:
    boot, a = new_id(), new_id()
    gate = FrameGate(boot)
    before_restart = gate.offer(_frame(a, new_id(), 0))  # recorded before this robot station started
    unaddressed = gate.offer(_frame(a, "", 0))
    assert (before_restart.reason, unaddressed.reason) == ("other_robot", "no_robot_id")
    assert gate.session == ""

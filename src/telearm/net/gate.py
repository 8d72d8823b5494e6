"""Which arm frames the robot accepts: only the newest frame of the current operator session.

Every robot station run has a random boot id that it announces in its state messages; an operator stamps
each frame with the boot id it heard, so frames recorded before this run (a replay across a restart)
are refused. Within the run:

* a frame of the current session is accepted only if its sequence number is higher than the last one
  accepted (late, duplicated and replayed frames are refused as ``stale``);
* a frame of a new session takes over (an operator that restarted, or a second operator): the old session
  is retired and none of its frames is accepted again, so replaying an earlier session moves nothing;
* the sender's timestamps are never looked at here: the robot's timers run on its own monotonic clock.

A takeover is reported to the caller, which logs it.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field

from telearm.net.messages import ArmFrame

#: How many retired sessions one robot station run remembers (each operator restart retires one).
RETIRED_SESSIONS = 1024


@dataclass
class Verdict:
    accepted: bool
    reason: str = ""  # why a frame was refused, or "takeover" / "first" for an accepted new session
    previous_session: str = ""


@dataclass
class FrameGate:
    """Accepts or refuses arm frames for the robot station whose boot id is ``boot``."""

    boot: str
    session: str = ""
    last_seq: int = -1
    takeovers: int = 0
    refused: Counter[str] = field(default_factory=Counter)
    _retired: deque[str] = field(default_factory=lambda: deque(maxlen=RETIRED_SESSIONS))
    _retired_set: set[str] = field(default_factory=set)

    def offer(self, frame: ArmFrame) -> Verdict:
        if frame.robot != self.boot:
            return self._refuse("other_robot" if frame.robot else "no_robot_id")
        if frame.session == self.session:
            if frame.seq <= self.last_seq:
                return self._refuse("stale")
            self.last_seq = frame.seq
            return Verdict(True)
        if frame.session in self._retired_set:
            return self._refuse("retired_session")
        previous = self.session
        if previous:
            self._retire(previous)
            self.takeovers += 1
        self.session, self.last_seq = frame.session, frame.seq
        return Verdict(True, "takeover" if previous else "first", previous)

    def refuse(self, reason: str) -> None:
        """Count a message refused before it became a frame (undecodable, wrong key, ...)."""
        self.refused[reason] += 1

    def _refuse(self, reason: str) -> Verdict:
        self.refused[reason] += 1
        return Verdict(False, reason)

    def _retire(self, session: str) -> None:
        if len(self._retired) == self._retired.maxlen:
            self._retired_set.discard(self._retired[0])
        self._retired.append(session)
        self._retired_set.add(session)

"""Which arm frames the robot accepts: only the newest frame of the current operator session.

Every robot station run has a random boot id that it announces in its state messages; an operator stamps
each frame with the boot id it heard, so frames recorded before this run (a replay across a restart)
are refused. Within the run:

* a frame of the current session is accepted only if its sequence number is higher than the last one
  accepted (late, duplicated and replayed frames are refused as ``stale``);
* a frame of a new session takes over (an operator that restarted, or a second operator): the old session
  is retired and none of its frames is accepted again, so replaying an earlier session moves nothing;
* a frame that arrived much later than the session's frames usually do is refused as ``late``: its age is
  how much longer it took than the quickest frame of the last ``WINDOW_S`` (the robot's receive time minus
  the sender's monotonic send time, so the two clocks' offset cancels). A link that buffered frames during
  an outage and delivers them in a burst afterwards does not replay seconds-old motion;
* the sender's clock never drives a timer: the robot's hold and rest timers run on its own monotonic clock.

A takeover is reported to the caller, which logs it.
"""

from __future__ import annotations

from collections import Counter, deque
from dataclasses import dataclass, field

from telearm.net.messages import ArmFrame

#: How many retired sessions one robot station run remembers (each operator restart retires one).
RETIRED_SESSIONS = 1024
#: A frame more than this much later than the session's quickest recent frame is refused (s): the same
#: horizon as the robot's hold, so a frame too old to drive it is never applied after a gap.
MAX_AGE_S = 0.2
#: How far back the quickest frame is looked for (s); long enough to span a partition, short enough to
#: follow the clocks' drift and a sender whose clock was stepped.
WINDOW_S = 10.0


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
    _delays: deque[tuple[int, int]] = field(default_factory=deque)  # (receive time, delay), delays increasing

    def offer(self, frame: ArmFrame, received_ns: int) -> Verdict:
        """Accept or refuse ``frame``, received at ``received_ns`` on the robot's monotonic clock."""
        if frame.robot != self.boot:
            return self._refuse("other_robot" if frame.robot else "no_robot_id")
        if frame.session == self.session:
            if frame.seq <= self.last_seq:
                return self._refuse("stale")
            if self._age_ns(received_ns, received_ns - frame.mono_ns) > MAX_AGE_S * 1e9:
                return self._refuse("late")
            self.last_seq = frame.seq
            return Verdict(True)
        if frame.session in self._retired_set:
            return self._refuse("retired_session")
        previous = self.session
        if previous:
            self._retire(previous)
            self.takeovers += 1
        self.session, self.last_seq = frame.session, frame.seq
        self._delays.clear()
        self._age_ns(received_ns, received_ns - frame.mono_ns)
        return Verdict(True, "takeover" if previous else "first", previous)

    def _age_ns(self, now: int, delay: int) -> int:
        """How much longer than the quickest frame of the window this one took (a sliding minimum)."""
        d = self._delays
        while d and d[-1][1] >= delay:
            d.pop()
        d.append((now, delay))
        while d[0][0] < now - WINDOW_S * 1e9:
            d.popleft()
        return delay - d[0][1]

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

"""The robot station: arm frames from the network in, servo commands out, every safety rule enforced here.

The robot station owns the robot file, the servo map and the serial link; an operator only ever sends
angles and confidences, so what reaches a servo is decided here alone: the robot file's limits clamp every
value, its speeds and rest pose are used, and the operator's clock is never trusted for a timer.

Everything runs on the robot's monotonic clock:

* an accepted frame (only ever a newer one of the current session, see :mod:`telearm.net.gate`) is mapped
  onto the servos and handed to the link as it arrives, on Zenoh's receiving thread; the link sends the
  newest it has when the port is free, never a queue of old ones;
* a timer loop wakes every ``tick_s`` and applies the rules that need no frame:
  ``hold_after_s`` without a frame: every servo holds its last command (the operator is gone or the link
  is down); ``rest_after_s`` (the robot file's) after the last confident frame: the servos ease to rest;
* while holding or resting it repeats the command line every ``keepalive_s``, which keeps the controller's
  command watchdog (the serial link switches it on at open) fed while this process lives; if the process
  dies, the controller's watchdog detaches or holds the servos by itself;
* the link paces frames to what the port carries (the newest wins, drops are counted), survives an
  unplugged cable and resends the rest pose on reconnect; the station reports its state to the operator;
* a few times a second it publishes a :class:`~telearm.net.messages.RobotState` for the operator;
* ``on_sent``, when given, is told each command line handed to the link (the targets and servo states it
  carried), on the thread that sent it and under the step lock: it must not block (the live view hands the
  record to a non-blocking pipe), and an error in it is traced, never raised into the servo loop.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import IO, Any, Protocol

import numpy as np

from telearm.net.gate import FrameGate
from telearm.net.messages import ArmFrame, MessageError, RobotState, decode_arm, encode_state, new_id
from telearm.net.transport import arm_key, best_effort_publisher, state_key
from telearm.pipeline import HOLDING, RESTING, TRACKING, Safety
from telearm.protocols import WireProtocol, make_protocol
from telearm.servo import Robot, ServoMap

WAITING = "waiting"

#: Told each command line the station hands to its link: (monotonic time, targets in degrees per servo in the
#: robot file's order, NaN: not sent; each servo's state).
SentHook = Callable[[float, np.ndarray, tuple[str, ...]], None]


class CommandLink(Protocol):
    """What the station writes command lines to (a SerialLink: paced, the newest frame wins)."""

    def write_frame(self, data: bytes) -> None:
        """Offer a frame; one the link cannot carry yet is replaced by the next and counted as dropped."""
        ...

    def finish(self, final: bytes, timeout: float = 2.0) -> bool:
        """Send the final line (the rest pose) and switch the controller's watchdog off; False if it failed."""
        ...


@dataclass(frozen=True)
class StationTiming:
    """The robot station's timers, all on its monotonic clock."""

    hold_after_s: float = 0.1  # no frame for this long: hold (the goal is <= 0.2 s after link loss)
    tick_s: float = 0.01  # the loop wakes at least this often
    keepalive_s: float = 0.1  # repeat the held or rest command this often (feeds the command watchdog)
    state_every_s: float = 0.05  # publish the robot state this often


def rest_line(robot: Robot, protocol: WireProtocol) -> bytes:
    """Every servo to its rest position at the robot file's rest speed: the link's safe state and the end."""
    servo_map = ServoMap(robot, robot.channels)
    speeds = np.full(len(servo_map.ids), robot.rest_speed)
    return protocol.encode(servo_map.commands(servo_map.rest, speeds), robot.checksum)


class RobotStation:
    """Subscribes to arm frames for ``name`` on ``session`` and drives ``link`` with ``robot``'s rules."""

    def __init__(
        self,
        robot: Robot,
        link: CommandLink,
        session: Any,
        name: str = "robot",
        timing: StationTiming | None = None,
        log: Callable[[str], None] = print,
        trace: IO[str] | None = None,
        on_sent: SentHook | None = None,
    ) -> None:
        self.robot = robot
        self.on_sent = on_sent
        self.link = link
        self.name = name
        self.timing = timing or StationTiming()
        self.log = log
        self.trace = trace
        self.boot = new_id()
        self.gate = FrameGate(self.boot)
        self.map = ServoMap(robot, robot.channels)
        self.channels = robot.channels
        self.safety = Safety(self.map, robot.rest_after_s, robot.rest_speed)
        self.protocol = make_protocol(robot.protocol)
        self._columns: dict[tuple[str, ...], np.ndarray] = {}
        self._lock = threading.Lock()
        self._step_lock = threading.Lock()
        self._trace_lock = threading.Lock()
        self._running = True
        self.frames_used = 0
        self.lines_written = 0
        self._last_frame_mono = -np.inf
        self._echo: tuple[ArmFrame, int, int] | None = None
        self._mode = WAITING
        self._states: list[str] = ["idle"] * len(robot.servos)
        self._last_line = b""
        self._last_write = -np.inf
        self._state_seq = 0
        self._link_state = ""
        self._session = session
        self._sub = session.declare_subscriber(arm_key(name), self._on_sample)
        self._pub = best_effort_publisher(session, state_key(name))

    # -- network side (Zenoh's thread) -----------------------------------------------------------------

    def _on_sample(self, sample: Any) -> None:
        mono, wall = time.monotonic_ns(), time.time_ns()
        try:
            frame = decode_arm(sample.payload.to_bytes())
        except MessageError as e:
            with self._lock:
                self.gate.refuse(e.reason)
            return
        with self._lock:
            verdict = self.gate.offer(frame, mono)
        if not verdict.accepted:
            return
        if verdict.reason == "takeover":
            self._event("takeover", session=frame.session, previous=verdict.previous_session)
            self.log(
                f"robot {self.name}: operator session {frame.session[:8]} took over from "
                f"{verdict.previous_session[:8]}"
            )
        elif verdict.reason == "first":
            self._event("session", session=frame.session)
            self.log(f"robot {self.name}: following operator session {frame.session[:8]}")
        # Applied here, on Zenoh's receiving thread, so a frame costs no hand-off to another thread; the
        # step lock keeps it and the loop's timer steps one at a time.
        with self._step_lock:
            if not self._running:
                return
            try:
                self._step_frame(time.monotonic(), frame, mono, wall)
            except (ValueError, IndexError, FloatingPointError) as e:  # never reaches a servo, never stops us
                with self._lock:
                    self.gate.refuse("bad_frame")
                self._event("bad-frame", error=str(e)[:200])

    # -- the loop (the caller's thread) ----------------------------------------------------------------

    def run(self, stop: threading.Event, max_s: float | None = None) -> None:
        """Drive the link until ``stop`` is set (or ``max_s`` passes); always ends with the rest pose."""
        t = self.timing
        end = None if max_s is None else time.monotonic() + max_s
        next_state = 0.0
        try:
            while not stop.is_set() and (end is None or time.monotonic() < end):
                stop.wait(t.tick_s)
                now = time.monotonic()
                with self._step_lock:
                    self._step_without_frame(now)
                self._watch_link()
                if now >= next_state:
                    self._publish_state()
                    next_state = now + t.state_every_s
        finally:
            self.shutdown()

    def _watch_link(self) -> None:
        status = getattr(self.link, "status", None)
        state = str(getattr(status(), "state", "")) if callable(status) else ""
        if state != self._link_state:
            if self._link_state:
                self.log(f"robot {self.name}: serial link {state}")
            self._event("link", state=state, previous=self._link_state)
            self._link_state = state

    def _values(self, frame: ArmFrame) -> tuple[np.ndarray, np.ndarray]:
        """The frame's values and confidences in the robot's channel order (missing channels: untracked)."""
        cols = self._columns.get(frame.channels)
        if cols is None:
            index = {c: i for i, c in enumerate(frame.channels)}
            cols = np.array([index.get(c, -1) for c in self.channels])
            if len(self._columns) < 16:
                self._columns[frame.channels] = cols
        present = cols >= 0
        values = np.where(present, frame.values[np.where(present, cols, 0)], np.nan)
        conf = np.where(present, frame.confidence[np.where(present, cols, 0)], 0.0)
        return values, conf

    def _step_frame(self, now: float, frame: ArmFrame, recv_mono: int, recv_wall: int) -> None:
        self.frames_used += 1
        self._last_frame_mono = now
        self._echo = (frame, recv_mono, recv_wall)
        values, conf = self._values(frame)
        servo_deg, clamped = self.map.apply(values)
        valid = (conf[self.map.columns] > 0) & np.isfinite(servo_deg)
        self.safety.counters.clamped += int(np.sum(clamped & valid))
        self._send(now, servo_deg, valid, "frame", frame)

    def _step_without_frame(self, now: float) -> None:
        if not np.isfinite(self._last_frame_mono) or now - self._last_frame_mono < self.timing.hold_after_s:
            return
        n = len(self.map.ids)
        self._send(now, np.full(n, np.nan), np.zeros(n, dtype=bool), "no-frame", None)

    def _send(
        self, now: float, servo_deg: np.ndarray, valid: np.ndarray, why: str, frame: ArmFrame | None
    ) -> None:
        targets, speeds, states = self.safety.step(now, servo_deg, valid)
        mode = TRACKING if TRACKING in states else RESTING if RESTING in states else HOLDING
        if mode != self._mode:
            since = now - self._last_frame_mono
            self._event("mode", mode=mode, previous=self._mode, since_last_frame_s=since)
            if mode != TRACKING:
                self.log(f"robot {self.name}: {mode} ({since:.3f} s after the last frame)")
            self._mode = mode
        self._states = states
        send = np.isfinite(targets)
        commands = [c for c, s in zip(self.map.commands(targets, speeds), send, strict=True) if s]
        if not commands:
            return
        data = self.protocol.encode(commands, self.robot.checksum)
        if frame is None and data == self._last_line and now - self._last_write < self.timing.keepalive_s:
            return
        self._last_line, self._last_write = data, now
        if self._write(data, why, frame, targets) and self.on_sent is not None:
            try:
                self.on_sent(now, targets, tuple(states))
            except Exception as e:  # an observer's fault must never stop the servos
                self._event("on-sent-failed", error=str(e)[:200])

    def _write(self, data: bytes, why: str, frame: ArmFrame | None = None, targets: Any = None) -> bool:
        try:
            self.link.write_frame(data)
        except ConnectionError as e:  # a closed link; a lost one holds and retries by itself
            self._event("write-failed", error=str(e))
            return False
        self.lines_written += 1
        if self.trace is not None:
            rec: dict[str, Any] = {
                "mono": time.monotonic(),
                "wall_ns": time.time_ns(),
                "line": why,
                "mode": self._mode,
            }
            if frame is not None:
                rec |= {"session": frame.session, "seq": frame.seq, "sent_ns": frame.sent_ns}
                if self._echo is not None:
                    rec["recv_wall_ns"] = self._echo[2]
            if targets is not None:
                rec["targets"] = [None if not np.isfinite(v) else round(float(v), 3) for v in targets]
            self._trace_line(rec)
        return True

    def _event(self, kind: str, **fields: Any) -> None:
        if self.trace is not None:
            self._trace_line({"mono": time.monotonic(), "event": kind} | fields)

    def _trace_line(self, record: dict[str, Any]) -> None:
        assert self.trace is not None
        with self._trace_lock:  # two threads write here: Zenoh's (frames) and the loop's (timers, state)
            self.trace.write(json.dumps(record) + "\n")

    def state(self) -> RobotState:
        """What the station is doing now, as the operator sees it."""
        now_mono, now_wall = time.monotonic_ns(), time.time_ns()
        echo_seq, echo_sent, held, one_way = -1, 0, 0, float("nan")
        if self._echo is not None:
            frame, recv_mono, recv_wall = self._echo
            echo_seq, echo_sent, held = frame.seq, frame.sent_ns, now_mono - recv_mono
            one_way = (recv_wall - frame.sent_ns) / 1e6
        with self._lock:
            dropped = dict(self.gate.refused)
            session = self.gate.session
        status = getattr(self.link, "status", None)
        snapshot = status() if callable(status) else None
        line = getattr(snapshot, "line", None)
        link_state = line() if callable(line) else ""
        self._state_seq += 1
        return RobotState(
            robot=self.boot,
            seq=self._state_seq,
            sent_ns=now_wall,
            session=session,
            mode=self._mode,
            echo_seq=echo_seq,
            echo_sent_ns=echo_sent,
            held_ns=held,
            one_way_ms=one_way,
            servo_ids=tuple(int(i) for i in self.map.ids),
            targets=tuple(float(v) for v in self.safety.last_target),
            servo_states=tuple(self._states),
            dropped=dropped,
            link=link_state[:64],
            replies=dict(getattr(self.link, "counts", {})),
            link_drops=int(getattr(self.link, "frames_dropped", 0) or 0),
        )

    def _publish_state(self) -> None:
        try:
            self._pub.put(encode_state(self.state()))
        except Exception as e:  # a network hiccup must never stop the servo loop
            self._event("state-failed", error=str(e)[:200])

    def shutdown(self) -> None:
        """Every servo that was ever commanded eases to rest; stop listening."""
        with self._step_lock:
            self._running = False
        with contextlib.suppress(Exception):
            self._sub.undeclare()
        if np.any(np.isfinite(self.safety.last_target)):
            sent = self.link.finish(rest_line(self.robot, self.protocol))
            self._event("shutdown", rest_sent=sent)
            self._mode = RESTING
        self._publish_state()
        with self._lock:
            refused = dict(self.gate.refused)
        self._event(
            "summary", frames_used=self.frames_used, refused=refused,
            takeovers=self.gate.takeovers, clamped=self.safety.counters.clamped, lines=self.lines_written,
        )  # fmt: skip

"""The operator station: skeletons in, the operator's arm state out to the robot, the robot's state back.

It runs the operator's half of the pipeline (the vectorizer, an optional joint smoother and the angle
filter) on each skeleton and publishes the result as an :class:`~telearm.net.messages.ArmFrame`. It knows
nothing about servos: the robot station maps, limits and times everything. Each run is a new session
(random id) numbered from 0; frames are stamped with the robot's boot id once the robot has been heard,
and are not sent before (the robot would refuse them).

From the robot's state messages it derives the round trip (the operator's clock at the echo, minus the
echoed frame's send time, minus the time the robot held it) and shows the robot's mode, drops, link and
replies in its status line.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from telearm.filters.base import Filter, JointSmoother
from telearm.net.messages import ArmFrame, MessageError, RobotState, decode_state, encode_arm, new_id
from telearm.net.transport import arm_key, best_effort_publisher, state_key
from telearm.skeleton import Skeleton
from telearm.vectorize.base import Vectorizer


class ArmTracker:
    """The operator's half of the pipeline: skeleton -> angles -> filtered angles, never raising on bad data."""

    def __init__(
        self, vectorizer: Vectorizer, filter_: Filter, joint_smoother: JointSmoother | None = None
    ) -> None:
        self.vectorizer = vectorizer
        self.filter = filter_
        self.joint_smoother = joint_smoother
        self.channels: tuple[str, ...] = tuple(vectorizer.channels)
        self.bad_frames = 0
        self._nan = np.full(len(self.channels), np.nan)
        self._zero = np.zeros(len(self.channels))

    def step(self, skeleton: Skeleton) -> tuple[np.ndarray, np.ndarray]:
        """(filtered values, confidences) of one skeleton; an unusable frame is untracked (NaN, 0)."""
        try:
            if self.joint_smoother is not None:
                skeleton = self.joint_smoother.step(skeleton)
            values, conf = self.vectorizer.compute(skeleton.positions, skeleton.confidence, skeleton.joint_set)
            filtered = self.filter.step(skeleton.timestamp, values, conf)
        except (ValueError, FloatingPointError, IndexError, KeyError):
            self.bad_frames += 1
            return self._nan, self._zero
        return np.asarray(filtered, dtype=np.float64), np.asarray(conf, dtype=np.float64)


@dataclass
class LinkFigures:
    """What the operator knows about the link and the robot, updated from each robot state."""

    robot: RobotState | None = None
    robot_boot: str = ""
    rtt_ms: list[float] = field(default_factory=list)
    states_received: int = 0
    bad_states: int = 0
    last_state_mono: float = float("-inf")

    def recent_rtt_ms(self) -> float:
        return float(np.median(self.rtt_ms[-30:])) if self.rtt_ms else float("nan")


@dataclass
class OperatorSummary:
    frames: int = 0
    sent: int = 0
    waiting: int = 0  # frames not sent because no robot had been heard yet
    interrupted: bool = False


class OperatorStation:
    """Publishes the operator's arm state for the robot called ``name`` on ``session``."""

    def __init__(self, session: Any, tracker: ArmTracker, name: str = "robot", log: Callable[[str], None] = print):
        self.tracker = tracker
        self.name = name
        self.log = log
        self.session_id = new_id()
        self.seq = 0
        self.last_arrival_ns = 0  # wall clock when the newest skeleton reached the station
        self.figures = LinkFigures()
        self._lock = threading.Lock()
        self._heard = threading.Event()
        self._pub = best_effort_publisher(session, arm_key(name))
        self._sub = session.declare_subscriber(state_key(name), self._on_state)

    def _on_state(self, sample: Any) -> None:
        now_wall = time.time_ns()
        try:
            st = decode_state(sample.payload.to_bytes())
        except MessageError:
            with self._lock:
                self.figures.bad_states += 1
            return
        with self._lock:
            f = self.figures
            if st.robot != f.robot_boot:
                if f.robot_boot:
                    self.log(f"operator: robot {self.name} restarted (boot {st.robot[:8]})")
                f.robot_boot = st.robot
            f.robot = st
            f.states_received += 1
            f.last_state_mono = time.monotonic()
            if st.session == self.session_id and st.echo_seq >= 0 and st.echo_sent_ns:
                rtt = (now_wall - st.echo_sent_ns - st.held_ns) / 1e6
                if 0.0 <= rtt < 60_000.0:
                    f.rtt_ms.append(rtt)
                    del f.rtt_ms[:-1000]
        self._heard.set()

    def wait_for_robot(self, timeout_s: float) -> bool:
        """True once a robot state has been heard (within ``timeout_s``)."""
        return self._heard.wait(timeout_s)

    def publish(self, skeleton: Skeleton) -> ArmFrame | None:
        """Track one skeleton and send it; None when no robot has been heard yet (nothing sent)."""
        self.last_arrival_ns = time.time_ns()
        values, conf = self.tracker.step(skeleton)
        with self._lock:
            boot = self.figures.robot_boot
        if not boot:
            return None
        frame = ArmFrame(
            self.session_id, boot, self.seq, time.time_ns(), float(skeleton.timestamp), self.tracker.channels,
            values, conf, time.monotonic_ns(),
        )  # fmt: skip
        self._pub.put(encode_arm(frame))
        self.seq += 1
        return frame

    def run(
        self,
        frames: Iterable[Skeleton],
        on_frame: Callable[[ArmFrame | None, OperatorSummary], None] | None = None,
        stop: threading.Event | None = None,
    ) -> OperatorSummary:
        summary = OperatorSummary()
        try:
            for sk in frames:
                if stop is not None and stop.is_set():
                    break
                frame = self.publish(sk)
                summary.frames += 1
                if frame is None:
                    summary.waiting += 1
                else:
                    summary.sent += 1
                if on_frame is not None:
                    on_frame(frame, summary)
        except KeyboardInterrupt:
            summary.interrupted = True
        return summary

    def close(self) -> None:
        for entity in (self._sub, self._pub):
            with contextlib.suppress(Exception):
                entity.undeclare()

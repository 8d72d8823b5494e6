"""The pipeline: skeleton -> angles -> filtered angles -> servo commands -> bytes, and the safety rules.

An optional joint stage smooths the skeleton before the vectorizer (the Kinect SDK's way, ``--joint-filter``);
the raw angles reported are always those of the unsmoothed skeleton, so "raw vs filtered" shows both stages.

This is the one module that knows every stage. It runs them two ways that give the same numbers:
``process`` one frame at a time (live), and ``run_batch`` on a whole recording (evaluation, ``telearm
angles``), where the vectorizer, the servo map, the safety rules and the protocol's lines run vectorised over
time and only the recursive filters step.

Safety, per servo, owned here and nowhere else:

* a servo whose angle is unconfident this frame (missing joints, NaN, a filter with no estimate) holds its
  last command; a servo never commanded is not sent at all (controllers keep it detached);
* a servo without a confident angle for ``rest_after_s`` seconds eases to its rest position at
  ``rest_speed`` degrees per second; it rejoins as soon as its angle is confident again;
* a value outside the servo's limits is clamped and counted, never sent as it is;
* a frame that cannot be processed at all (a stage raised) is counted and treated as "nothing confident":
  it never crashes the loop and never reaches a servo.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from telearm.angles import Angles, AngleSequence
from telearm.filters.base import Filter, JointSmoother
from telearm.protocols import WireProtocol, make_protocol
from telearm.servo import Robot, ServoMap
from telearm.servo_command import ServoCommand
from telearm.skeleton import Skeleton, SkeletonSequence
from telearm.vectorize.base import Vectorizer

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Servo states, per frame: following the operator, holding its last command, easing to rest, never sent.
TRACKING, HOLDING, RESTING, IDLE = "tracking", "holding", "resting", "idle"
#: The states in the order of their codes (``Safety.step_chunk``).
STATES: tuple[str, ...] = (TRACKING, HOLDING, RESTING, IDLE)
_TRACKING_CODE, _HOLDING_CODE, _RESTING_CODE, _IDLE_CODE = range(len(STATES))
_STATE_NAMES = np.array(STATES, dtype=object)


@dataclass
class SafetyCounters:
    frames: int = 0
    bad_frames: int = 0
    clamped: int = 0
    held: int = 0
    rested: int = 0
    #: arm joints the retargeter's tracking gate rejected (tracking failures kept from the servos)
    rejected: int = 0
    #: arm-frames whose pose the robot could not reach (the nearest reachable pose was sent)
    unreachable: int = 0


class Safety:
    """Decides, per servo and frame, what is actually sent (see the module docstring).

    Live takes them a frame at a time on Python floats (``step_frame``: on eight servos numpy's per-call cost
    would be most of the work); batch a chunk at a time as array operations (``step_chunk``), which tests
    hold equal to ``step_frame`` frame by frame."""

    def __init__(self, servo_map: ServoMap, rest_after_s: float, rest_speed: float) -> None:
        self.map = servo_map
        self.rest_after_s = rest_after_s
        self.rest_speed = rest_speed
        n = len(servo_map.ids)
        self._last_target = [math.nan] * n
        self._last_valid_t = [-math.inf] * n
        self._speeds: list[float] = servo_map.speeds.tolist()
        self._rest: list[float] = servo_map.rest.tolist()
        self.counters = SafetyCounters()

    @property
    def last_target(self) -> FloatArray:
        """The last frame's targets per servo (NaN: never sent)."""
        return np.array(self._last_target, dtype=np.float64)

    @property
    def last_valid_t(self) -> FloatArray:
        """When each servo last had a confident angle (-inf: never)."""
        return np.array(self._last_valid_t, dtype=np.float64)

    def step(self, t: float, servo_deg: FloatArray, valid: BoolArray) -> tuple[FloatArray, FloatArray, list[str]]:
        """Targets (NaN: send nothing), speeds, and each servo's state, for one frame at time ``t``."""
        targets, speeds, states = self.step_frame(
            float(t), np.asarray(servo_deg, dtype=np.float64).tolist(), np.asarray(valid, dtype=bool).tolist()
        )
        return np.array(targets, dtype=np.float64), np.array(speeds, dtype=np.float64), states

    def step_frame(
        self, t: float, servo_deg: list[float], valid: list[bool]
    ) -> tuple[list[float], list[float], list[str]]:
        """``step`` on Python floats: targets (NaN: send nothing), speeds and states, per servo."""
        c = self.counters
        c.frames += 1
        last_valid_t, rest_after_s = self._last_valid_t, self.rest_after_s
        prev = self._last_target
        targets: list[float] = []
        speeds: list[float] = []
        states: list[str] = []
        held = rested = 0
        for k, ok in enumerate(valid):
            if ok:
                last_valid_t[k] = t
                targets.append(servo_deg[k])
                speeds.append(self._speeds[k])
                states.append(TRACKING)
                continue
            seen = last_valid_t[k]
            # Only a servo that was commanded before eases to rest; one never commanded stays untouched (detached).
            if math.isfinite(seen) and t - seen >= rest_after_s:
                targets.append(self._rest[k])
                speeds.append(self.rest_speed)
                states.append(RESTING)
                rested += 1
                continue
            target = prev[k]
            targets.append(target)
            speeds.append(self._speeds[k])
            if math.isfinite(target):
                states.append(HOLDING)
                held += 1
            else:
                states.append(IDLE)
        self._last_target = targets
        c.held += held
        c.rested += rested
        return targets, speeds, states

    def step_chunk(
        self, t: FloatArray, servo_deg: FloatArray, valid: BoolArray
    ) -> tuple[FloatArray, FloatArray, NDArray[np.int8]]:
        """``step_frame`` on every frame of a chunk at once: targets and speeds (T, S) and each servo's state as
        an index into :data:`STATES`. The rules pick values, they compute none (but ``t - seen``), so the
        recursion is a forward fill: a servo's last confident time is that of its last valid frame, and a held
        target is the target of the last frame that did not hold (tracking or resting), or the last chunk's.
        tests/test_frame_paths.py holds it equal to ``step_frame`` frame by frame."""
        t = np.asarray(t, dtype=np.float64)
        deg = np.asarray(servo_deg, dtype=np.float64)
        ok = np.asarray(valid, dtype=bool)
        n, s = deg.shape
        rows = np.arange(n)[:, None]
        cols = np.arange(s)[None, :]
        last_valid = np.maximum.accumulate(np.where(ok, rows, -1), axis=0)
        seen = np.where(last_valid >= 0, t[np.maximum(last_valid, 0)], np.array(self._last_valid_t))
        with np.errstate(invalid="ignore"):
            resting = ~ok & np.isfinite(seen) & (t[:, None] - seen >= self.rest_after_s)
        rest = np.array(self._rest)
        chosen = np.where(ok, deg, rest)  # what a frame that does not hold sends
        last_set = np.maximum.accumulate(np.where(ok | resting, rows, -1), axis=0)
        targets = np.where(last_set >= 0, chosen[np.maximum(last_set, 0), cols], np.array(self._last_target))
        speeds = np.where(resting, self.rest_speed, np.array(self._speeds))
        holding = ~ok & ~resting & np.isfinite(targets)
        states = np.full((n, s), _IDLE_CODE, dtype=np.int8)
        states[holding] = _HOLDING_CODE
        states[resting] = _RESTING_CODE
        states[ok] = _TRACKING_CODE
        if n:
            self._last_target = targets[-1].tolist()
            self._last_valid_t = seen[-1].tolist()
        c = self.counters
        c.frames += n
        c.held += int(holding.sum())
        c.rested += int(resting.sum())
        return targets, speeds, states

    def rest_commands(self) -> list[ServoCommand]:
        """Every servo to its rest position at the rest speed: what Ctrl-C and shutdown send."""
        return self.map.commands(self.map.rest, np.full(len(self.map.ids), self.rest_speed))


class FrameResult(NamedTuple):
    """Everything one frame produced, for status lines, recordings and tests (immutable; a named tuple, as a
    frozen dataclass's ``__init__`` costs several microseconds a frame on the live path)."""

    timestamp: float
    raw: Angles
    filtered: FloatArray
    servo: FloatArray  # what was sent per servo (NaN: nothing)
    commands: tuple[ServoCommand, ...]
    data: bytes
    states: tuple[str, ...]
    clamped: int
    rejected: int = 0
    unreachable: int = 0


@dataclass
class BatchResult:
    """A whole recording through the pipeline: per-frame arrays, commands and bytes."""

    raw: AngleSequence
    filtered: AngleSequence
    servo: FloatArray  # (T, S) degrees sent (NaN: nothing sent)
    speeds: FloatArray  # (T, S)
    states: list[tuple[str, ...]]
    data: list[bytes]
    counters: SafetyCounters
    servo_ids: tuple[int, ...] = field(default_factory=tuple)
    #: per frame: joints rejected by the tracking gate, arms out of reach (zeros for the paper's VA)
    rejected: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    unreachable: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: everything the vectorizer counted per frame (``Vectorizer.events_per_frame``), e.g. ``unreachable.left``
    events: dict[str, NDArray[np.int64]] = field(default_factory=dict)


class Pipeline:
    """Wires a vectorizer, a filter and a robot's servo map; applies the safety rules; encodes the bytes."""

    def __init__(
        self,
        vectorizer: Vectorizer,
        filter_: Filter,
        robot: Robot,
        protocol: WireProtocol | None = None,
        joint_smoother: JointSmoother | None = None,
    ) -> None:
        self.joint_smoother = joint_smoother  # before the vectorizer, on joint positions (Kinect SDK style)
        self.vectorizer = vectorizer
        self.filter = filter_
        self.robot = robot
        self.map = ServoMap(robot, vectorizer.channels)
        self.safety = Safety(self.map, robot.rest_after_s, robot.rest_speed)
        self.protocol = make_protocol(robot.protocol, robot.model) if protocol is None else protocol
        self._encode = self.protocol.encode
        self._map_columns: list[int] = self.map.columns.tolist()
        self._id_list: list[int] = self.map.ids.tolist()
        self._nan_angles = np.full(len(vectorizer.channels), np.nan)
        self._zero_conf = np.zeros(len(vectorizer.channels))

    @property
    def causal(self) -> bool:
        """Whether every stage can run frame by frame (a live run needs it): no offline smoother anywhere."""
        return self.filter.causal and bool(getattr(self.vectorizer, "causal", True))

    def reset(self) -> None:
        self.filter.reset()
        self.vectorizer.reset()
        if self.joint_smoother is not None:
            self.joint_smoother.reset()
        self.safety = Safety(self.map, self.robot.rest_after_s, self.robot.rest_speed)

    # -- one frame -------------------------------------------------------------------------------------

    def process(self, skeleton: Skeleton) -> FrameResult:
        """One live frame. Never raises on bad data: a frame that breaks a stage counts as untracked."""
        t = skeleton.timestamp
        events: dict[str, int] = {}
        try:
            if self.vectorizer.stateful:  # one call a frame, in order: raw = what the filter sees
                src = skeleton if self.joint_smoother is None else self.joint_smoother.step(skeleton)
                values, conf = self.vectorizer.frame_values(src)
                inp = values
                events = self.vectorizer.events()
            else:
                values, conf = self.vectorizer.compute(skeleton.positions, skeleton.confidence, skeleton.joint_set)
                if self.joint_smoother is not None:  # the raw angles stay what is reported; the filter sees these
                    smooth = self.joint_smoother.step(skeleton)
                    inp, conf = self.vectorizer.compute(smooth.positions, smooth.confidence, smooth.joint_set)
                else:
                    inp = values
            filtered = self.filter.step(t, inp, conf)
        except (ValueError, FloatingPointError, IndexError, KeyError):
            self.safety.counters.bad_frames += 1
            values, conf, filtered = self._nan_angles, self._zero_conf, self._nan_angles
        rejected, unreachable = events.get("rejected", 0), events.get("unreachable", 0)
        self.safety.counters.rejected += rejected
        self.safety.counters.unreachable += unreachable
        return self._finish(t, values, conf, filtered, rejected, unreachable)

    def _finish(
        self, t: float, values: FloatArray, conf: FloatArray, filtered: FloatArray, rejected: int = 0,
        unreachable: int = 0,
    ) -> FrameResult:  # fmt: skip
        """Map, safety, commands and bytes of one frame, on Python floats (the same kernels as ``run_batch``)."""
        servo_deg, clamped = self.map.apply_frame(filtered.tolist())
        c = conf.tolist()
        isfinite = math.isfinite
        valid = [c[col] > 0 and isfinite(v) for col, v in zip(self._map_columns, servo_deg, strict=True)]
        n_clamped = sum([a and b for a, b in zip(clamped, valid, strict=True)])
        self.safety.counters.clamped += n_clamped
        targets, speeds, states = self.safety.step_frame(t, servo_deg, valid)
        commands = tuple(self.map.commands_frame(targets, speeds, only_finite=True))
        data = self._encode(commands, self.robot.checksum) if commands else b""
        return FrameResult(
            t, Angles(t, values, conf, self.vectorizer.channels), filtered, np.array(targets), commands, data,
            tuple(states), n_clamped, rejected, unreachable,
        )  # fmt: skip

    def shutdown_bytes(self) -> bytes:
        """The line that brings every servo to rest at a safe speed (Ctrl-C, end of a run)."""
        return self._encode(self.safety.rest_commands(), self.robot.checksum)

    # -- a whole recording -----------------------------------------------------------------------------

    def run_batch(self, seq: SkeletonSequence) -> BatchResult:
        """The same computation as ``process`` frame by frame, vectorised where the stages allow."""
        self.reset()
        return self._run_chunk(seq, fresh=True)

    def run_chunks(self, chunks: Iterable[SkeletonSequence]) -> Iterator[BatchResult]:
        """A recording given as consecutive chunks, one result per chunk: the same numbers and bytes as
        ``run_batch`` on the whole, while memory follows the chunk, not the recording. The safety counters
        accumulate over the chunks. Every stage must be causal (an offline smoother needs the whole)."""
        if not self.causal:
            raise ValueError("an offline smoother needs the whole recording: use run_batch, not chunks")
        self.reset()
        fresh = True
        for seq in chunks:
            yield self._run_chunk(seq, fresh=fresh)
            fresh = False

    def _run_chunk(self, seq: SkeletonSequence, *, fresh: bool) -> BatchResult:
        """``run_batch``'s body on frames that follow the last call's (``fresh=False``) or start afresh."""
        js = self.joint_smoother
        zeros = np.zeros(len(seq), dtype=np.int64)
        if self.vectorizer.stateful:  # as in process: the vectorizer sees the joint stage's output, once
            raw = self.vectorizer.sequence(seq if js is None else js.run(seq, fresh=fresh), fresh=fresh)
            events = self.vectorizer.events_per_frame()
            filtered = self.filter.run(raw, fresh=fresh)
        else:
            raw = self.vectorizer.sequence(seq)
            events = {}
            smooth = raw if js is None else self.vectorizer.sequence(js.run(seq, fresh=fresh))
            filtered = self.filter.run(smooth, fresh=fresh)
        rejected, unreachable = events.get("rejected", zeros), events.get("unreachable", zeros)
        self.safety.counters.rejected += int(rejected.sum())
        self.safety.counters.unreachable += int(unreachable.sum())
        servo_deg, clamped = self.map.apply(filtered.values)
        valid = (raw.confidence[:, self.map.columns] > 0) & np.isfinite(servo_deg)
        self.safety.counters.clamped += int(np.sum(clamped & valid))
        sent, speeds, codes = self.safety.step_chunk(seq.timestamps, servo_deg, valid)
        states = list(map(tuple, _STATE_NAMES[codes].tolist()))
        return BatchResult(
            raw, filtered, sent, speeds, states, self._encode_chunk(sent, speeds), self.safety.counters,
            tuple(int(i) for i in self.map.ids), rejected, unreachable, events,
        )  # fmt: skip

    def _encode_chunk(self, sent: FloatArray, speeds: FloatArray) -> list[bytes]:
        """Each frame's bytes: the protocol's own table encoder where it has one (a stateless protocol: every
        frame at once), else commands and ``encode`` frame by frame (a stateful one, or a frame it refuses)."""
        table = getattr(self.protocol, "encode_table", None)
        if table is not None:
            lines = table(self._id_list, sent, speeds, self.robot.checksum)
            if lines is not None:
                return [line.encode("ascii") for line in lines]
        data: list[bytes] = []
        commands, encode = self.map.commands_frame, self._encode
        for targets, spd in zip(sent.tolist(), speeds.tolist(), strict=True):
            cmds = commands(targets, spd, only_finite=True)
            data.append(encode(cmds, self.robot.checksum) if cmds else b"")
        return data


# -- the real-time loop ----------------------------------------------------------------------------------


class ByteSink(Protocol):
    """Anything the loop can write command lines to (a SerialLink, or a list in tests).

    A sink may also have ``write_frame(data)`` (frames the link may drop for a newer one, see
    :class:`~telearm.links.serial_link.SerialLink`) and ``finish(final) -> bool`` (the rest pose, written
    before anything still waiting, and the controller's command watchdog switched off); the loop uses them
    when they are there.
    """

    def write(self, data: bytes) -> None: ...


@dataclass
class LiveSummary:
    """What a live run did: frame counts, per-frame cost, bytes on the wire, and the safety counters."""

    frames: int = 0
    tracked_frames: int = 0
    bytes_sent: int = 0
    cost_s: list[float] = field(default_factory=list)
    counters: SafetyCounters = field(default_factory=SafetyCounters)
    interrupted: bool = False
    first_t: float = float("nan")
    last_t: float = float("nan")
    min_servo: FloatArray | None = None
    max_servo: FloatArray | None = None
    rest_sent: bool = False  # the rest pose reached the link at the end (False: the link was down)


def run_live(
    pipeline: Pipeline,
    frames: Iterable[Skeleton],
    link: ByteSink,
    on_frame: Callable[[FrameResult, LiveSummary], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> LiveSummary:
    """Drive ``link`` from ``frames`` until they end or Ctrl-C (or SIGTERM, see :mod:`telearm.shutdown`);
    always finish by sending the rest pose.

    The per-frame cost recorded is from the skeleton's arrival to its bytes being handed to the link.
    """
    summary = LiveSummary()
    send: Callable[[bytes], None] = getattr(link, "write_frame", None) or link.write
    try:
        for sk in frames:
            start = clock()
            result = pipeline.process(sk)
            if result.data:
                send(result.data)
                summary.bytes_sent += len(result.data)
            summary.cost_s.append(clock() - start)
            summary.frames += 1
            if np.isnan(summary.first_t):
                summary.first_t = result.timestamp
            summary.last_t = result.timestamp
            if any(s == TRACKING for s in result.states):
                summary.tracked_frames += 1
            sent = result.servo
            if np.any(np.isfinite(sent)):
                lo = sent if summary.min_servo is None else np.fmin(summary.min_servo, sent)
                hi = sent if summary.max_servo is None else np.fmax(summary.max_servo, sent)
                summary.min_servo, summary.max_servo = lo, hi
            if on_frame is not None:
                on_frame(result, summary)
    except KeyboardInterrupt:
        summary.interrupted = True
    finally:
        rest = pipeline.shutdown_bytes()
        finish: Callable[[bytes], bool] | None = getattr(link, "finish", None)
        if finish is not None:
            summary.rest_sent = bool(finish(rest))
        else:
            link.write(rest)
            summary.rest_sent = True
        summary.bytes_sent += len(rest)
        summary.counters = pipeline.safety.counters
    return summary

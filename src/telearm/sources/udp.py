"""Skeleton frames from any tracker over UDP, as JSON datagrams (schema v1, docs/formats.md).

A local tracker (a Kinect SDK bridge, a ZED or OptiTrack tool) drives the robot by sending one datagram per
frame to 127.0.0.1. The receiver never trusts the sender: a datagram that is too large, not JSON, has a
duplicate key, another schema version, unknown joints, non-finite or out-of-range numbers, or a time that
goes back or leaps ahead is counted by reason in :attr:`UdpSource.dropped` and dropped; the loop goes on.

Time: the sender's ``t`` only orders frames and spaces them. Every frame is re-stamped on the receiver's
monotonic clock (the sender's steps, at most 20 ms behind the receiver's now and never ahead of it), so a
hostile or broken clock cannot freeze the pipeline's hold/rest timers. A sender whose clock restarts (a
tracker run twice) or jumps is resynchronised after a few consistent frames, counted in
:attr:`UdpSource.resyncs` and logged.

Load: each time the consumer asks for a frame the source empties the socket and decodes only the newest
datagrams, so a flood never leaves the servos on stale frames; the skipped ones count as ``superseded``.

When nothing arrives for ``timeout`` seconds the source yields an *untracked* frame (every joint missing),
then one every ``idle_period``, so the pipeline's safety rules see the loss, hold, and rest on time.
"""

from __future__ import annotations

import ipaddress
import json
import logging
import math
import selectors
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np

from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, Skeleton
from telearm.strict_json import StrictJsonError, loads_object

log = logging.getLogger(__name__)

#: The schema version this module reads and writes.
SCHEMA_VERSION = 1
#: Largest datagram accepted (bytes). A full 25-joint frame is about 2 KB; IPv4 carries at most 65 507 bytes.
MAX_DATAGRAM = 64 * 1024
#: Largest |t| accepted (seconds): covers a sender's monotonic clock and Unix time for centuries.
MAX_TIME = 1e10
#: Largest |coordinate| accepted (metres): far beyond any tracker's range, small enough to stay finite in the VA.
MAX_COORDINATE = 1e4
#: Datagrams read per wake-up at most (bounds the work of one frame under a flood).
MAX_DRAIN = 4096

_INDEX = {name: i for i, name in enumerate(CANONICAL_JOINTS)}
_LOOPBACK_NAMES = {"localhost", "ip6-localhost", "ip6-loopback"}


class FrameError(ValueError):
    """A datagram that is not a valid v1 frame; ``reason`` is the counter it is filed under."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


def _number(v: Any, what: str, bound: float) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise FrameError("bad_value", f"{what} is not a number: {v!r}"[:120])
    try:
        f = float(v)
    except OverflowError:  # an integer literal beyond any float
        raise FrameError("non_finite", f"{what} overflows a float") from None
    if not math.isfinite(f):
        raise FrameError("non_finite", f"{what} = {v!r}"[:120])
    if abs(f) > bound:
        raise FrameError("bad_time" if what == "t" else "bad_value", f"{what} = {f!r} outside +-{bound:g}")
    return f


def decode_frame(data: bytes, max_bytes: int = MAX_DATAGRAM) -> Skeleton:
    """One datagram to a :class:`Skeleton` on the canonical joint set (the sender's ``t``), or :class:`FrameError`.

    Joints not in the datagram are missing (NaN, confidence 0).
    """
    try:
        msg = loads_object(data, max_bytes)
    except StrictJsonError as e:
        raise FrameError(e.reason, e.detail) from None
    if msg.get("v") != SCHEMA_VERSION or isinstance(msg.get("v"), bool):
        raise FrameError("bad_version", f"v = {msg.get('v')!r}, expected {SCHEMA_VERSION}"[:120])
    if "t" not in msg:
        raise FrameError("bad_time", "no 't'")
    t = _number(msg["t"], "t", MAX_TIME)
    joints = msg.get("joints")
    if not isinstance(joints, dict):
        raise FrameError("bad_joints", "'joints' is not an object")
    pos = np.full((len(CANONICAL_JOINTS), 3), np.nan)
    conf = np.zeros(len(CANONICAL_JOINTS))
    for name, value in joints.items():
        k = _INDEX.get(name)
        if k is None:
            raise FrameError("unknown_joint", repr(name)[:80])
        if not isinstance(value, list) or len(value) not in (3, 4):
            raise FrameError("bad_value", f"{name} is not [x, y, z] or [x, y, z, confidence]")
        xyz = [_number(v, name, MAX_COORDINATE) for v in value]
        c = xyz[3] if len(xyz) == 4 else 1.0
        if not 0.0 <= c <= 1.0:
            raise FrameError("bad_value", f"{name} confidence {c} outside [0, 1]")
        pos[k] = xyz[:3]
        conf[k] = c
    return Skeleton(t, pos, conf, CANONICAL)


def encode_frame(skeleton: Skeleton) -> bytes:
    """A :class:`Skeleton` (any joint set) to a v1 datagram; joints with non-finite positions are left out.

    Floats are written with ``repr`` precision, so a decoded frame is bit-identical to the sent one.
    """
    joints: dict[str, list[float]] = {}
    js = skeleton.joint_set
    for name in CANONICAL_JOINTS:
        if not js.has(name):
            continue
        i = js.index(name)
        p = skeleton.positions[i]
        if np.all(np.isfinite(p)):
            joints[name] = [float(p[0]), float(p[1]), float(p[2]), float(skeleton.confidence[i])]
    msg = {"v": SCHEMA_VERSION, "t": float(skeleton.timestamp), "joints": joints}
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode("utf-8")


def parse_address(spec: str) -> tuple[str, int]:
    """``udp://host:port`` or ``host:port`` to (host, port); no host means 127.0.0.1 (this machine only)."""
    rest = spec.removeprefix("udp://")
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"expected udp://host:port with a port 0..65535, got {spec!r}")
    return host.strip("[]") or "127.0.0.1", int(port)


def is_loopback(host: str) -> bool:
    """True when ``host`` only accepts datagrams from this machine."""
    if host.lower() in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def warn_if_exposed(host: str) -> bool:
    """Log a warning (and return True) when binding ``host`` lets other machines drive the servos."""
    if is_loopback(host):
        return False
    log.warning(
        "UDP source bound to %s: any machine that can reach this port can move the servos (no authentication); "
        "bind 127.0.0.1 for a local tracker, use `telearm robot` for a remote operator",
        host,
    )
    return True


class SenderClock:
    """Places a sender's frame times on the receiver's monotonic clock, and notices restarts and leaps.

    A frame belongs to the current sender session when its ``t`` moved forward, and by at most ``max_leap``
    seconds more than the receiver's clock did since the session's last frame. Its local time advances by
    the sender's step (so network jitter does not reach the filter) but stays within ``max_lag`` seconds
    before the receiver's now and never after it (so the hold/rest timers measure real time). A frame
    outside the session is dropped; once ``confirm`` such frames in a row agree with each other (a
    restarted sender, a clock that was reset) and none of the current session came between, the session
    restarts on them.
    """

    def __init__(self, max_leap: float = 1.0, confirm: int = 3, max_lag: float = 0.02) -> None:
        self.max_leap = max_leap
        self.max_lag = max_lag
        self.confirm = confirm
        self.resyncs = 0
        self.sender_t: float | None = None  # the sender's t of the newest accepted frame
        self._now = -math.inf  # receiver time of that frame
        self.local_t = -math.inf  # the newest local time handed out
        self._candidate: tuple[float, float, int] | None = None  # (sender t, receiver time, frames in a row)

    def _follows(self, t: float, now: float, prev_t: float, prev_now: float) -> bool:
        step = t - prev_t
        return step > 0 and step - (now - prev_now) <= self.max_leap

    def _next_local(self, wanted: float) -> float:
        # Strictly increasing, so every stage downstream sees time move forward.
        self.local_t = max(wanted, math.nextafter(self.local_t, math.inf) + 1e-9)
        return self.local_t

    def place(self, t: float, now: float, newest: bool = True) -> float:
        """The local time of a frame the sender stamped ``t``, received at ``now``; FrameError if dropped.

        ``newest=False`` (an older datagram of the same wake-up) only joins the current session: frames
        fed out of their order must not count towards a resynchronisation.
        """
        if self.sender_t is None:
            return self._start(t, now)
        if self._follows(t, now, self.sender_t, self._now):
            self._candidate = None
            local = min(max(self.local_t + (t - self.sender_t), now - self.max_lag), now)
            self.sender_t, self._now = t, now
            return self._next_local(local)
        if not newest:
            raise FrameError("out_of_order" if t <= self.sender_t else "time_leap", f"t = {t!r}")
        c = self._candidate
        if c is not None and self._follows(t, now, c[0], c[1]):
            self._candidate = (t, now, c[2] + 1)
        else:
            self._candidate = (t, now, 1)
        if self._candidate[2] >= self.confirm:
            old = self.sender_t
            self.resyncs += 1
            log.warning(
                "UDP sender clock went from t=%.6g to t=%.6g (restarted or reset): resynchronised after %d frames",
                old, t, self.confirm,
            )  # fmt: skip
            return self._start(t, now)
        if t <= self.sender_t:
            raise FrameError("out_of_order", f"t = {t!r} after {self.sender_t!r}")
        raise FrameError("time_leap", f"t = {t!r} leapt {t - self.sender_t:.6g} s after {self.sender_t!r}")

    def _start(self, t: float, now: float) -> float:
        self.sender_t, self._now, self._candidate = t, now, None
        return self._next_local(now)

    def idle(self, now: float) -> float:
        """The local time of an untracked frame made at ``now``."""
        return self._next_local(now)


class UdpSource:
    """Iterate the skeletons arriving on a UDP port; :meth:`stop` (from any thread) ends the iteration.

    Frames carry the receiver's monotonic time (see the module docstring); :attr:`sender_time` is the
    sender's ``t`` of the newest accepted one. ``timeout`` seconds without a good frame (default 0.2: the
    servos hold within 200 ms, well inside the controller's command watchdog), once frames have come,
    yields an untracked frame, then one every ``idle_period`` (default ``min(timeout, 0.05)``), so a
    live loop notices tracking loss and rests on time; ``idle_frames=False`` just keeps waiting.
    ``stop_after`` ends the iteration after that many seconds without a good frame (None: never).
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 9000,
        timeout: float = 0.2,
        max_bytes: int = MAX_DATAGRAM,
        idle_frames: bool = True,
        stop_after: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        idle_period: float | None = None,
        max_leap: float = 1.0,
        resync_frames: int = 3,
    ) -> None:
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"timeout must be a positive number of seconds, got {timeout!r}")
        self.timeout = timeout
        self.idle_period = min(timeout, 0.05) if idle_period is None else idle_period
        self.max_bytes = max_bytes
        self.idle_frames = idle_frames
        self.stop_after = stop_after
        self._clock = clock
        self.exposed = warn_if_exposed(host)
        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
            self.sock.bind((host, port))
        except OSError as e:
            self.sock.close()
            raise ConnectionError(f"cannot listen on udp://{host}:{port}: {e}") from None
        self.sock.setblocking(False)
        self._selector = selectors.DefaultSelector()
        self._selector.register(self.sock, selectors.EVENT_READ)
        self._stop = threading.Event()
        self.clock_sync = SenderClock(max_leap, resync_frames)
        self.received = 0
        self.accepted = 0
        self.idle = 0
        self.dropped: Counter[str] = Counter()
        self.tracking = False

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port); useful when constructed with port 0."""
        host, port = self.sock.getsockname()[:2]
        return host, port

    @property
    def resyncs(self) -> int:
        return self.clock_sync.resyncs

    @property
    def sender_time(self) -> float | None:
        return self.clock_sync.sender_t

    def stats(self) -> dict[str, Any]:
        """Counters for a status line or a summary."""
        return {
            "received": self.received, "accepted": self.accepted, "idle": self.idle,
            "resyncs": self.resyncs, "dropped": dict(self.dropped),
        }  # fmt: skip

    def stop(self) -> None:
        self._stop.set()

    def close(self) -> None:
        self._stop.set()
        self._selector.close()
        self.sock.close()

    def __enter__(self) -> UdpSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _drain(self, buf: bytearray) -> list[bytes]:
        """Every datagram waiting in the socket (at most MAX_DRAIN), oldest first."""
        out: list[bytes] = []
        while len(out) < MAX_DRAIN:
            try:
                n = self.sock.recv_into(buf)
            except (BlockingIOError, InterruptedError):
                break
            out.append(bytes(buf[:n]))
        self.received += len(out)
        return out

    def _newest_good(self, batch: list[bytes]) -> Skeleton | None:
        """The newest datagram that decodes, placed on the local clock; older ones are superseded."""
        fed = False
        for k in range(len(batch) - 1, -1, -1):
            try:
                sk = decode_frame(batch[k], self.max_bytes)
                first, fed = not fed, True
                local = self.clock_sync.place(sk.timestamp, self._clock(), newest=first)
            except FrameError as e:
                self.dropped[e.reason] += 1
                continue
            if k:
                self.dropped["superseded"] += k
            return Skeleton(local, sk.positions, sk.confidence, sk.joint_set)
        return None

    def __iter__(self) -> Iterator[Skeleton]:
        last_good_local: float | None = None  # receiver time of the newest good frame
        started = self._clock()
        next_idle = math.inf
        buf = bytearray(self.max_bytes + 1)
        while not self._stop.is_set():
            now = self._clock()
            wait = min(0.1, max(0.0, next_idle - now))  # short, so stop() is noticed quickly
            try:
                ready = self._selector.select(wait)
            except (OSError, ValueError):  # closed from another thread
                return
            if ready:
                try:
                    batch = self._drain(buf)
                except OSError:
                    if self._stop.is_set():
                        return
                    raise
                sk = self._newest_good(batch) if batch else None
                if sk is not None:
                    self.accepted += 1
                    self.tracking = True
                    last_good_local = self._clock()
                    next_idle = last_good_local + self.timeout
                    yield sk
                    continue
            # Nothing good arrived (silence or only bad datagrams): notice tracking loss.
            now = self._clock()
            since = now - (started if last_good_local is None else last_good_local)
            if self.stop_after is not None and since >= self.stop_after:
                return
            # Before the first good frame there is nothing to lose.
            if self.idle_frames and last_good_local is not None and now >= next_idle:
                next_idle = now + self.idle_period
                self.tracking = False
                self.idle += 1
                yield Skeleton(
                    self.clock_sync.idle(now),
                    np.full((len(CANONICAL_JOINTS), 3), np.nan),
                    np.zeros(len(CANONICAL_JOINTS)),
                    CANONICAL,
                )

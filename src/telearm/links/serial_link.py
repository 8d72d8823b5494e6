"""The host's end of a serial link, over pyserial: a controller that is checked, paced, and survives unplugging.

* **Handshake at open.** Where the protocol has a status query, the link asks it and waits for the
  controller's answer (``handshake_s``, default 1 s), so a port with nothing behind it, a ``loop://`` URL
  or a wrong baud rate is a clear :class:`~telearm.errors.LinkError` at once, not a write timeout seconds later.
* **Pacing.** Frames (:meth:`write_frame`) are sent by a writer thread no faster than the link carries
  (``baud / 10`` bytes per second at 8N1) and, for protocols whose controller answers every line, with
  at most ``max_in_flight`` lines unanswered. The newest frame always wins: a frame not yet sent when a
  newer one comes is dropped and counted. The loop never blocks on the port. Control lines
  (:meth:`write`: status queries, the watchdog, the rest pose) are never dropped and keep their order.
* **Unplugging.** A failed read or write (a pulled USB cable) marks the link *lost*, never raises into
  the loop; the link reopens the port with back-off (0.1 s doubling to ``max_backoff_s``), redoes the
  handshake, resends the command watchdog and then a safe state (``safe_state()``, e.g. the rest pose),
  and says so in :meth:`status` and the log. While it is lost nothing reaches the servos: the controller
  holds, or its command watchdog detaches or holds them.
* **Command watchdog.** ``watchdog_ms`` switches the controller's command watchdog on just before the first
  frame and again on every reconnect, so if the host dies the controller stops on its own;
  :meth:`finish` sends the final line (the rest pose) and switches it off again. Protocols without one
  say so in the status.

Replies are read on a background thread and counted (OK, ERR by code, EVT) for the loop's status. The link
carries bytes; what a reply line means is the protocol's business, so it takes its parser (and its status
query and watchdog command) from the protocol object.
"""

from __future__ import annotations

import contextlib
import logging
import math
import statistics
import threading
import time
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import serial

from telearm.errors import LinkError, ParameterError
from telearm.protocols import Reply, WireProtocol, make_protocol

log = logging.getLogger(__name__)

CONNECTED, LOST, CLOSED = "connected", "lost", "closed"
_REPLY_KINDS = ("OK", "ERR", "POS", "VER")  # one of these answers each line (EVT lines come on their own)


@dataclass(frozen=True)
class LinkStatus:
    """A snapshot of the link for status lines and summaries."""

    state: str
    port: str
    baud: int
    handshake: str
    watchdog: str
    disconnects: int
    reconnects: int
    frames_sent: int
    frames_dropped: int
    bytes_written: int
    last_error: str
    down_s: float
    #: median time from a line leaving the host to the controller's answer, over the last 100 lines (ms;
    #: NaN when the protocol sends no answers or none came yet)
    rtt_ms: float = math.nan

    def line(self) -> str:
        text = f"link {self.state}"
        if self.state == LOST:
            text += f" {self.down_s:.1f}s (retrying)"
        if self.reconnects:
            text += f", reconnected {self.reconnects}x (safe state sent)"
        if math.isfinite(self.rtt_ms):
            text += f", rtt {self.rtt_ms:.1f} ms"
        return text + f", dropped {self.frames_dropped}"


class SerialLink:
    """A serial port carrying protocol lines. Works with a USB adapter, a pty or any pyserial URL.

    Construction opens the port and does the handshake (:class:`~telearm.errors.LinkError` if either
    fails); after that nothing raises into the loop except writing to a closed link.
    """

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        timeout: float = 0.05,
        protocol: WireProtocol | None = None,
        *,
        checksum: bool = False,
        handshake_s: float | None = 1.0,
        watchdog_ms: int | None = None,
        safe_state: Callable[[], bytes] | None = None,
        reconnect: bool = True,
        max_backoff_s: float = 2.0,
        max_in_flight: int = 2,
        reply_timeout_s: float = 1.0,
    ) -> None:
        if isinstance(baud, bool) or not isinstance(baud, int) or baud <= 0:
            raise ParameterError(f"baud rate must be a positive integer (e.g. 115200), got {baud!r}")
        self.name = port
        self.baud = baud
        self.protocol = make_protocol("telearm-ascii") if protocol is None else protocol
        self.checksum = checksum
        self.handshake_s = handshake_s
        self.watchdog_ms = watchdog_ms
        if watchdog_ms is not None:
            try:
                self._watchdog_line()
            except ValueError as e:  # a value the protocol cannot carry fails here, not at the first reconnect
                raise ParameterError(f"watchdog: {e}") from None
        self.safe_state = safe_state
        self.reconnect = reconnect
        self.max_backoff_s = max_backoff_s
        self.max_in_flight = max_in_flight
        self.reply_timeout_s = reply_timeout_s
        self._timeout = timeout
        self._rate = baud / 10.0  # bytes per second at 8N1
        self._burst = max(64.0, self._rate * 0.01)
        self.bytes_written = 0
        self.frames_sent = 0
        self.frames_dropped = 0
        self.disconnects = 0
        self.reconnects = 0
        self.reply_timeouts = 0
        self.counts: Counter[str] = Counter()
        self.bad_replies = 0
        self.last_error = ""  # why the link was last lost
        self.retry_error = ""  # why the last attempt to reopen it failed
        self.handshake = "none"
        self._lost_at = math.nan
        self._replies: deque[Reply] = deque(maxlen=256)
        self._control: deque[bytes] = deque()
        self._pending: bytes | None = None
        self._in_flight = 0
        self._sent_at: deque[float] = deque()  # when each unanswered line left, oldest first
        self._rtt_s: deque[float] = deque(maxlen=100)
        self._last_answer = time.monotonic()
        self._credit = self._burst
        self._credit_t = time.monotonic()
        self._busy = False  # the writer holds an item it has not finished writing
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._port = self._open()  # raises LinkError: nothing is started for a link that never opened
        self.state = CONNECTED
        self._generation = 0
        # The watchdog goes out just before the first frame: armed earlier, it would fire while the loop
        # waits for its first input (a tracker not started yet) and report a timeout nobody caused.
        self._armed = False
        self._reader = threading.Thread(target=self._read_loop, name=f"serial-reader {port}", daemon=True)
        self._writer = threading.Thread(target=self._write_loop, name=f"serial-writer {port}", daemon=True)
        self._reader.start()
        self._writer.start()

    # -- opening and the handshake ------------------------------------------------------------------------

    def _open(self) -> serial.SerialBase:
        try:
            port = serial.serial_for_url(self.name, baudrate=self.baud, timeout=self._timeout, write_timeout=1.0)
        except (serial.SerialException, ValueError, OSError) as e:
            raise LinkError(f"cannot open serial port {self.name}: {e}") from None
        try:
            self.handshake = self._handshake(port)
        except LinkError:
            with contextlib.suppress(Exception):
                port.close()
            raise
        return port

    def _handshake(self, port: serial.SerialBase) -> str:
        """Ask the controller's status and wait for its answer; what it said, for the status."""
        query = self.protocol.status_query(self.checksum)
        name = self.protocol.name
        if query is None or self.handshake_s is None:
            return f"none ({name} has no status query)" if query is None else "skipped"
        start = time.monotonic()
        deadline = start + self.handshake_s
        next_query = start
        heard: list[bytes] = []
        try:
            while time.monotonic() < deadline:
                if time.monotonic() >= next_query:  # again: the first bytes may meet a booting controller
                    port.write(query)
                    next_query = time.monotonic() + max(0.2, self.handshake_s / 3)
                line = port.readline()
                if not line:
                    continue
                try:
                    reply = self.protocol.parse_reply(line)
                except ValueError:
                    heard.append(line)
                    continue
                if reply is not None and reply.kind == "POS":
                    return f"ok ({len(reply.channels)} channels, {1e3 * (time.monotonic() - start):.0f} ms)"
        except (serial.SerialException, OSError) as e:
            raise LinkError(f"serial port {self.name}: failed during the handshake: {e}") from None
        got = f"; it sent {heard[0][:40]!r}, not a {name} reply" if heard else "; nothing came back"
        raise LinkError(
            f"serial port {self.name}: no answer to the {name} status query {query.strip()!r} within "
            f"{self.handshake_s:g} s at {self.baud} baud{got}. Is the controller connected, powered, running the "
            "telearm firmware, and at this baud rate? (A board that resets when the port opens may need a "
            "longer handshake.)"
        )

    def _watchdog_line(self, millis: int | None = None) -> bytes | None:
        """The protocol's watchdog command for ``millis`` (default: ours), or None (off, or none exists)."""
        if self.watchdog_ms is None:
            return None
        return self.protocol.watchdog_command(self.watchdog_ms if millis is None else millis, self.checksum)

    # -- writing --------------------------------------------------------------------------------------------

    def write(self, data: bytes, drop_pending: bool = False) -> None:
        """Queue a control line: never dropped, sent in order, before any frame. ``drop_pending`` discards a
        frame still waiting (it is older than this line, e.g. the rest pose)."""
        with self._cond:
            if self.state == CLOSED:
                raise LinkError(f"serial port {self.name} is closed")
            if drop_pending and self._pending is not None:
                self._pending = None
                self.frames_dropped += 1
            self._control.append(data)
            self._cond.notify_all()

    def write_frame(self, data: bytes) -> None:
        """Offer a frame: the newest frame wins; one the link could not carry yet is dropped and counted."""
        with self._cond:
            if self.state == CLOSED:
                raise LinkError(f"serial port {self.name} is closed")
            if not self._armed:
                self._armed = True
                watchdog = self._watchdog_line()
                if watchdog:
                    self._control.append(watchdog)
            if self._pending is not None:
                self.frames_dropped += 1
            self._pending = data
            self._cond.notify_all()

    def _wait_s(self, now: float) -> float:
        """How long the writer must wait before sending (0: now). Called with the lock held."""
        self._credit = min(self._burst, self._credit + (now - self._credit_t) * self._rate)
        self._credit_t = now
        wait = 0.0 if self._credit >= 0 else -self._credit / self._rate
        if self.protocol.answers_every_line and self._in_flight >= self.max_in_flight:
            if now - self._last_answer >= self.reply_timeout_s:
                self.reply_timeouts += 1  # a lost reply must not stall the link for good
                self._in_flight = 0
                self._sent_at.clear()
                self._last_answer = now
            else:
                wait = max(wait, min(0.05, self._last_answer + self.reply_timeout_s - now))
        return wait

    def _write_loop(self) -> None:
        while True:
            with self._cond:
                while True:
                    if self._stop.is_set():
                        return
                    if self.state == CONNECTED and (self._control or self._pending is not None):
                        wait = self._wait_s(time.monotonic())
                        if wait <= 0:
                            break
                        self._cond.wait(wait)
                    else:
                        self._cond.wait(0.1)
                if self._control:
                    data, is_frame = self._control.popleft(), False
                else:
                    assert self._pending is not None
                    data, is_frame = self._pending, True
                    self._pending = None
                self._credit -= len(data)
                self._in_flight += data.count(b"\n")
                port, generation = self._port, self._generation
                self._busy = True
            try:
                port.write(data)
            except (serial.SerialException, OSError, TypeError, ValueError) as e:
                # termios errors, EIO from a vanished device; TypeError/ValueError from a port closed under us
                self._lost(generation, f"write failed: {e}")
                with self._cond:
                    self._busy = False
                    if not is_frame:
                        self._control.appendleft(data)  # a control line is sent after the reconnect
                    self._cond.notify_all()
                continue
            with self._cond:
                self._busy = False
                self.bytes_written += len(data)
                if self.protocol.answers_every_line:
                    self._sent_at.extend([time.monotonic()] * data.count(b"\n"))
                if is_frame:
                    self.frames_sent += 1
                self._cond.notify_all()

    def flush(self, timeout: float = 2.0) -> bool:
        """Wait until every queued line and frame has been written; False if that took longer than ``timeout``."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._control or self._pending is not None or self._busy:
                left = deadline - time.monotonic()
                if left <= 0 or self.state == CLOSED:
                    return False
                self._cond.wait(min(left, 0.05))
        with contextlib.suppress(serial.SerialException, OSError, TypeError, ValueError):
            self._port.flush()
        return True

    def finish(self, final: bytes, timeout: float = 2.0) -> bool:
        """End a session: ``final`` (the rest pose) replaces any frame still waiting, then the command watchdog
        is switched off so the controller completes the move; waits until written (False if it could not)."""
        self.write(final, drop_pending=True)
        off = self._watchdog_line(0)
        if off:
            self.write(off)
        return self.flush(timeout)

    # -- losing and finding the controller -------------------------------------------------------------------

    def _lost(self, generation: int, why: str) -> None:
        with self._cond:
            if generation != self._generation or self.state != CONNECTED:
                return  # already handled (the reader and the writer can both notice)
            self._generation += 1
            self.state = LOST
            self.disconnects += 1
            self.last_error = why
            self._lost_at = time.monotonic()
            self._in_flight = 0
            self._sent_at.clear()
            port = self._port
            self._cond.notify_all()
        log.warning("serial port %s lost (%s): holding, retrying with back-off", self.name, why)
        with contextlib.suppress(Exception):
            port.close()

    def _try_reconnect(self) -> bool:
        try:
            port = self._open()
        except LinkError as e:
            self.retry_error = str(e)
            return False
        # A controller that was driven gets the watchdog and the safe state before anything else; one that was
        # never driven stays as it powered up (detached) until the first frame arms it.
        first: list[bytes] = []
        with self._cond:
            driven = self._armed
        watchdog = self._watchdog_line() if driven else None
        if watchdog:
            first.append(watchdog)
        safe = self.safe_state if driven else None
        if safe is not None:
            first.append(safe())
        with self._cond:
            if self._stop.is_set():  # closed while reopening: do not bring a closed link back
                with contextlib.suppress(Exception):
                    port.close()
                return False
            self._port = port
            self.state = CONNECTED
            self.reconnects += 1
            if safe is not None and self._pending is not None:
                self._pending = None  # the safe state goes first; the next frame follows it
                self.frames_dropped += 1
            self._control.extendleft(reversed(first))
            self._last_answer = time.monotonic()
            self._cond.notify_all()
        if not driven:
            what = "nothing was driven yet: left as it powered up"
        elif safe is None:
            what = "no safe state configured"
        else:
            what = "safe state sent"
        log.warning(
            "serial port %s back after %.1f s: handshake %s, %s",
            self.name, time.monotonic() - self._lost_at, self.handshake, what,
        )  # fmt: skip
        return True

    # -- reading ----------------------------------------------------------------------------------------------

    def _read_loop(self) -> None:
        backoff = 0.1
        while not self._stop.is_set():
            if self.state == LOST:
                if not self.reconnect or self._stop.wait(backoff):
                    if not self.reconnect:
                        self._stop.wait(0.1)
                    continue
                backoff = 0.1 if self._try_reconnect() else min(self.max_backoff_s, backoff * 2)
                continue
            port, generation = self._port, self._generation
            try:
                line = port.readline()
            except (serial.SerialException, OSError, TypeError, ValueError, AttributeError) as e:
                if self._stop.is_set():
                    return
                self._lost(generation, f"read failed: {e}")
                continue
            if not line:
                continue
            try:
                reply = self.protocol.parse_reply(line)
            except ValueError:
                self.bad_replies += 1
                continue
            if reply is None:  # a protocol whose controller sends no replies
                continue
            with self._cond:
                if reply.kind in _REPLY_KINDS:
                    self._in_flight = max(0, self._in_flight - 1)
                    self._last_answer = time.monotonic()
                    if self._sent_at:
                        self._rtt_s.append(self._last_answer - self._sent_at.popleft())
                    self._cond.notify_all()
                self._replies.append(reply)
                self.counts[reply.kind if reply.kind not in ("ERR", "EVT") else f"{reply.kind} {reply.code}"] += 1

    def replies(self) -> list[Reply]:
        """Replies received since the last call."""
        with self._cond:
            out = list(self._replies)
            self._replies.clear()
        return out

    def request(self, data: bytes, kind: str, timeout: float = 1.0) -> Reply:
        """Write a line and wait for the first reply of ``kind`` (e.g. "POS" for a status query)."""
        self.write(data)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._cond:
                for i, r in enumerate(self._replies):
                    if r.kind == kind:
                        del self._replies[i]
                        return r
            time.sleep(0.005)
        raise TimeoutError(f"no {kind} reply from {self.name} within {timeout} s")

    def read_state(self, timeout: float = 1.0) -> Reply | None:
        """The controller's channel states (the protocol's status query), or None if it has none or is silent."""
        query = self.protocol.status_query(self.checksum)
        if query is None:
            return None
        try:
            return self.request(query, "POS", timeout)
        except TimeoutError:
            return None

    # -- status and closing -----------------------------------------------------------------------------------

    def status(self) -> LinkStatus:
        if self.watchdog_ms is None:
            wd = "off"
        elif self._watchdog_line() is None:
            wd = f"none ({self.protocol.name} has no command watchdog)"
        else:
            wd = f"{self.watchdog_ms} ms"
        with self._cond:
            down = time.monotonic() - self._lost_at if self.state == LOST else 0.0
            return LinkStatus(
                self.state, self.name, self.baud, self.handshake, wd, self.disconnects, self.reconnects,
                self.frames_sent, self.frames_dropped, self.bytes_written, self.last_error, down,
                1e3 * statistics.median(self._rtt_s) if self._rtt_s else math.nan,
            )  # fmt: skip

    def close(self) -> None:
        if self.state == CLOSED:
            return
        if self.state == CONNECTED:
            self.flush(timeout=1.0)
        self._stop.set()
        with self._cond:
            self.state = CLOSED
            self._cond.notify_all()
        self._writer.join(timeout=2.0)
        with contextlib.suppress(Exception):
            self._port.flush()
        with contextlib.suppress(Exception):
            self._port.close()
        self._reader.join(timeout=2.0)

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

"""The host's end of a serial link, over pyserial: write command lines, collect the controller's replies.

Replies are read on a background thread so a slow or silent controller never blocks the real-time loop;
the link counts what came back (OK, ERR by code, EVT) for the loop's status and summary. The link carries
bytes; what a reply line means is the protocol's business, so it takes its parser from the protocol.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import Counter, deque

import serial

from telearm.errors import LinkError
from telearm.protocols import Reply, WireProtocol, make_protocol


class SerialLink:
    """A serial port carrying protocol lines. Works with a USB adapter, a pty or any pyserial URL."""

    def __init__(
        self, port: str, baud: int = 115200, timeout: float = 0.05, protocol: WireProtocol | None = None
    ) -> None:
        try:
            self._port = serial.serial_for_url(port, baudrate=baud, timeout=timeout, write_timeout=1.0)
        except (serial.SerialException, ValueError) as e:
            raise LinkError(f"cannot open serial port {port}: {e}") from None
        self.name = port
        self.protocol = make_protocol("telearm-ascii") if protocol is None else protocol
        self.bytes_written = 0
        self.counts: Counter[str] = Counter()
        self.bad_replies = 0
        self._replies: deque[Reply] = deque(maxlen=256)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._reader = threading.Thread(target=self._read_loop, name=f"serial-reader {port}", daemon=True)
        self._reader.start()

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except serial.SerialException as e:
            raise LinkError(f"serial port {self.name}: write failed: {e}") from None
        self.bytes_written += len(data)

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                line = self._port.readline()
            except (serial.SerialException, OSError, TypeError):
                if self._stop.is_set():
                    return
                time.sleep(0.05)
                continue
            if not line:
                continue
            try:
                reply = self.protocol.parse_reply(line)
            except ValueError:
                self.bad_replies += 1
                continue
            if reply is None:
                continue
            with self._lock:
                self._replies.append(reply)
                self.counts[reply.kind if reply.kind not in ("ERR", "EVT") else f"{reply.kind} {reply.code}"] += 1

    def replies(self) -> list[Reply]:
        """Replies received since the last call."""
        with self._lock:
            out = list(self._replies)
            self._replies.clear()
        return out

    def request(self, data: bytes, kind: str, timeout: float = 1.0) -> Reply:
        """Write a line and wait for the first reply of ``kind`` (e.g. "POS" for a status query)."""
        self.write(data)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                for i, r in enumerate(self._replies):
                    if r.kind == kind:
                        del self._replies[i]
                        return r
            time.sleep(0.005)
        raise TimeoutError(f"no {kind} reply from {self.name} within {timeout} s")

    def read_state(self, timeout: float = 1.0) -> Reply | None:
        query = self.protocol.status_query()
        if query is None:
            return None
        try:
            return self.request(query, "POS", timeout)
        except TimeoutError:
            return None

    def flush(self) -> None:
        self._port.flush()

    def close(self) -> None:
        self._stop.set()
        with contextlib.suppress(serial.SerialException):
            self._port.flush()
        self._port.close()
        self._reader.join(timeout=1.0)

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

"""An emulated servo controller on the far end of a pseudo-terminal, speaking protocol v1.

It behaves as docs/protocol.md says the firmware does: parses lines with the same grammar, applies a line's
moves together, ramps each servo toward its target at the commanded speed, keeps channels detached until
their first move, runs the command watchdog, and answers every line. The demo uses it when the AVR
firmware emulator (simavr) is not installed; tests use it to check the host end to end over a real pty.
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from telearm.links.pty_pair import open_pty_pair
from telearm.protocols.telearm_ascii import PROTOCOL_VERSION, Line, LineParser


@dataclass
class ChannelSim:
    """One servo: where it is, where it is going, how fast, and whether it is pulsing."""

    current: float = 90.0
    target: float = 90.0
    speed: float = 0.0
    attached: bool = False
    moved: bool = False

    def advance(self, dt: float) -> None:
        if self.speed <= 0.0:
            self.current = self.target
            return
        step = self.speed * dt
        delta = self.target - self.current
        self.current = self.target if abs(delta) <= step else self.current + (step if delta > 0 else -step)


class EmulatedController:
    """Protocol v1 controller on ``master_fd``; ``ids`` its channels. Runs on its own thread once started."""

    def __init__(
        self,
        master_fd: int,
        ids: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8),
        limits: tuple[float, float] = (0.0, 180.0),
        timeout_action: str = "detach",
        period_s: float = 0.02,
    ) -> None:
        if timeout_action not in ("hold", "detach"):
            raise ValueError("timeout_action must be 'hold' or 'detach'")
        self.fd = master_fd
        self.ids = ids
        self.limits = limits
        self.timeout_action = timeout_action
        self.period_s = period_s  # the 20 ms servo frame of the firmware
        self.channels = {i: ChannelSim() for i in ids}
        self.parser = LineParser(frozenset(ids))
        self.lines_ok = 0
        self.lines_err: dict[str, int] = {}
        self.watchdog_ms = 0
        self.timeouts = 0
        self._last_move = time.monotonic()
        self._timed_out = False
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="emulated-controller", daemon=True)

    def start(self) -> EmulatedController:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def snapshot(self) -> dict[int, ChannelSim]:
        with self._lock:
            return {
                i: ChannelSim(c.current, c.target, c.speed, c.attached, c.moved) for i, c in self.channels.items()
            }

    def _send(self, text: str) -> None:
        data = (text + "\n").encode("ascii")
        try:
            while data:
                n = os.write(self.fd, data)
                data = data[n:]
        except OSError:
            pass

    def _apply(self, line: Line) -> str | None:
        if line.error:
            self.lines_err[line.error] = self.lines_err.get(line.error, 0) + 1
            return f"ERR {line.error}"
        if line.version:
            return f"VER telearm-fw {PROTOCOL_VERSION} {len(self.ids)}"
        if line.status:
            return "POS " + " ".join(
                f"{i}:{c.current:.1f}:{c.target:.1f}:{'A' if c.attached else 'D'}"
                for i, c in self.channels.items()
            )
        lo, hi = self.limits
        for m in line.moves:
            ch = self.channels[m.servo_id]
            ch.target = min(max(m.angle, lo), hi)
            ch.speed = float(m.speed)
            if not ch.attached:
                ch.attached = True
                if not ch.moved:
                    ch.current = ch.target  # first pulse: the servo goes straight there
                ch.moved = True
        if line.moves:
            self._last_move = time.monotonic()
            self._timed_out = False
        if line.detach is not None:
            for i in line.detach or self.ids:
                self.channels[i].attached = False
        if line.watchdog_ms is not None:
            self.watchdog_ms = line.watchdog_ms
            self._last_move = time.monotonic()  # the watchdog counts from its own line, too (docs/protocol.md)
            self._timed_out = False
        self.lines_ok += 1
        return f"OK {len(line.moves) + (1 if line.detach is not None else 0)}"

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.fd], [], [], self.period_s)
            now = time.monotonic()
            replies = []
            with self._lock:
                if ready:
                    try:
                        data = os.read(self.fd, 4096)
                    except OSError:
                        data = b""
                    for line in self.parser.feed(data):
                        r = self._apply(line)
                        if r:
                            replies.append(r)
                for ch in self.channels.values():
                    if ch.attached:
                        ch.advance(now - last)
                if self.watchdog_ms and not self._timed_out and now - self._last_move > self.watchdog_ms / 1000:
                    self._timed_out = True
                    self.timeouts += 1
                    if self.timeout_action == "detach":
                        for ch in self.channels.values():
                            ch.attached = False
                    replies.append("EVT TIMEOUT")
            last = now
            for r in replies:
                self._send(r)


@contextmanager
def emulated_controller(**kwargs: object) -> Iterator[tuple[str, EmulatedController]]:
    """Start an emulated controller on a fresh pty; yields (serial port path, controller)."""
    master, slave, path = open_pty_pair()
    ctl = EmulatedController(master, **kwargs).start()  # type: ignore[arg-type]
    try:
        yield path, ctl
    finally:
        ctl.stop()
        os.close(master)
        os.close(slave)

"""Two stations as two real processes on loopback, with a recording controller: for tests and the bench.

``StationRig`` starts ``telearm robot`` and ``telearm operator`` as child processes (``subprocess``, never a
bare fork: see :mod:`telearm.net.transport`), each writing its trace file, and gives the caller the
controller's own record of every line it received, so a test judges what reached the servos, not what a
station says it sent. Everything binds to 127.0.0.1 only.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from telearm.links.emulator import EmulatedController
from telearm.links.pty_pair import open_pty_pair
from telearm.protocols.telearm_ascii import Line
from telearm.servo import Robot


@dataclass(frozen=True)
class ReceivedMove:
    mono: float
    servo_id: int
    angle: float
    speed: float


class RecordingController(EmulatedController):
    """The emulated controller, also keeping every move it received and when its watchdog fired."""

    def __init__(self, master_fd: int, **kwargs: Any) -> None:
        super().__init__(master_fd, **kwargs)
        self.moves: list[ReceivedMove] = []
        self.timeout_at: list[float] = []
        self.watchdog_set: list[tuple[float, int]] = []

    def _apply(self, line: Line) -> str | None:
        now = time.monotonic()
        for m in line.moves:
            self.moves.append(ReceivedMove(now, m.servo_id, m.angle, float(m.speed)))
        if line.watchdog_ms is not None:
            self.watchdog_set.append((now, line.watchdog_ms))
        return super()._apply(line)

    def _send(self, text: str) -> None:
        if text == "EVT TIMEOUT":
            self.timeout_at.append(time.monotonic())
        super()._send(text)


@contextmanager
def recording_controller(**kwargs: Any) -> Iterator[tuple[str, RecordingController]]:
    """A :class:`RecordingController` on a fresh pty; yields (serial port path, controller)."""
    master, slave, path = open_pty_pair()
    ctl = RecordingController(master, **kwargs)
    ctl.start()
    try:
        yield path, ctl
    finally:
        ctl.stop()
        os.close(master)
        os.close(slave)


class Cable:
    """A recording controller behind a stable device name that can be unplugged and plugged in again."""

    def __init__(self, path: Path, **controller: Any) -> None:
        self.path = path
        self.controller = controller
        self.ctl: RecordingController | None = None
        self._fds: tuple[int, int] | None = None

    def plug(self) -> RecordingController:
        master, slave, pts = open_pty_pair()
        self._fds = (master, slave)
        self.ctl = RecordingController(master, **self.controller)
        self.ctl.start()
        os.symlink(pts, self.path)
        return self.ctl

    def unplug(self) -> None:
        """Like pulling the USB cable: the device name goes and the host's next read or write fails."""
        if self.ctl is None or self._fds is None:
            return
        self.path.unlink()
        self.ctl.stop()
        for fd in self._fds:
            os.close(fd)
        self.ctl, self._fds = None, None


def outside_limits(robot: Robot, moves: list[ReceivedMove]) -> list[ReceivedMove]:
    """Every received move that the robot file's limits forbid (0.1 degree wire resolution allowed)."""
    limits = {s.id: s.limits for s in robot.servos}
    bad = []
    for m in moves:
        lo, hi = limits.get(m.servo_id, (float("inf"), float("-inf")))
        if not lo - 0.05 <= m.angle <= hi + 0.05:
            bad.append(m)
    return bad


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def read_trace(path: Path) -> list[dict[str, Any]]:
    """The JSON lines of a station's trace written so far (a line being written is skipped)."""
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


def wait_until(pred: Callable[[], bool], timeout_s: float, every_s: float = 0.02) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(every_s)
    return pred()


def telearm_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "telearm.cli", *args]


@dataclass
class StationRig:
    """Starts the stations in ``folder`` with the keys in ``keys``; stop() ends every process it started."""

    folder: Path
    keys: Path
    robot_file: Path
    procs: list[subprocess.Popen[bytes]] = field(default_factory=list)
    robot_port: int = 0
    _n: int = 0

    def _start(self, name: str, args: list[str]) -> tuple[subprocess.Popen[bytes], Path]:
        self._n += 1
        out = self.folder / f"{self._n:02d}-{name}.out"
        with out.open("wb") as fh:
            proc = subprocess.Popen(telearm_command(*args), stdout=fh, stderr=subprocess.STDOUT)
        self.procs.append(proc)
        return proc, out

    def start_robot(self, serial_port: str, *extra: str) -> tuple[subprocess.Popen[bytes], Path]:
        """``telearm robot`` listening on a fresh loopback port (``robot_port``); its trace is robot.trace."""
        self.robot_port = free_udp_port()
        args = [
            "robot", "--keys", str(self.keys), "--listen", f"127.0.0.1:{self.robot_port}", "--port", serial_port,
            "--robot", str(self.robot_file), "--trace", str(self.robot_trace), *extra,
        ]  # fmt: skip
        return self._start("robot", args)

    def start_operator(
        self, port: int, recording: Path, *extra: str, keys: Path | None = None, trace: str = "operator"
    ) -> tuple[subprocess.Popen[bytes], Path]:
        """``telearm operator`` connecting to 127.0.0.1:``port`` (the robot, or a proxy in front of it)."""
        args = [
            "operator", "--keys", str(keys or self.keys), "--connect", f"127.0.0.1:{port}", "--input",
            str(recording), "--quiet", "--trace", str(self.folder / f"{trace}.trace"), *extra,
        ]  # fmt: skip
        return self._start("operator", args)

    def wait_robot_ready(self, out: Path, timeout_s: float = 30.0) -> bool:
        """True once the robot station has its session and serial link (its start line is out)."""
        return wait_until(lambda: b"listening" in out.read_bytes(), timeout_s)

    @property
    def robot_trace(self) -> Path:
        return self.folder / "robot.trace"

    def robot_events(self, kind: str | None = None) -> list[dict[str, Any]]:
        return [r for r in read_trace(self.robot_trace) if "event" in r and (kind is None or r["event"] == kind)]

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def __enter__(self) -> StationRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

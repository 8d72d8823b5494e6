"""The serial link against real pseudo-terminals: handshake at open, baud checks, a pulled cable (the port
vanishes and comes back under the same name, as /dev/serial/by-id links do), and pacing to the baud rate."""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from telearm.links.emulator import EmulatedController, emulated_controller
from telearm.links.pty_pair import open_pty_pair
from telearm.links.serial_link import CONNECTED, LOST, SerialLink
from telearm.protocols.telearm_ascii import encode_batch
from telearm.servo_command import ServoCommand

IDS = (1, 2, 3, 4, 5, 6, 7, 8)


def wait_for(pred, timeout: float = 10.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def line(angle: float, speed: float = 0.0) -> bytes:
    return encode_batch([ServoCommand(i, angle, 0.0, speed) for i in IDS])


def test_handshake_at_open_reports_the_controller() -> None:
    with emulated_controller() as (port, ctl), SerialLink(port) as link:
        st = link.status()
        assert st.state == CONNECTED and st.handshake.startswith("ok (8 channels")
        assert ctl.lines_ok == 0 and not ctl.lines_err  # only the status query came
        assert not any(c.attached for c in ctl.snapshot().values())


def test_loop_url_without_a_controller_fails_at_open() -> None:
    with pytest.raises(ConnectionError) as e:
        SerialLink("loop://")
    msg = str(e.value)
    assert "loop://" in msg and "no answer to the telearm-ascii status query" in msg and "within 1 s" in msg
    assert "it sent b'<?>\\n'" in msg  # the loopback echoed the query: not a controller


def test_a_controller_that_never_answers_fails_at_open() -> None:
    master, slave, path = open_pty_pair()  # nothing reads the far end
    try:
        with pytest.raises(ConnectionError, match="nothing came back"):
            SerialLink(path, handshake_s=0.5)
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("baud", [0, -9600, True, 1.5])
def test_a_baud_rate_that_is_not_positive_is_refused(baud: object) -> None:
    with pytest.raises(ValueError, match="baud rate must be a positive integer"):
        SerialLink("loop://", baud)  # type: ignore[arg-type]


class Cable:
    """A controller behind a stable device name that can be unplugged and plugged in again."""

    def __init__(self, link_path: Path) -> None:
        self.path = link_path
        self.ctl: EmulatedController | None = None
        self._fds: tuple[int, int] | None = None

    def plug(self) -> EmulatedController:
        master, slave, pts = open_pty_pair()
        self._fds = (master, slave)
        self.ctl = EmulatedController(master, IDS).start()
        os.symlink(pts, self.path)
        return self.ctl

    def unplug(self) -> None:
        assert self.ctl is not None and self._fds is not None
        self.path.unlink()
        self.ctl.stop()
        for fd in self._fds:
            os.close(fd)  # the host's next read or write fails with EIO, as on a vanished USB device
        self.ctl, self._fds = None, None


@contextmanager
def cable(tmp_path: Path) -> Iterator[Cable]:
    c = Cable(tmp_path / "ttyUSB-telearm")
    try:
        yield c
    finally:
        if c.ctl is not None:
            c.unplug()


def test_a_pulled_cable_holds_retries_and_resends_a_safe_state(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="telearm.links.serial_link")
    rest = line(90.0, speed=30)
    with cable(tmp_path) as c:
        first = c.plug()
        link = SerialLink(str(c.path), watchdog_ms=400, safe_state=lambda: rest, max_backoff_s=0.2)
        try:
            link.write_frame(line(20.0))
            assert wait_for(lambda: first.snapshot()[1].target == 20.0)
            assert first.watchdog_ms == 400  # switched on at open
            c.unplug()
            # The loop goes on offering frames; nothing raises, the link says it is lost.
            for k in range(50):
                link.write_frame(line(30.0 + k))
                time.sleep(0.005)
            assert wait_for(lambda: link.status().state == LOST)
            assert link.status().disconnects == 1 and "failed" in link.status().last_error
            assert "lost" in link.status().line()
            second = c.plug()
            assert wait_for(lambda: link.status().reconnects == 1 and link.status().state == CONNECTED)
            # The new controller got the watchdog and the safe state (attached, rest at the rest speed: a fresh
            # controller's channels are detached at 90.0 with speed 0) before anything else moved it.
            def rested() -> bool:
                snap = second.snapshot().values()
                return all(ch.attached and ch.target == 90.0 and ch.speed == 30.0 for ch in snap)

            assert wait_for(rested)
            assert second.watchdog_ms == 400  # its line came before the safe state's
            assert "reconnected 1x (safe state sent)" in link.status().line()
            link.write_frame(line(45.0))
            assert wait_for(lambda: second.snapshot()[8].target == 45.0)
        finally:
            link.close()
    messages = [r.getMessage() for r in caplog.records]
    assert any("lost" in m and "retrying" in m for m in messages)
    assert any("back after" in m and "safe state sent" in m for m in messages)


def test_a_stream_faster_than_the_link_sends_the_newest_and_counts_the_rest() -> None:
    baud = 9600  # 960 bytes/s: a 113-byte line fits about 8 times a second
    offered = 300
    with emulated_controller() as (port, ctl), SerialLink(port, baud) as link:
        start = time.monotonic()
        for k in range(offered):
            link.write_frame(line(float(k % 180)))
            time.sleep(0.001)
        assert link.flush(timeout=10)
        elapsed = time.monotonic() - start
        last = float((offered - 1) % 180)
        assert wait_for(lambda: all(c.target == last for c in ctl.snapshot().values()))
        st = link.status()
    assert st.frames_sent + st.frames_dropped == offered
    assert st.frames_dropped > offered // 2
    # Never more on the wire than the baud rate carries: the pacing's 64-byte burst plus the line that
    # was let go when the budget last reached zero.
    longest = max(len(line(float(a))) for a in range(180))
    assert st.bytes_written <= baud / 10 * elapsed + 64 + longest


def test_writing_from_the_loop_never_blocks_on_a_controller_that_stopped_reading() -> None:
    master, slave, path = open_pty_pair()
    ctl = EmulatedController(master, IDS).start()
    link = SerialLink(path)
    try:
        ctl.stop()  # alive but deaf: the pty fills up
        done = threading.Event()

        def offer() -> None:
            for k in range(2000):
                link.write_frame(line(float(k % 180)))
            done.set()

        th = threading.Thread(target=offer, daemon=True)
        th.start()
        th.join(timeout=30)
        assert done.is_set(), "write_frame blocked"
        assert link.status().frames_dropped > 0
    finally:
        link.close()
        os.close(master)
        os.close(slave)


def test_telearm_run_survives_a_pulled_cable(tmp_path: Path) -> None:
    """The whole command: the cable is pulled mid-run and plugged in again; no traceback, the run goes on,
    the new controller gets the watchdog and the rest pose first, then frames, and the summary says so."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    recording = root / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
    with cable(tmp_path) as c:
        first = c.plug()
        proc = subprocess.Popen(
            [sys.executable, "-m", "telearm.cli", "run", "--input", str(recording), "--port", str(c.path),
             "--speed", "0.5", "--quiet"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=root,
        )  # fmt: skip
        try:
            assert wait_for(lambda: first.lines_ok >= 10, timeout=60), proc.poll()
            c.unplug()
            time.sleep(0.5)
            second = c.plug()
            assert wait_for(lambda: second.watchdog_ms == 400, timeout=30), proc.poll()
            assert wait_for(lambda: second.lines_ok >= 10, timeout=30), proc.poll()
            assert proc.poll() is None, "the run ended with the cable"
            out, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert proc.returncode == 0 and "Traceback" not in err, err
    assert "1 lost, 1 reconnected" in out and "rest pose sent" in out, out
    assert "lost" in err and "back after" in err and "safe state sent" in err  # the log's warnings


def test_the_watchdog_is_armed_with_the_first_frame_not_at_open() -> None:
    """Waiting for the first input (a tracker not started yet) must not trip the controller's watchdog."""
    with emulated_controller() as (port, ctl), SerialLink(port, watchdog_ms=100) as link:
        time.sleep(0.3)  # three watchdog periods without a frame
        assert ctl.watchdog_ms == 0 and ctl.timeouts == 0 and link.counts["EVT TIMEOUT"] == 0
        link.write_frame(line(45.0))
        assert wait_for(lambda: ctl.watchdog_ms == 100 and ctl.snapshot()[1].target == 45.0)
        # and now it does what it is for: no more frames, the controller times out by itself
        assert wait_for(lambda: ctl.timeouts == 1 and link.counts["EVT TIMEOUT"] == 1)


def test_the_link_measures_the_controllers_round_trip() -> None:
    with emulated_controller() as (port, ctl), SerialLink(port) as link:
        assert not math.isfinite(link.status().rtt_ms)  # nothing answered yet
        for k in range(20):
            link.write_frame(line(float(10 + k)))
            time.sleep(0.01)
        assert link.flush()
        assert wait_for(lambda: ctl.lines_ok == link.status().frames_sent)
        assert wait_for(lambda: math.isfinite(link.status().rtt_ms))
        st = link.status()
    assert st.rtt_ms > 0 and f"rtt {st.rtt_ms:.1f} ms" in st.line()

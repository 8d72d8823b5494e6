"""The host's serial link against the real firmware in simavr (issue 13): a stream faster than the link
carries never fails and always ends on the newest frame; the command watchdog the link switches on at open
stops the servos by itself when the host process is killed. Times are the simulator's CPU cycles."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import serial

from conftest import CYCLES_PER_US, DETACH_ELF, FRAME_CYCLES, HOLD_ELF, channels
from telearm.links import avr
from telearm.links.serial_link import SerialLink
from telearm.protocols.telearm_ascii import encode_batch, encode_status
from telearm.servo_command import ServoCommand

ROOT = Path(__file__).resolve().parents[2]
MS = 1000 * CYCLES_PER_US


def _line(angle: float) -> bytes:
    return encode_batch([ServoCommand(c.id, angle, 0.0, 0) for c in channels()])


def test_a_stream_faster_than_the_link_ends_on_the_newest_frame(built: None) -> None:
    """Before: every frame went straight to the port, and a 150 frames/s stream ended in `write failed:
    Write timeout` after 7-8 s. Now 1500 frames offered at ~600/s (4x the link's 115200-baud capacity for
    these lines, and far more than simavr drains) are paced, the surplus is dropped and counted, and the
    firmware ends on the last one."""
    offered = 1500
    with avr.avr_session() as session, SerialLink(session.pty) as link:
        for k in range(offered):
            link.write_frame(_line(float(k % 180)))
            time.sleep(1 / 600)
        assert link.flush(timeout=60)
        pos = link.request(encode_status(), "POS", timeout=30)
        st = link.status()
        errors = {k: v for k, v in link.counts.items() if k.startswith("ERR")}
    last = float((offered - 1) % 180)
    assert all(c.target == last for c in pos.channels), pos.text
    assert st.frames_sent + st.frames_dropped == offered and st.frames_dropped > 0
    assert st.disconnects == 0 and errors == {}, (st, errors)


_STREAMER = textwrap.dedent(
    """
    import sys, time
    from telearm.links.serial_link import SerialLink
    from telearm.protocols.telearm_ascii import encode_batch
    from telearm.servo_command import ServoCommand
    ids = [int(i) for i in sys.argv[2].split(",")]
    link = SerialLink(sys.argv[1], watchdog_ms=int(sys.argv[3]), handshake_s=20)
    k = 0
    while True:
        link.write_frame(encode_batch([ServoCommand(i, 60.0 + (k % 20), 0.0, 0) for i in ids]))
        if k == 30:
            print("streaming", flush=True)
        k += 1
        time.sleep(1 / 30)
    """
)


@pytest.mark.parametrize("elf", ["detach", "hold"])
def test_a_killed_host_leaves_the_firmware_to_stop_the_servos(built: None, elf: str) -> None:
    """SIGKILL of the host (no rest, no goodbye): the watchdog the link switched on at open fires within its
    time after the last move line; the default (detach) build then stops every pulse, the hold build keeps them."""
    watchdog_ms = 300
    ids = ",".join(str(c.id) for c in channels())
    with avr.avr_session(DETACH_ELF if elf == "detach" else HOLD_ELF) as session:
        host = subprocess.Popen(
            [sys.executable, "-c", _STREAMER, session.pty, ids, str(watchdog_ms)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        )  # fmt: skip
        try:
            assert host.stdout is not None
            assert host.stdout.readline().strip() == "streaming", host.stderr.read() if host.stderr else ""
            os.kill(host.pid, signal.SIGKILL)
            host.wait(timeout=10)
        finally:
            if host.poll() is None:
                host.kill()
                host.wait()
        with serial.Serial(session.pty, 115200, timeout=10) as port:
            evt = b""
            while not evt.endswith(b"EVT TIMEOUT\n"):
                chunk = port.readline()
                assert chunk, "no EVT TIMEOUT from the firmware"
                evt += chunk
            deadline = time.monotonic() + 10
            while True:  # the log is flushed every simulated millisecond: wait for it to show the event
                log = session.log()
                tx = [(e.cycle, e.byte) for e in log.uart if e.direction == "T"]
                text = bytes(b for _, b in tx)
                if b"EVT TIMEOUT\n" in text or time.monotonic() > deadline:
                    break
                time.sleep(0.02)
            rx_lf = [e.cycle for e in log.uart if e.direction == "R" and e.byte == 0x0A]
            fired = tx[text.rindex(b"EVT TIMEOUT\n") + len("EVT TIMEOUT\n") - 1][0]
            last_move = max(c for c in rx_lf if c < fired)
            delay_ms = (fired - last_move) / MS
            # polled once per 20 ms frame; "EVT TIMEOUT\n" takes ~1.2 ms to send
            assert watchdog_ms <= delay_ms <= watchdog_ms + 20.0 + 2.0, delay_ms
            after = session.wait_cycle(fired + 6 * FRAME_CYCLES)
            for c in channels():
                edges = after.edges(c.port, c.bit, after_cycle=fired + FRAME_CYCLES)
                if elf == "detach":
                    assert edges == [], f"channel {c.id} still pulsing after the watchdog"
                else:
                    # held: the same pulse every frame, within the few cycles an edge may land after its tick
                    # (a width of x.5 us, e.g. 69.0 deg, would round to two whole us from that jitter alone)
                    widths = [w for _, w in after.pulses(c.port, c.bit, fired + FRAME_CYCLES)]
                    assert widths and max(widths) - min(widths) < CYCLES_PER_US, (
                        f"channel {c.id} moved after the watchdog: {sorted(set(widths))} cycles"
                    )
            port.write(encode_status())
            reply = port.readline().decode().split()
            states = {entry.split(":")[3] for entry in reply[1:]}
            assert states == ({"D"} if elf == "detach" else {"A"}), reply


RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"


def _received_lines(session: avr.AvrSession) -> list[bytes]:
    data = bytes(e.byte for e in session.log().uart if e.direction == "R")
    return [ln for ln in data.split(b"\n") if ln]


def _telearm_run(pty: str, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "telearm.cli", "run", "--input", str(RECORDING), "--port", pty,
         "--speed", "0.5", "--quiet", "--handshake", "20", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip


def _wait_moves(session: avr.AvrSession, host: subprocess.Popen[str], n: int) -> None:
    deadline = time.monotonic() + 60
    while sum(1 for ln in _received_lines(session) if ln.startswith(b"<1,")) < n:
        assert host.poll() is None, host.communicate()
        assert time.monotonic() < deadline, "the firmware never got the moves"
        time.sleep(0.05)


def test_sigterm_of_telearm_run_sends_the_rest_line_to_the_firmware(built: None) -> None:
    from telearm.servo import load_robot

    robot = load_robot(ROOT / "robots" / "telebot.toml")
    with avr.avr_session() as session:
        host = _telearm_run(session.pty, "--watchdog-ms", "500")
        try:
            _wait_moves(session, host, 20)
            host.send_signal(signal.SIGTERM)
            out, err = host.communicate(timeout=60)
        finally:
            if host.poll() is None:
                host.kill()
                host.wait()
        assert host.returncode == 0 and "Traceback" not in err, err
        assert "ended by         SIGTERM; rest pose sent" in out, out
        deadline = time.monotonic() + 10
        lines = _received_lines(session)
        while lines[-1:] != [b"<W,0>"] and time.monotonic() < deadline:  # the log lags the simulation a little
            time.sleep(0.02)
            lines = _received_lines(session)
        assert lines[0] == b"<?>" and lines[1] == b"<W,500>"  # the handshake, then the watchdog on
        rest = b"".join(f"<{s.id},{s.rest:.1f},{round(robot.rest_speed)}>".encode() for s in robot.servos)
        assert lines[-2:] == [rest, b"<W,0>"], lines[-3:]
        with serial.Serial(session.pty, 115200, timeout=10) as port:
            port.reset_input_buffer()
            port.write(encode_status())
            reply = port.readline().decode()
            while not reply.startswith("POS"):
                reply = port.readline().decode()
        targets = {int(e.split(":")[0]): float(e.split(":")[2]) for e in reply.split()[1:]}
        assert targets == {s.id: s.rest for s in robot.servos}, reply


def test_sigkill_of_telearm_run_lets_the_firmware_detach(built: None) -> None:
    with avr.avr_session(DETACH_ELF) as session:
        host = _telearm_run(session.pty, "--watchdog-ms", "300")
        try:
            _wait_moves(session, host, 20)
            os.kill(host.pid, signal.SIGKILL)
            host.wait(timeout=10)
        finally:
            if host.poll() is None:
                host.kill()
                host.wait()
        with serial.Serial(session.pty, 115200, timeout=10) as port:
            buf = b""
            while b"EVT TIMEOUT\n" not in buf:
                chunk = port.readline()
                assert chunk, f"no EVT TIMEOUT: {buf[-200:]!r}"
                buf += chunk
            port.write(encode_status())
            reply = port.readline().decode()
            while not reply.startswith("POS"):
                reply = port.readline().decode()
        assert {e.split(":")[3] for e in reply.split()[1:]} == {"D"}, reply
        assert b"<W,0>" not in b"\n".join(_received_lines(session))  # it really died without a goodbye

"""SIGTERM (systemd, docker, kill) and SIGINT end a live run with the rest pose sent, the command watchdog
switched off and the port closed; the exit status is 0 (docs/safety.md). A real `telearm run` process
against the emulated controller on a pty."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from telearm.links.emulator import emulated_controller
from telearm.servo import load_robot

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
ROBOT = load_robot(ROOT / "robots" / "telebot.toml")


def wait_for(pred, timeout: float = 30.0) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_rests_the_servos_and_exits_cleanly(sig: signal.Signals) -> None:
    with emulated_controller() as (port, ctl):
        proc = subprocess.Popen(
            [sys.executable, "-m", "telearm.cli", "run", "--input", str(RECORDING), "--port", port,
             "--speed", "0.5", "--quiet", "--watchdog-ms", "400"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
        )  # fmt: skip
        try:
            # mid-run: the servos follow the operator and the watchdog is on
            assert wait_for(lambda: ctl.lines_ok >= 20 and ctl.watchdog_ms == 400), proc.poll()
            moving = ctl.snapshot()
            assert all(c.attached for c in moving.values())
            proc.send_signal(sig)
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        snap = ctl.snapshot()
    assert proc.returncode == 0, err
    assert "Traceback" not in err
    name = "Ctrl-C" if sig == signal.SIGINT else "SIGTERM"
    assert f"ended by         {name}; rest pose sent" in out, out
    # The last thing the controller was told: every servo to its rest angle at the rest speed, watchdog off.
    assert {i: (c.target, c.speed) for i, c in snap.items()} == {
        s.id: (s.rest, ROBOT.rest_speed) for s in ROBOT.servos
    }
    assert ctl.watchdog_ms == 0 and not ctl.lines_err

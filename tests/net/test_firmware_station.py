"""Operator -> robot station -> the real firmware in simavr, and a robot station killed mid-run.

The firmware is the detach build (TELEARM_TIMEOUT_DETACH): when its command watchdog fires it stops
pulsing every channel. The judge is the simulator's pin log: servo pulses before the kill, none once the
watchdog time has passed after it (counted in simulated cycles: simavr runs slower than real time here).
"""

from __future__ import annotations

import re
import signal
from pathlib import Path

import pytest

from telearm.links import avr
from telearm.net.rig import StationRig, read_trace, wait_until
from telearm.servo import Robot

RECORDING = Path(__file__).resolve().parents[2] / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
DETACH_ELF = avr.BUILD_DIR / "telearm-fw-detach.elf"
CYCLES_PER_MS = avr.CPU_HZ // 1000


def _servo_pins() -> list[tuple[str, int]]:
    """(port, bit) of each channel in firmware/src/config.h's kChannelTable (the firmware's own table)."""
    text = (avr.FIRMWARE_DIR / "src" / "config.h").read_text()
    table = text[text.index("kChannelTable[kChannels] = {") :]
    table = table[: table.index("};")]
    return [(p, int(b)) for _, p, b in re.findall(r"\{\s*(\d+)\s*,\s*'([BCD])'\s*,\s*(\d)\s*,", table)]


@pytest.fixture(scope="module")
def firmware() -> Path:
    ok, why = avr.avr_available()
    if not ok:
        pytest.skip(f"the firmware cannot run in simavr here: {why}")
    if not DETACH_ELF.is_file() or not avr.HARNESS.is_file():
        avr.build(("build/telearm-fw-detach.elf", "build/telearm-sim"))
    return DETACH_ELF


def test_the_firmware_follows_the_operator_and_lets_go_when_the_robot_station_dies(
    rig: StationRig, narrow_robot: Robot, firmware: Path
) -> None:
    pins = _servo_pins()
    with avr.avr_session(firmware) as sim:
        robot, robot_out = rig.start_robot(sim.pty, "--watchdog-ms", "300")
        assert rig.wait_robot_ready(robot_out, 60), robot_out.read_text()
        op, _ = rig.start_operator(rig.robot_port, RECORDING)
        assert wait_until(
            lambda: len([r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]) > 60, 40
        )
        kill_cycle = sim.log().last_cycle
        robot.send_signal(signal.SIGKILL)
        robot.wait(timeout=10)
        log = sim.wait_cycle(kill_cycle + 1500 * CYCLES_PER_MS, timeout_s=60)
        op.terminate()
        op.wait(timeout=20)
    # Bytes still in the pty when the host died reach the firmware later (simavr runs behind real time):
    # its watchdog counts from the last byte it received, so that is where the window starts.
    last_rx = max(e.cycle for e in log.uart if e.direction == "R")
    before = [w for p, b in pins for rise, w in log.pulses(p, b) if rise < kill_cycle]
    after_watchdog = [
        rise for p, b in pins for rise, _ in log.pulses(p, b, after_cycle=last_rx + (300 + 40) * CYCLES_PER_MS)
    ]
    assert log.last_cycle > last_rx + 600 * CYCLES_PER_MS  # the window looked at is not empty
    assert len(before) > 8 * 10  # every channel was pulsing while the operator drove it
    assert after_watchdog == []  # and none is once the watchdog time has passed without the host
    # pulse widths the firmware produced stayed within the robot file's limits (0.5 us per 0.045 degree)
    for spec, (p, b) in zip(narrow_robot.servos, pins, strict=True):
        widths_us = [w / (avr.CPU_HZ / 1e6) for _, w in log.pulses(p, b)]
        lo, hi = (spec.pulse_us(a) for a in spec.limits)
        assert all(lo - 2.0 <= w <= hi + 2.0 for w in widths_us), (spec.id, min(widths_us), max(widths_us))

"""Fixtures for the firmware-in-simavr tests: a running simulator, a pyserial port on its pty, and the
servo pin map read from firmware/src/config.h (the firmware's own configuration, not a copy)."""

from __future__ import annotations

import os
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest
import serial

from telearm.links import avr

ROOT = Path(__file__).resolve().parents[2]
CONFIG_H = ROOT / "firmware" / "src" / "config.h"
DETACH_ELF = avr.BUILD_DIR / "telearm-fw-detach.elf"
HOLD_ELF = avr.BUILD_DIR / "telearm-fw-hold.elf"
HANG_ELF = avr.BUILD_DIR / "telearm-fw-hang.elf"
FAST_ELF = avr.BUILD_DIR / "telearm-fw-500k.elf"
FASTEST_ELF = avr.BUILD_DIR / "telearm-fw-1m.elf"
CYCLES_PER_US = avr.CPU_HZ // 1_000_000
FRAME_CYCLES = 20_000 * CYCLES_PER_US


@dataclass(frozen=True)
class Channel:
    id: int
    port: str
    bit: int


def channels() -> list[Channel]:
    """The channel table of config.h: `{id, 'P', bit, ...}` rows inside kChannelTable."""
    text = CONFIG_H.read_text()
    table = text[text.index("kChannelTable[kChannels] = {") :]
    table = table[: table.index("};")]
    rows = re.findall(r"\{\s*(\d+)\s*,\s*'([BCD])'\s*,\s*(\d)\s*,", table)
    return [Channel(int(i), p, int(b)) for i, p, b in rows]


def min_period_us() -> int:
    """config.h kMinPeriodUs as built by default (the #else branch, no TELEARM_MIN_PERIOD_US)."""
    m = re.search(r"#else\s*constexpr uint16_t kMinPeriodUs = (\d+);", CONFIG_H.read_text())
    assert m
    return int(m.group(1))


def busy_pin() -> tuple[str, int]:
    text = CONFIG_H.read_text()
    port = re.search(r"kBusyPort\s*=\s*'([BCD])'", text)
    bit = re.search(r"kBusyBit\s*=\s*(\d)", text)
    assert port and bit
    return port.group(1), int(bit.group(1))


class Firmware:
    """A serial connection to the simulated controller, with the simulator's log at hand."""

    def __init__(self, session: avr.AvrSession, port: serial.Serial) -> None:
        self.session = session
        self.port = port
        self.lines_read = 0

    def readline(self, timeout_s: float = 5.0) -> str:
        self.port.timeout = timeout_s
        raw = self.port.readline()
        if not raw.endswith(b"\n"):
            raise TimeoutError(f"no reply line within {timeout_s} s (got {raw!r})")
        self.lines_read += 1
        return raw.decode("ascii").rstrip("\n")

    def exchange(self, data: bytes) -> list[str]:
        """Writes `data`, then a status query as a sentinel, and returns every line before its POS reply
        (the shared vectors contain no status query, so its reply cannot be one of theirs)."""
        lines, _ = self._exchange(data)
        return lines

    def _exchange(self, data: bytes) -> tuple[list[str], str]:
        self.port.write(data + b"<?>\n")
        lines = []
        while True:
            line = self.readline()
            if line.startswith("POS "):
                return lines, line
            lines.append(line)
            assert len(lines) < 100, lines

    def command(self, line: str) -> str:
        replies = self.exchange(line.encode("ascii") + b"\n")
        assert len(replies) == 1, replies
        return replies[0]

    def pos(self) -> dict[int, tuple[float, float, str]]:
        lines, reply = self._exchange(b"")
        assert lines == [], lines
        out = {}
        for entry in reply[4:].split(" "):
            i, cur, tgt, state = entry.split(":")
            out[int(i)] = (float(cur), float(tgt), state)
        return out

    def reply_cycle(self, nth_from_end: int = 1) -> int:
        """Cycle at which the firmware sent the LF of its nth-from-last reply line."""
        deadline = time.monotonic() + 10.0
        while True:  # the log is flushed every simulated millisecond: wait for it to catch up
            lfs = [e.cycle for e in self.session.log().uart if e.direction == "T" and e.byte == 0x0A]
            if len(lfs) >= self.lines_read:
                return lfs[self.lines_read - nth_from_end]
            if time.monotonic() > deadline:
                raise TimeoutError(f"log has {len(lfs)} reply lines, {self.lines_read} were read")
            time.sleep(0.005)


def ci_strict() -> bool:
    """Under CI (CI set, and not "0" or "false") the firmware suite must run: a skip would hide that it did not."""
    return os.environ.get("CI", "").strip() not in ("", "0", "false", "False", "FALSE")


def _skip_unless_available() -> None:
    ok, why = avr.avr_available()
    if not ok:
        if ci_strict():
            pytest.fail(f"firmware simavr tests cannot run under CI={os.environ['CI']}: {why}", pytrace=False)
        pytest.skip(f"firmware simavr tests skipped: {why}")


@pytest.fixture(scope="session")
def built() -> None:
    _skip_unless_available()
    elfs = (
        "build/telearm-fw.elf",
        "build/telearm-fw-detach.elf",
        "build/telearm-fw-hold.elf",
        "build/telearm-fw-hang.elf",
        "build/telearm-fw-500k.elf",
        "build/telearm-fw-1m.elf",
    )
    avr.build((*elfs, "build/telearm-sim"))


def _open(elf: Path | None, baud: int = 115200) -> Iterator[Firmware]:
    with avr.avr_session(elf, baud=baud) as session:
        port = serial.Serial(session.pty, baud, timeout=5)
        try:
            yield Firmware(session, port)
        finally:
            port.close()


@pytest.fixture(scope="module")
def fw(built: None) -> Iterator[Firmware]:
    """The default firmware (command watchdog action: detach all), one simulator per test module."""
    yield from _open(None)


@pytest.fixture
def fresh_fw(built: None) -> Iterator[Firmware]:
    """A just-powered-up default firmware."""
    yield from _open(None)


@pytest.fixture(scope="module")
def hold_fw(built: None) -> Iterator[Firmware]:
    """The firmware built with TELEARM_TIMEOUT_HOLD (command watchdog action: hold the last pulses)."""
    yield from _open(HOLD_ELF)


@pytest.fixture
def fast_fw(built: None) -> Iterator[Firmware]:
    """The firmware built for 500 kbaud (TELEARM_BAUD=500000), the harness feeding it at that rate."""
    yield from _open(FAST_ELF, baud=500_000)


@pytest.fixture
def fastest_fw(built: None) -> Iterator[Firmware]:
    """The firmware built for 1 Mbaud (TELEARM_BAUD=1000000), the harness feeding it at that rate."""
    yield from _open(FASTEST_ELF, baud=1_000_000)


@pytest.fixture
def hang_fw(built: None) -> Iterator[Firmware]:
    """The test build whose main loop hangs on a BEL byte (TELEARM_TEST_HANG)."""
    yield from _open(HANG_ELF)

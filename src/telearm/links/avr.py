"""The real firmware (``firmware/``) running in simavr, its UART on a pseudo-terminal.

``avr_controller()`` starts ``firmware/build/telearm-sim`` on the firmware ELF and yields the pty path,
which pyserial opens like ``/dev/ttyUSB0``; the simulator stops when the block ends. ``avr_session()``
also exposes the harness's pin-change log (every servo edge with its CPU cycle), which the firmware
tests and ``bench/firmware.py`` read to measure real pulse widths.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

#: The firmware source tree: ``<repo>/firmware`` (override with TELEARM_FIRMWARE_DIR).
FIRMWARE_DIR = Path(os.environ.get("TELEARM_FIRMWARE_DIR", Path(__file__).resolve().parents[3] / "firmware"))
BUILD_DIR = FIRMWARE_DIR / "build"
DEFAULT_ELF = BUILD_DIR / "telearm-fw.elf"
HARNESS = BUILD_DIR / "telearm-sim"
#: ATmega328P clock of the firmware (firmware/src/config.h kCpuHz).
CPU_HZ = 16_000_000


def _missing_tools() -> list[str]:
    missing = []
    if shutil.which("make") is None:
        missing.append("make")
    if shutil.which("avr-g++") is None:
        missing.append("avr-g++ (gcc-avr, avr-libc)")
    if shutil.which("pkg-config") is None or subprocess.run(
        ["pkg-config", "--exists", "simavr"], check=False
    ).returncode != 0:
        missing.append("libsimavr-dev")
    return missing


def avr_available() -> tuple[bool, str]:
    """(True, "") when the firmware can run in simavr here, else (False, what is missing)."""
    if not (FIRMWARE_DIR / "Makefile").is_file():
        return False, f"firmware sources not found at {FIRMWARE_DIR}"
    if DEFAULT_ELF.is_file() and HARNESS.is_file():
        return True, ""
    missing = _missing_tools()
    if missing:
        return False, "missing: " + ", ".join(missing) + " (scripts/install-system-deps.sh installs them)"
    return True, ""


def build(targets: tuple[str, ...] = ("build/telearm-fw.elf", "build/telearm-sim")) -> None:
    """Builds the firmware ELF and the simavr harness (make -C firmware); raises on failure."""
    proc = subprocess.run(
        ["make", "-C", str(FIRMWARE_DIR), "--no-print-directory", *targets],
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"firmware build failed:\n{proc.stdout}\n{proc.stderr}")


@dataclass(frozen=True)
class PinEvent:
    cycle: int
    mono_ns: int
    port: str
    bit: int
    level: int


@dataclass(frozen=True)
class UartEvent:
    cycle: int
    mono_ns: int
    direction: str  # "R": host -> firmware, "T": firmware -> host
    byte: int


@dataclass(frozen=True)
class IrqOff:
    """Interrupts were off for `cycles`, ending at `cycle` (``--irq-off-over``): `pc` is where that began,
    an interrupt vector's byte address (4 bytes a vector, 0 the reset) or the instruction that cleared
    the I flag."""

    cycle: int
    pc: int
    cycles: int


@dataclass
class SimLog:
    """The harness's log, parsed. ``last_cycle`` is the newest cycle seen (heartbeats included)."""

    pins: list[PinEvent] = field(default_factory=list)
    uart: list[UartEvent] = field(default_factory=list)
    resets: list[int] = field(default_factory=list)  # cycles at which the MCU reset
    irq_off: list[IrqOff] = field(default_factory=list)  # only with irq_off_over
    last_cycle: int = 0

    def pulses(self, port: str, bit: int, after_cycle: int = 0) -> list[tuple[int, int]]:
        """(rise_cycle, width_cycles) of every complete high pulse on a pin rising after after_cycle."""
        out: list[tuple[int, int]] = []
        rise: int | None = None
        for e in self.pins:
            if e.port != port or e.bit != bit:
                continue
            if e.level == 1:
                rise = e.cycle
            elif rise is not None:
                if rise > after_cycle:
                    out.append((rise, e.cycle - rise))
                rise = None
        return out

    def edges(self, port: str, bit: int, after_cycle: int = 0) -> list[PinEvent]:
        return [e for e in self.pins if e.port == port and e.bit == bit and e.cycle > after_cycle]


def parse_log(text: str) -> SimLog:
    log = SimLog()
    for line in text.splitlines():
        f = line.split()
        if len(f) < 3:
            continue  # a line still being written
        try:
            cycle, ns = int(f[0]), int(f[1])
            if f[2] == "P" and len(f) == 6:
                log.pins.append(PinEvent(cycle, ns, f[3], int(f[4]), int(f[5])))
            elif f[2] in ("R", "T") and len(f) == 4:
                log.uart.append(UartEvent(cycle, ns, f[2], int(f[3], 16)))
            elif f[2] == "X" and len(f) == 3:
                log.resets.append(cycle)
            elif f[2] == "I" and len(f) == 5:
                log.irq_off.append(IrqOff(cycle, int(f[3], 16), int(f[4])))
            elif f[2] != "H":
                continue
        except ValueError:
            continue
        log.last_cycle = max(log.last_cycle, cycle)
    return log


@dataclass
class AvrSession:
    """A running simulator: its pty path, its log file and its process."""

    pty: str
    log_path: Path
    process: subprocess.Popen[str]

    def log(self) -> SimLog:
        return parse_log(self.log_path.read_text(errors="replace"))

    def wait_cycle(self, cycle: int, timeout_s: float = 30.0) -> SimLog:
        """The log once the simulation has passed `cycle` (heartbeats come every 10 ms simulated)."""
        deadline = time.monotonic() + timeout_s
        while True:
            log = self.log()
            if log.last_cycle >= cycle:
                return log
            if self.process.poll() is not None:
                raise RuntimeError(f"simulator exited with {self.process.returncode}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"simulation did not reach cycle {cycle} (at {log.last_cycle})")
            time.sleep(0.02)


@contextmanager
def avr_session(
    elf: Path | None = None,
    log_path: Path | None = None,
    throttle: bool = True,
    baud: int = 115200,
    irq_off_over: int = 0,
) -> Iterator[AvrSession]:
    """Runs `elf` (default: the built firmware, built first if missing) in simavr for the block.

    `baud` is the rate the harness feeds host bytes at: the one the ELF was built for (firmware's
    config.h kBaud; ``build/telearm-fw-1m.elf`` runs at 1000000). `irq_off_over` > 0 logs every
    stretch of more than that many cycles with interrupts off (``SimLog.irq_off``)."""
    ok, why = avr_available()
    if not ok:
        raise RuntimeError(f"cannot run the firmware in simavr: {why}")
    if elf is None:
        elf = DEFAULT_ELF
        if not elf.is_file() or not HARNESS.is_file():
            build()
    elif not HARNESS.is_file():
        build(("build/telearm-sim",))
    tmpdir = None
    if log_path is None:
        tmpdir = tempfile.TemporaryDirectory(prefix="telearm-sim-")
        log_path = Path(tmpdir.name) / "sim.log"
    cmd = [str(HARNESS), "--elf", str(elf), "--log", str(log_path), "--baud", str(baud)]
    if not throttle:
        cmd.append("--no-throttle")
    if irq_off_over > 0:
        cmd += ["--irq-off-over", str(irq_off_over)]
    err_path = log_path.with_suffix(".stderr")
    with err_path.open("w") as err_file:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err_file, text=True)
    try:
        assert proc.stdout is not None
        pty = proc.stdout.readline().strip()
        if not pty.startswith("/dev/"):
            proc.kill()
            proc.wait(timeout=5)
            err = err_path.read_text(errors="replace").strip()
            raise RuntimeError(f"simulator did not start: {pty!r} {err}")
        yield AvrSession(pty=pty, log_path=log_path, process=proc)
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()
        if tmpdir is not None:
            tmpdir.cleanup()


@contextmanager
def avr_controller(elf: Path | None = None) -> Iterator[str]:
    """The firmware running in simavr for the duration of the block; yields its pty path."""
    with avr_session(elf) as session:
        yield session.pty

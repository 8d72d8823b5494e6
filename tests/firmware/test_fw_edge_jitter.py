"""Servo pulse edges against UART traffic, in simavr: lines and status queries streamed at the firmware
(RX interrupts, the LF's work, replies in flight) while all eight channels pulse, at 115200, 500 kbaud
and 1 Mbaud. A stream lands bytes at every phase of the pulses; what the edges depend on is checked
cycle-exactly, whatever the phase: no code but the servo interrupt keeps interrupts off for longer than
the servo interrupt's lead covers (servo.cpp kMaxBlockCycles, read from the harness's interrupts-off
log), and every pulse is its commanded ticks to within the spin's 3 cycles, never above the limit."""

from __future__ import annotations

import re
import threading
from pathlib import Path

import pytest
import serial

from conftest import CONFIG_H, CYCLES_PER_US, FAST_ELF, FASTEST_ELF, channels
from telearm.links import avr

SERVO_CPP = CONFIG_H.parent / "servo.cpp"
#: ATmega328P vector table, 4 bytes a vector: TIMER1_COMPA is __vector_11, pc 0 the reset (power-up runs
#: with interrupts off until main's sei, a watchdog reset clears the I flag).
TIMER1_COMPA_PC = 11 * 4
RESET_PC = 0
#: a pulse edge lands 3..6 cycles after its compare flag (servo.cpp): a width is off by at most 3
SPIN_CYCLES = 3
TICK_CYCLES = 8  # Timer1 at clk/8: 0.5 us
#: 160.0 is the narrow robot file's limit in tests/net, 180.0 the firmware's hard limit (2500 us)
ANGLES = [90.0, 160.0, 12.3, 180.0, 0.0, 100.5, 3.0, 180.0]


def max_block_cycles() -> int:
    m = re.search(r"static_assert\(kMaxBlockCycles == (\d+)", SERVO_CPP.read_text())
    assert m, "servo.cpp states kMaxBlockCycles"
    return int(m.group(1))


def commanded_ticks(angle: float) -> int:
    """config.h's default map (0.0 deg = 500 us, 180.0 = 2500 us) in ticks, rounded half up as the
    firmware's pulse map is (firmware/README.md: proven equal to the rounded division)."""
    mdeg = round(angle * 1000)
    return 1000 + (mdeg * 4000 + 90_000) // 180_000


def _stream(rounds: int, moves_a_round: int, status: bool) -> bytes:
    moves = "".join(f"<{c.id},{a:.1f},0>" for c, a in zip(channels(), ANGLES, strict=True)) + "\n"
    # move lines (each rebuilds the frame and starts it early; its `OK 8` is sent while the next line
    # arrives) and a status query (a ~120-byte POS reply) a round. At 1 Mbaud no status query: a POS
    # reply amid a continuous stream costs more than the firmware has there, and the lines after it
    # overflow its RX ring (ERR SYNTAX; the firmware before this test did the same).
    return (moves * moves_a_round + ("<?>\n" if status else "")).encode() * rounds


@pytest.mark.parametrize(
    ("elf", "baud", "rounds", "moves_a_round", "status"),
    [(None, 115_200, 30, 2, True), (FAST_ELF, 500_000, 20, 8, True), (FASTEST_ELF, 1_000_000, 120, 1, False)],
    ids=["115200", "500k", "1M"],
)
def test_no_uart_traffic_moves_a_pulse_edge(
    built: None, elf: Path | None, baud: int, rounds: int, moves_a_round: int, status: bool
) -> None:
    limit = max_block_cycles()
    with avr.avr_session(elf, baud=baud, irq_off_over=limit // 2) as session:
        port = serial.Serial(session.pty, baud, timeout=30)
        data = _stream(rounds, moves_a_round, status)
        # written by a thread while this one reads the replies: the pty holds only a few kB each way
        writer = threading.Thread(target=port.write, args=(data,))
        try:
            writer.start()
            replies: list[str] = []
            while len(replies) < (moves_a_round + status) * rounds:
                replies.append(port.readline().decode("ascii"))
                if not replies[-1].endswith("\n"):
                    break  # timed out: the assertion below names it
        finally:
            writer.join(timeout=60)
            port.close()
        log = session.wait_cycle(session.log().last_cycle + 3 * 20_000 * CYCLES_PER_US)
    assert all(r.endswith("\n") for r in replies), f"reply {len(replies)} did not come: {replies[-3:]}"
    assert [r for r in replies if not r.startswith("POS ")] == ["OK 8\n"] * (moves_a_round * rounds)
    rx = [e.cycle for e in log.uart if e.direction == "R"]
    tx = [e.cycle for e in log.uart if e.direction == "T"]
    assert len(rx) == len(data)

    # Everything with interrupts off, but the servo ISR itself and the power-up, fits the lead. The
    # log holds the stretches over limit/2: the UART ISRs and the main loop's atomic blocks are in it,
    # so it is not empty for want of logging.
    others = [s for s in log.irq_off if s.pc not in (TIMER1_COMPA_PC, RESET_PC)]
    assert len(others) > len(data) // 4, len(others)
    too_long = [(hex(s.pc), s.cycles, s.cycle) for s in others if s.cycles > limit]
    assert too_long == [], f"interrupts off over kMaxBlockCycles (pc, cycles, at; avr-objdump -d): {too_long}"

    # and so every pulse is its commanded width while the bytes came in and the replies went out
    first_rx, last_tx = rx[0], tx[-1]
    counted = 0
    for c, angle in zip(channels(), ANGLES, strict=True):
        want = commanded_ticks(angle) * TICK_CYCLES
        pulses = log.pulses(c.port, c.bit)
        during = [w for r, w in pulses if first_rx < r < last_tx]
        assert len(during) >= 5, (c.id, len(during))
        off = [w - want for _, w in pulses if abs(w - want) > SPIN_CYCLES]
        assert off == [], (c.id, angle, off[:10])
        assert max(w for _, w in pulses) <= 2500 * CYCLES_PER_US + SPIN_CYCLES  # config.h max_us
        counted += len(during)
    assert counted >= 8 * 5

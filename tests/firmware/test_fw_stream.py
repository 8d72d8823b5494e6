"""The firmware built for 500 kbaud and 1 Mbaud (build/telearm-fw-500k.elf, build/telearm-fw-1m.elf) against a
continuous stream of 8-servo lines in simavr: every line answered OK, no byte lost to its RX ring, and the
bytes arrived back to back at simavr's UART rate (one per 11-bit byte time after each read), measured in
simulated cycles."""

from __future__ import annotations

import itertools

import pytest

from conftest import CYCLES_PER_US, Firmware, busy_pin, channels

LINES = 120


def _simavr_byte_cycles(baud: int) -> int:
    """simavr's UART model: a byte 11 bits long, rounded down to whole us, counted from the UDR0 read."""
    return (1_000_000 // (baud // 11)) * CYCLES_PER_US


def _stream() -> list[bytes]:
    def line(k: int) -> str:
        moves = (f"<{c.id},{(k * 7 + i * 13) % 1800 / 10:.1f},{(k + i) % 300}>" for i, c in enumerate(channels()))
        return "".join(moves)

    return [(line(k) + "\n").encode() for k in range(LINES)]


@pytest.mark.parametrize(("fixture", "baud"), [("fast_fw", 500_000), ("fastest_fw", 1_000_000)])
def test_keeps_up_with_a_continuous_stream(fixture: str, baud: int, request: pytest.FixtureRequest) -> None:
    fw: Firmware = request.getfixturevalue(fixture)
    assert fw.command("<V>") == "VER telearm-fw 1 8"
    before = fw.session.log().last_cycle
    lines = _stream()
    fw.port.write(b"".join(lines))
    replies = [fw.readline(timeout_s=30) for _ in lines]
    assert replies == ["OK 8"] * LINES  # an RX ring overflow would have spoiled a line (ERR SYNTAX)
    log = fw.session.wait_cycle(fw.session.log().last_cycle + 20_000 * CYCLES_PER_US)
    rx = [e.cycle for e in log.uart if e.direction == "R" and e.cycle > before]
    n = sum(len(x) for x in lines)
    assert len(rx) == n
    # back to back: the firmware read every byte within a few us of its arrival, never stalling simavr
    byte_cycles = _simavr_byte_cycles(baud)
    gaps = [b - a for a, b in itertools.pairwise(rx)]
    mean = (rx[-1] - rx[0]) / (n - 1)
    assert mean <= byte_cycles * 1.15, (mean, byte_cycles)
    assert max(gaps) <= 4 * byte_cycles, max(gaps)
    # and the main loop was busy for less than the time the bytes took (it has slack, it is not just
    # catching up at the end)
    busy = sum(w for r, w in log.pulses(*busy_pin(), after_cycle=rx[0]) if r <= rx[-1])
    assert busy < rx[-1] - rx[0]

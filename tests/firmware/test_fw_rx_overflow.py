"""The 1 Mbaud firmware (build/telearm-fw-1m.elf) with its 256-byte RX ring overflowed on purpose, in simavr:
a continuous stream of 8-servo lines with a status query every few lines. Each POS reply (~120 bytes)
keeps the main loop busy while the bytes keep coming, so the ring fills and the UART interrupt drops
bytes. simavr paces its UART by the firmware's UDR0 reads, so the overflow comes from the firmware's own
work, whatever the simulator's speed against wall time. The firmware may lose lines then, but it must
never apply one the host did not send: every speed is 0 and every line's angle set is its own, so a line
made of two lines' pieces shows as a target set no line had, and a half-applied ramp as a position no
line had. The RX interrupt's full-ring path runs hundreds of times here: it too keeps interrupts off
within servo.cpp kMaxBlockCycles (the harness's interrupts-off log)."""

from __future__ import annotations

import threading

import serial
from test_fw_edge_jitter import RESET_PC, TIMER1_COMPA_PC, max_block_cycles

from conftest import FASTEST_ELF, Firmware, channels
from telearm.links import avr

LINES = 300
STATUS_EVERY = 6
SENTINEL = b"\n<V>\n"  # the LF first ends whatever partial line the stream's end left
VERSION = "VER telearm-fw 1 8"


def _angles(k: int) -> tuple[float, ...]:
    """Line k's angles, tenths of a degree within 0..180: 1801 is prime, so within 1801 lines no two
    lines give a channel the same angle."""
    return tuple(((k * 97 + i * 211) % 1801) / 10 for i in range(len(channels())))


def _line(k: int) -> bytes:
    moves = "".join(f"<{c.id},{a:.1f},0>" for c, a in zip(channels(), _angles(k), strict=True))
    return (moves + "\n").encode()


def _stream() -> bytes:
    out = []
    for k in range(LINES):
        out.append(_line(k))
        if k % STATUS_EVERY == STATUS_EVERY - 1:
            out.append(b"<?>\n")
    return b"".join(out)


def _pos(reply: str) -> tuple[tuple[float, ...], tuple[float, ...], set[str]]:
    entries = [e.split(":") for e in reply[4:].split(" ")]
    assert [int(e[0]) for e in entries] == [c.id for c in channels()], reply
    return tuple(float(e[1]) for e in entries), tuple(float(e[2]) for e in entries), {e[3] for e in entries}


def _replies_until_version(fw: Firmware) -> list[str]:
    """Every reply up to the sentinel's VER line; the sentinel is sent again when no reply came for a
    while (it can itself fall into an overflow gap), which changes nothing but the wait."""
    replies: list[str] = []
    while True:
        try:
            line = fw.readline(timeout_s=10)
        except TimeoutError:
            fw.port.write(SENTINEL)
            continue
        if line == VERSION:
            return replies
        replies.append(line)
        assert len(replies) < 2 * LINES, replies[-5:]


def test_an_overflow_applies_no_line_the_host_did_not_send(built: None) -> None:
    limit = max_block_cycles()
    with avr.avr_session(FASTEST_ELF, baud=1_000_000, irq_off_over=limit // 2) as session:
        port = serial.Serial(session.pty, 1_000_000, timeout=5)
        fw = Firmware(session, port)
        try:
            assert fw.command("<V>") == VERSION
            data = _stream()
            # written by a thread while this one reads the replies: the pty holds only a few kB each way
            writer = threading.Thread(target=lambda: port.write(data + SENTINEL))
            writer.start()
            try:
                replies = _replies_until_version(fw)
            finally:
                writer.join(timeout=120)
        finally:
            port.close()
        log = session.wait_cycle(session.log().last_cycle)
    sent = {_angles(k): k for k in range(LINES)}
    sent[tuple(90.0 for _ in channels())] = -1  # the rest angles: the pins before the first move

    statuses = [_pos(r) for r in replies if r.startswith("POS ")]
    assert len(statuses) >= 5, len(statuses)
    wrong = []
    for current, target, states in statuses:
        # speed 0 everywhere, so the frame on the pins (current) is a whole line's set too: the target's
        # line or one before it (POS comes right after a line, often before that line's frame went
        # out), never a ramp's step between two, never a line made of pieces
        k_target, k_current = sent.get(target, -2), sent.get(current, -2)
        if k_target < 0 or k_current == -2 or k_current > k_target or states != {"A"}:
            wrong.append((current, target, states))
    assert wrong == [], f"{len(wrong)} of {len(statuses)} status replies show a line never sent: {wrong[:3]}"
    answers = [r for r in replies if not r.startswith("POS ")]
    assert set(answers) <= {"OK 8", "ERR SYNTAX"}, sorted(set(answers))
    # the ring did overflow (else this tests nothing): lines were spoiled
    assert "ERR SYNTAX" in answers, f"{len(answers)} answers, all OK: no overflow happened"

    others = [x for x in log.irq_off if x.pc not in (TIMER1_COMPA_PC, RESET_PC)]
    too_long = [(hex(x.pc), x.cycles, x.cycle) for x in others if x.cycles > limit]
    assert too_long == [], f"interrupts off over kMaxBlockCycles (pc, cycles, at; avr-objdump -d): {too_long}"

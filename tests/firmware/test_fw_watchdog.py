"""The command watchdog in the real firmware: EVT TIMEOUT once after `millis` without a move, then detach all
(the default build) or hold (TELEARM_TIMEOUT_HOLD build); the next move re-arms it."""

from __future__ import annotations

from conftest import CYCLES_PER_US, FRAME_CYCLES, Firmware, channels

MS = 1000 * CYCLES_PER_US


def _evt_cycle(fw: Firmware) -> int:
    """Cycle of the LF that ended the EVT TIMEOUT line just read."""
    return fw.reply_cycle(1)


def test_timeout_holds_the_last_pulses_when_so_configured(hold_fw: Firmware) -> None:
    fw = hold_fw
    ch = channels()[0]
    assert fw.command(f"<{ch.id},10.0,0>") == "OK 1"
    fw.session.wait_cycle(fw.reply_cycle(2) + 3 * FRAME_CYCLES)
    # a slow ramp (10 deg/s) that the timeout interrupts
    fw.port.write(f"<W,300><{ch.id},170.0,10>\n".encode())
    assert fw.readline() == "OK 1"
    armed = fw.reply_cycle(1)
    assert fw.readline(timeout_s=10) == "EVT TIMEOUT"
    fired = _evt_cycle(fw)
    # "EVT TIMEOUT\n" is 12 bytes of ~94 us each in simavr's UART model; the watchdog is polled per frame
    delay_ms = (fired - armed) / MS
    assert 300.0 <= delay_ms <= 300.0 + 20.0 + 12 * 0.1 + 2.0, delay_ms
    log = fw.session.wait_cycle(fired + 10 * FRAME_CYCLES)
    widths = [w / CYCLES_PER_US for _, w in log.pulses(ch.port, ch.bit, after_cycle=fired + FRAME_CYCLES)]
    assert len(widths) >= 8
    assert max(widths) - min(widths) <= 1.0, "held: the ramp stopped"
    held_angle = (widths[0] - 500.0) * 180.0 / 2000.0
    assert 11.0 < held_angle < 16.0, held_angle  # ~3 deg along the ramp after 0.3 s
    cur, tgt, state = fw.pos()[ch.id]
    assert state == "A" and cur == tgt and abs(cur - held_angle) <= 0.2
    # once: no second event; a move re-arms it
    assert fw.exchange(b"") == []
    fw.port.write(f"<{ch.id},20.0,0>\n".encode())
    assert fw.readline() == "OK 1"
    assert fw.readline(timeout_s=10) == "EVT TIMEOUT"
    assert fw.command("<W,0>") == "OK 0"


def test_status_and_failed_lines_do_not_rearm(fw: Firmware) -> None:
    assert fw.command("<W,200>") == "OK 0"
    for line in ("<?>", "<1,200.0,0>", "<X,3>"):
        fw.port.write(line.encode() + b"\n")
        fw.readline()
    assert fw.readline(timeout_s=10) == "EVT TIMEOUT"
    assert fw.command("<W,0>") == "OK 0"


def test_timeout_detaches_by_default(fresh_fw: Firmware) -> None:
    fw = fresh_fw
    line = "".join(f"<{c.id},60.0,0>" for c in channels())
    fw.port.write(b"<W,250>" + line.encode() + b"\n")
    assert fw.readline() == "OK 8"
    armed = fw.reply_cycle(1)
    assert fw.readline(timeout_s=10) == "EVT TIMEOUT"
    fired = _evt_cycle(fw)
    assert 250.0 <= (fired - armed) / MS <= 250.0 + 20.0 + 12 * 0.1 + 2.0
    log = fw.session.wait_cycle(fired + 6 * FRAME_CYCLES)
    for c in channels():
        before = log.pulses(c.port, c.bit, after_cycle=armed + FRAME_CYCLES)
        assert before, "it was pulsing"
        assert log.edges(c.port, c.bit, after_cycle=fired + FRAME_CYCLES) == [], c
    assert all(state == "D" for _, _, state in fw.pos().values())


def _config_ms(name: str) -> int:
    import re

    from conftest import CONFIG_H

    m = re.search(rf"{name}\s*=\s*(\d+)", CONFIG_H.read_text())
    assert m, name
    return int(m.group(1))


def test_hardware_watchdog_resets_a_hung_program(hang_fw: Firmware) -> None:
    """A hung main loop (the test build hangs on BEL; the servo interrupt keeps running) is reset by the
    hardware watchdog within its timeout: the firmware comes back powered-up, every servo detached."""
    fw = hang_fw
    ch = channels()[0]
    wdt_ms = _config_ms("kHardwareWatchdogMs")
    others = channels()[1:]  # long pulses on the others: most likely one is high at the reset
    line = f"<{ch.id},60.0,0>" + "".join(f"<{c.id},170.0,0>" for c in others)
    assert fw.command(line) == f"OK {len(others) + 1}"
    moved = fw.reply_cycle(1)
    fw.port.write(b"\x07")
    hung_at = None
    for k in range(1, 50):  # the BEL's arrival, as the simulator logged it
        log = fw.session.wait_cycle(moved + k * FRAME_CYCLES)
        bels = [e.cycle for e in log.uart if e.direction == "R" and e.byte == 0x07]
        if bels:
            hung_at = bels[0]
            break
    assert hung_at is not None, "the BEL never reached the firmware"
    # Up to the reset the last frame is still on the pin (the interrupt runs on); after it, nothing.
    log = fw.session.wait_cycle(hung_at + (wdt_ms + 200) * MS)
    assert len(log.resets) == 1, log.resets
    reset = log.resets[0]
    assert (reset - hung_at) / MS <= wdt_ms * 1.2 + 20.0, "no reset within the watchdog's timeout"
    assert (reset - hung_at) / MS >= wdt_ms * 0.5, "reset much sooner than the watchdog's timeout"
    pulses = log.pulses(ch.port, ch.bit, after_cycle=hung_at)
    want = 500.0 + 2000.0 * 60.0 / 180.0
    # a reset tri-states the pins: a pulse high at that moment ends there, the ones before are whole
    whole = [w / CYCLES_PER_US for c, w in pulses if c + w < reset]
    assert len(whole) >= (reset - hung_at) // FRAME_CYCLES - 1, pulses
    assert all(abs(w - want) <= 2.0 for w in whole), whole
    assert all(c + w <= reset for c, w in pulses), "a pulse went on past the reset"
    assert not log.pulses(ch.port, ch.bit, after_cycle=reset), "detached after the reset"
    for c in channels():
        before = log.edges(c.port, c.bit, after_cycle=hung_at)
        before = [e for e in before if e.cycle < reset]
        if before and before[-1].level == 1:  # high when the reset came: low at that very cycle
            assert [(e.cycle, e.level) for e in log.edges(c.port, c.bit, after_cycle=reset - 1)] == [(reset, 0)], c
        else:
            assert log.edges(c.port, c.bit, after_cycle=reset - 1) == [], c
    # It answers again, as at power-up: detached, and the next move attaches.
    assert all(state == "D" for _, _, state in fw.pos().values())
    assert fw.command(f"<{ch.id},90.0,0>") == "OK 1"
    assert fw.pos()[ch.id][2] == "A"

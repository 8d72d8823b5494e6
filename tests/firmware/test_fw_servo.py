"""Pulses the firmware really produces on its pins in simavr, measured from the pin-change log in CPU
cycles (16 per microsecond): widths, frame period, ramps, detach and power-up."""

from __future__ import annotations

import itertools

from conftest import CYCLES_PER_US, FRAME_CYCLES, Firmware, channels

ANGLES = [90.0, 12.3, 170.0, 45.0, 0.0, 100.5, 3.0, 180.0]


def expected_us(angle: float) -> float:
    return 500.0 + angle * 2000.0 / 180.0  # docs/protocol.md: 0.0 deg = 500 us, 180.0 deg = 2500 us


def test_pulse_widths_match_commanded_angles(fw: Firmware) -> None:
    line = "".join(f"<{c.id},{a:.1f},0>" for c, a in zip(channels(), ANGLES, strict=True))
    assert fw.command(line) == "OK 8"
    start = fw.reply_cycle(2)  # the OK (the POS sentinel came after it)
    log = fw.session.wait_cycle(start + 8 * FRAME_CYCLES)
    worst = 0.0
    for c, a in zip(channels(), ANGLES, strict=True):
        # speed 0 jumps in the next frame: skip one frame to be past the change
        pulses = log.pulses(c.port, c.bit, after_cycle=start + FRAME_CYCLES + FRAME_CYCLES // 2)
        assert len(pulses) >= 5, (c, pulses)
        for _, width in pulses:
            err = abs(width / CYCLES_PER_US - expected_us(a))
            worst = max(worst, err)
            assert err <= 1.0, (c.id, a, width / CYCLES_PER_US, expected_us(a))
        rises = [r for r, _ in pulses]
        for r0, r1 in itertools.pairwise(rises):
            assert abs((r1 - r0) - FRAME_CYCLES) <= 2 * CYCLES_PER_US, "20 ms frame"
    assert worst <= 1.0


def test_pulses_are_sequential(fw: Firmware) -> None:
    line = "".join(f"<{c.id},180.0,0>" for c in channels())
    assert fw.command(line) == "OK 8"
    start = fw.reply_cycle(2)
    log = fw.session.wait_cycle(start + 5 * FRAME_CYCLES)
    after = start + 2 * FRAME_CYCLES
    # all eight at 2500 us fill the whole 20 ms frame; no two channels are high at once
    trains = [log.pulses(c.port, c.bit, after_cycle=after) for c in channels()]
    first = [trains[0][0]]
    for t in trains[1:]:  # the same frame: the pulse rising nearest the previous one's fall
        r0, w0 = first[-1]
        first.append(min(t, key=lambda p, end=r0 + w0: abs(p[0] - end)))
    for (r0, w0), (r1, _) in itertools.pairwise(first):
        # pulse i+1 rises as pulse i falls (the two port stores of one ISR event are 6 cycles apart)
        assert abs(r1 - (r0 + w0)) <= CYCLES_PER_US
    for t in trains:
        assert all(abs(w / CYCLES_PER_US - 2500.0) <= 1.0 for _, w in t)


def test_ramp_takes_the_commanded_time(fw: Firmware) -> None:
    ch = channels()[0]
    assert fw.command(f"<{ch.id},0.0,0>") == "OK 1"
    settle = fw.reply_cycle(2)
    fw.session.wait_cycle(settle + 3 * FRAME_CYCLES)
    assert fw.command(f"<{ch.id},90.0,90>") == "OK 1"  # 90 deg at 90 deg/s: 1 s
    start = fw.reply_cycle(2)
    log = fw.session.wait_cycle(start + 60 * FRAME_CYCLES, timeout_s=60)
    pulses = log.pulses(ch.port, ch.bit, after_cycle=settle + 2 * FRAME_CYCLES)  # a few at 0.0 first
    widths_us = [w / CYCLES_PER_US for _, w in pulses]
    moving = [i for i, w in enumerate(widths_us) if w > expected_us(0.0) + 1.0]
    done = [i for i, w in enumerate(widths_us) if abs(w - expected_us(90.0)) <= 1.0]
    assert moving and done and moving[0] > 0
    first_move, first_done = moving[0], done[0]
    # the ramp runs from the frame on the pins when the line was applied (the one before the first moved
    # pulse: a line's frame may start early, so frames are not all 20 ms apart) at 90 deg/s: 90 deg take
    # 1.000 s, reached in the first frame at or after that ("done" is within 1 us = 0.09 deg = 1 ms of it)
    from_rise = pulses[first_move - 1][0]
    elapsed_s = (pulses[first_done][0] - from_rise) / (CYCLES_PER_US * 1e6)
    assert 1.0 - 0.0015 <= elapsed_s <= 1.0 + 0.0205, elapsed_s
    # linear in time: 1.8 deg (20 us) per 20 ms, i.e. 1 us of pulse per ms between any two pulses
    for i in range(first_move, first_done - 1):
        (r0, _), (r1, _) = pulses[i - 1], pulses[i]
        step_us = widths_us[i] - widths_us[i - 1]
        assert abs(step_us - (r1 - r0) / (1000 * CYCLES_PER_US)) <= 1.0, (i, step_us, (r1 - r0) / CYCLES_PER_US)
    # the first moved pulse starts within two frames of the reply
    assert pulses[first_move][0] - start <= 2 * FRAME_CYCLES
    assert all(abs(w - expected_us(90.0)) <= 1.0 for w in widths_us[first_done:])


def test_pos_reports_current_and_target_while_ramping(fw: Firmware) -> None:
    ch = channels()[1]
    assert fw.command(f"<{ch.id},20.0,0>") == "OK 1"
    fw.session.wait_cycle(fw.reply_cycle(2) + 3 * FRAME_CYCLES)
    assert fw.command(f"<{ch.id},120.0,50>") == "OK 1"  # 2 s
    start = fw.reply_cycle(2)
    fw.session.wait_cycle(start + 25 * FRAME_CYCLES)  # ~0.5 s in
    cur, tgt, state = fw.pos()[ch.id]
    assert state == "A" and tgt == 120.0
    assert 30.0 < cur < 60.0, cur  # ~25 deg along at 50 deg/s
    fw.session.wait_cycle(start + 110 * FRAME_CYCLES, timeout_s=60)
    assert fw.pos()[ch.id] == (120.0, 120.0, "A")


def test_detached_channels_produce_no_pulses(fw: Firmware) -> None:
    line = "".join(f"<{c.id},90.0,0>" for c in channels())
    assert fw.command(line) == "OK 8"
    assert fw.command(f"<X,{channels()[2].id}>") == "OK 1"
    start = fw.reply_cycle(2)
    log = fw.session.wait_cycle(start + 6 * FRAME_CYCLES)
    after = start + 2 * FRAME_CYCLES
    assert log.edges(channels()[2].port, channels()[2].bit, after_cycle=after) == []
    assert len(log.pulses(channels()[3].port, channels()[3].bit, after_cycle=after)) >= 3
    assert fw.command("<X>") == "OK 1"
    start = fw.reply_cycle(2)
    log = fw.session.wait_cycle(start + 6 * FRAME_CYCLES)
    for c in channels():
        assert log.edges(c.port, c.bit, after_cycle=start + 2 * FRAME_CYCLES) == [], c
    assert all(state == "D" for _, _, state in fw.pos().values())


def test_power_up_is_detached_until_first_move(fresh_fw: Firmware) -> None:
    assert fresh_fw.exchange(b"") == []
    log = fresh_fw.session.wait_cycle(10 * FRAME_CYCLES)
    for c in channels():
        assert [e for e in log.edges(c.port, c.bit) if e.level == 1] == [], c
    assert all(state == "D" for _, _, state in fresh_fw.pos().values())
    c = channels()[4]
    assert fresh_fw.command(f"<{c.id},45.0,0>") == "OK 1"
    start = fresh_fw.reply_cycle(2)
    log = fresh_fw.session.wait_cycle(start + 5 * FRAME_CYCLES)
    assert len(log.pulses(c.port, c.bit, after_cycle=start)) >= 3
    for other in channels():
        if other != c:
            assert [e for e in log.edges(other.port, other.bit) if e.level == 1] == [], other

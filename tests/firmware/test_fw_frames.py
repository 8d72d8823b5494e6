"""When frames start in the real firmware: a frame for a newly applied line starts early (before the
next 20 ms tick), yet no channel ever pulses twice within config.h kMinPeriodUs, and ramps keep their
speed in degrees per second however the frames fall. All measured in simulated cycles."""

from __future__ import annotations

import itertools
import time

from conftest import CYCLES_PER_US, FRAME_CYCLES, Firmware, channels, min_period_us

MIN_PERIOD_CYCLES = min_period_us() * CYCLES_PER_US


def _rises(fw: Firmware, after: int, until: int) -> dict[int, list[int]]:
    log = fw.session.wait_cycle(until)
    return {c.id: [r for r, _ in log.pulses(c.port, c.bit, after_cycle=after) if r < until] for c in channels()}


def _lf_cycles(fw: Firmware, after: int) -> list[int]:
    return [e.cycle for e in fw.session.log().uart if e.direction == "R" and e.byte == 0x0A and e.cycle > after]


def test_no_channel_pulses_within_the_minimum_period(fw: Firmware) -> None:
    # all eight jump between the two ends at speed 0, a line every ~3 ms of wall time: every line asks
    # for an early frame, and the pulses of the later channels move by up to 14 ms inside their frame
    start = fw.session.log().last_cycle
    for k in range(40):
        angle = 0.0 if k % 2 else 180.0
        fw.port.write("".join(f"<{c.id},{angle:.1f},0>" for c in channels()).encode() + b"\n")
        time.sleep(0.003)
    for _ in range(40):
        assert fw.readline(timeout_s=20) == "OK 8"
    end = fw.session.log().last_cycle + 3 * FRAME_CYCLES
    rises = _rises(fw, start, end)
    assert all(len(r) >= 10 for r in rises.values()), {k: len(r) for k, r in rises.items()}
    closest = min(b - a for r in rises.values() for a, b in itertools.pairwise(r))
    assert closest >= MIN_PERIOD_CYCLES, closest / CYCLES_PER_US


def test_a_line_starts_its_frame_before_the_next_tick(fw: Firmware) -> None:
    ch = channels()[0]
    assert fw.command(f"<{ch.id},20.0,0>") == "OK 1"
    fw.session.wait_cycle(fw.reply_cycle(2) + 3 * FRAME_CYCLES)
    early = 0
    for k in range(12):
        angle = 100.0 + k
        want_us = 500.0 + angle * 2000.0 / 180.0
        before = fw.session.log().last_cycle
        fw.port.write(f"<{ch.id},{angle:.1f},0>\n".encode())
        assert fw.readline() == "OK 1"
        log = fw.session.wait_cycle(fw.session.log().last_cycle + 2 * FRAME_CYCLES)
        lf = _lf_cycles(fw, before)[0]
        pulses = log.pulses(ch.port, ch.bit, after_cycle=lf - FRAME_CYCLES)
        new_rise, _ = next((r, w) for r, w in pulses if r > lf and abs(w / CYCLES_PER_US - want_us) <= 1.0)
        prev_rise = max(r for r, _ in pulses if r < new_rise)
        # the first frame that starts more than 2.1 ms after the LF carries the new width (servo.cpp takes
        # back a published frame to rebuild it only while its start is more than 1.6 ms ahead) ...
        assert all(r - lf <= 2100 * CYCLES_PER_US for r, _ in pulses if lf < r < new_rise)
        # ... never within the minimum period of the previous pulse, and never later than the next tick
        assert new_rise - prev_rise >= MIN_PERIOD_CYCLES
        assert new_rise - prev_rise <= FRAME_CYCLES + 2 * CYCLES_PER_US
        early += new_rise - prev_rise < FRAME_CYCLES - 500 * CYCLES_PER_US
        time.sleep(0.007 * (k % 4))  # vary the phase of the next line against the frames
    assert early >= 3, early


def test_ramp_speed_holds_while_lines_start_frames_early(fw: Firmware) -> None:
    ch = channels()[2]
    assert fw.command(f"<{ch.id},0.0,0>") == "OK 1"
    fw.session.wait_cycle(fw.reply_cycle(2) + 3 * FRAME_CYCLES)
    # 90 deg at 90 deg/s, the same line resent every ~25 ms as a streaming host does: each one
    # starts a frame early, the ramp still takes 1.0 s from the first line
    start = fw.session.log().last_cycle
    for _ in range(60):
        fw.port.write(f"<{ch.id},90.0,90>\n".encode())
        time.sleep(0.025)
    for _ in range(60):
        assert fw.readline(timeout_s=20) == "OK 1"
    first_lf = _lf_cycles(fw, start)[0]
    log = fw.session.wait_cycle(first_lf + 70 * FRAME_CYCLES, timeout_s=60)
    pulses = log.pulses(ch.port, ch.bit, after_cycle=first_lf)
    done = next(r for r, w in pulses if abs(w / CYCLES_PER_US - 1500.0) <= 1.0)
    # reached 1.0 s after the frame the first line went into (frames are <= 20 ms apart: +- one frame)
    assert abs((done - first_lf) / (CYCLES_PER_US * 1e6) - 1.0) <= 0.021 + 0.002
    # linear in time: 90 deg/s is 1 us of pulse per ms, between any two pulses of the ramp
    moving = [(r, w / CYCLES_PER_US) for r, w in pulses if r < done]  # the last step may be short
    for (r0, w0), (r1, w1) in itertools.pairwise(moving):
        assert abs((w1 - w0) - (r1 - r0) / (1000 * CYCLES_PER_US)) <= 1.0, (r0, w0, r1, w1)


def test_channels_late_in_the_frame_do_not_hold_back_the_first(fw: Firmware) -> None:
    # all eight from 120 to 0 deg: the pulses shrink from 1833 to 500 us, so channel 8 would rise 9 ms
    # sooner in its frame. It alone waits for its minimum period; channel 1's new pulse comes as soon as
    # its own period, the LF and the end of the frame before (14.7 ms long) allow.
    ids = [c.id for c in channels()]
    first, last = channels()[0], channels()[-1]
    want = 500.0
    exercised = 0
    for k in range(10):
        assert fw.command("".join(f"<{i},120.0,0>" for i in ids)) == "OK 8"
        fw.session.wait_cycle(fw.session.log().last_cycle + 3 * FRAME_CYCLES)
        before = fw.session.log().last_cycle
        fw.port.write("".join(f"<{i},0.0,0>" for i in ids).encode() + b"\n")
        assert fw.readline() == "OK 8"
        log = fw.session.wait_cycle(fw.session.log().last_cycle + 3 * FRAME_CYCLES)
        lf = _lf_cycles(fw, before)[0]
        pulses = log.pulses(first.port, first.bit, after_cycle=lf - FRAME_CYCLES)
        new_rise = next(r for r, w in pulses if r > lf and abs(w / CYCLES_PER_US - want) <= 1.0)
        prev_rise = max(r for r, _ in pulses if r < new_rise)
        assert new_rise - prev_rise >= MIN_PERIOD_CYCLES
        # the frame before ends with channel 8's fall (frames never overlap)
        prev_end = next(r + w for r, w in log.pulses(last.port, last.bit, after_cycle=prev_rise))
        # soonest: 15 ms after the previous start, 1.6 ms + the line's work (< 0.7 ms) after the LF, or the
        # previous frame's end; then up to a ms later, to a whole ms after the previous start
        own = prev_rise + 15_000 * CYCLES_PER_US
        others = max(lf + 2_300 * CYCLES_PER_US, prev_end)
        us = [(x - y) / CYCLES_PER_US for x, y in ((new_rise, prev_rise), (new_rise, lf), (prev_end, prev_rise))]
        assert new_rise <= max(own, others) + 1_100 * CYCLES_PER_US, us
        exercised += others < own  # channel 1's own period was what it waited for (channel 8 needed more)
        late = [r for r, _ in log.pulses(last.port, last.bit, after_cycle=lf - FRAME_CYCLES)]
        assert min(b - a for a, b in itertools.pairwise(late)) >= MIN_PERIOD_CYCLES
        time.sleep(0.005 * (k % 4))  # vary the phase of the line against the frames
    # a frame held back for channel 8 would have started ~20 ms after the one before in those lines
    assert exercised >= 1, exercised

"""The frame stamp: drawn and read back exactly, through a real VP8 encoder and decoder, refused when misread."""

from __future__ import annotations

import fractions

import numpy as np
import pytest

from telearm.video import stamp
from telearm.video.camera import pattern_luma


def test_a_stamp_reads_back_exactly_from_a_busy_picture() -> None:
    luma = pattern_luma(320, 240, 7)
    s = stamp.Stamp(123_456_789, 1_765_000_000_123_456 % 2**48)
    stamp.draw(luma, s)
    assert stamp.read(luma) == s


def test_a_misread_block_is_refused_not_reported_as_another_number() -> None:
    luma = pattern_luma(320, 240, 0)
    stamp.draw(luma, stamp.Stamp(5, 1000))
    b = stamp.DEFAULT_BLOCK
    cell = luma[b : 2 * b, 3 * b : 4 * b]
    cell[:] = np.where(cell > 128, stamp.BLACK, stamp.WHITE)  # flip one bit
    assert stamp.read(luma) is None
    assert stamp.read(pattern_luma(320, 240, 0)) is None  # no stamp at all


def test_a_picture_too_small_for_the_stamp_is_refused_by_name() -> None:
    h, w = stamp.size()
    with pytest.raises(ValueError, match=f"at least {w}x{h}"):
        stamp.draw(np.zeros((h - 2, w), np.uint8), stamp.Stamp(0, 0))
    assert stamp.read(np.zeros((h, w - 2), np.uint8)) is None


def test_capture_times_unwrap_to_the_nearest_full_time() -> None:
    period = 2**48
    now = 1_765_000_000_000_000
    assert stamp.unwrap_us((now - 40_000) % period, now) == now - 40_000
    edge = (now // period + 1) * period  # just after a wrap of the 48-bit field
    assert stamp.unwrap_us((edge - 5) % period, edge + 3) == edge - 5
    assert stamp.unwrap_us((edge + 2) % period, edge - 1) == edge + 2


def test_every_stamp_survives_vp8_at_a_low_bit_rate() -> None:
    av = pytest.importorskip("av", reason="the camera channel needs the [video] extra (PyAV)")
    w, h, n = 320, 240, 45
    enc = av.CodecContext.create("libvpx", "w")
    enc.width, enc.height, enc.pix_fmt = w, h, "yuv420p"
    enc.time_base = fractions.Fraction(1, 30)
    enc.bit_rate = 200_000  # below aiortc's 500 kb/s start
    dec = av.CodecContext.create("libvpx", "r")
    sent, got = [], []
    for i in range(n):
        yuv = np.full((h * 3 // 2, w), 128, np.uint8)
        yuv[:h] = pattern_luma(w, h, i)
        s = stamp.Stamp(i, 1_000_000 + 33_333 * i)
        stamp.draw(yuv[:h], s)
        sent.append(s)
        frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
        frame.pts = i
        for packet in [*enc.encode(frame), *([] if i < n - 1 else enc.encode(None))]:
            for out in dec.decode(packet):
                got.append(stamp.read(out.to_ndarray(format="yuv420p")[:h]))
    assert got == sent

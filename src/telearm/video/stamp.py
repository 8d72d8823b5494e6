"""A frame counter and capture time drawn into the picture as black and white blocks, and read back.

The receiver learns a frame's number and capture time from the picture itself, after the encoder, the
network and the decoder: the only honest way to judge order and glass-to-glass latency end to end. The
blocks are large (16 pixels by default) and sit on a white quiet zone, so a lossy codec at an ordinary
bit rate keeps every block's brightness on its side of the middle; a CRC over the payload refuses a
misread instead of reporting a wrong number.

Layout: 96 bits in 8 rows of 12 blocks in the top-left corner, most significant first: the counter
(32 bits), the capture time (wall clock in microseconds, modulo 2**48), a CRC-32's low 16 bits. Works on
the luma plane (an ``(H, W)`` uint8 array, e.g. the first H rows of a yuv420p frame).
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import numpy as np

COLUMNS, ROWS = 12, 8
BITS = COLUMNS * ROWS
TIME_BITS = 48
BLACK, WHITE = 16, 235
DEFAULT_BLOCK = 16


@dataclass(frozen=True)
class Stamp:
    counter: int  # frame number at the camera, from 0
    capture_us: int  # wall clock at capture in microseconds, modulo 2**48 (see :func:`unwrap_us`)


def _payload(counter: int, capture_us: int) -> int:
    return ((counter & 0xFFFFFFFF) << TIME_BITS) | (capture_us & ((1 << TIME_BITS) - 1))


def _crc16(payload: int) -> int:
    return zlib.crc32(payload.to_bytes(10, "big")) & 0xFFFF


def size(block: int = DEFAULT_BLOCK) -> tuple[int, int]:
    """(height, width) in pixels of the stamp with its one-block quiet zone."""
    return (ROWS + 2) * block, (COLUMNS + 2) * block


def draw(luma: np.ndarray, stamp: Stamp, block: int = DEFAULT_BLOCK) -> None:
    """Draw ``stamp`` into ``luma`` (in place) at its top-left corner, on a white quiet zone."""
    h, w = size(block)
    if luma.ndim != 2 or luma.shape[0] < h or luma.shape[1] < w:
        raise ValueError(f"a {block}-pixel stamp needs a picture of at least {w}x{h}, got {luma.shape[::-1]}")
    payload = _payload(stamp.counter, stamp.capture_us)
    word = (payload << 16) | _crc16(payload)
    bits = np.array([(word >> (BITS - 1 - i)) & 1 for i in range(BITS)], dtype=np.uint8).reshape(ROWS, COLUMNS)
    cells = np.where(bits == 1, WHITE, BLACK).astype(np.uint8)
    luma[:h, :w] = WHITE
    luma[block : h - block, block : w - block] = np.kron(cells, np.ones((block, block), dtype=np.uint8))


def read(luma: np.ndarray, block: int = DEFAULT_BLOCK) -> Stamp | None:
    """The stamp drawn into ``luma`` by :func:`draw`, or None when there is none or it was misread."""
    h, w = size(block)
    if luma.ndim != 2 or luma.shape[0] < h or luma.shape[1] < w:
        return None
    grid = luma[block : h - block, block : w - block].astype(np.float32)
    # the middle half of each block: the codec smears edges, not centres
    q = block // 4
    cells = grid.reshape(ROWS, block, COLUMNS, block)[:, q : block - q, :, q : block - q].mean(axis=(1, 3))
    bits = (cells > (BLACK + WHITE) / 2).astype(np.uint8).ravel()
    word = 0
    for b in bits:
        word = (word << 1) | int(b)
    payload, crc = word >> 16, word & 0xFFFF
    if _crc16(payload) != crc:
        return None
    return Stamp(payload >> TIME_BITS, payload & ((1 << TIME_BITS) - 1))


def unwrap_us(capture_us: int, now_us: int) -> int:
    """The full wall-clock time (microseconds) of a stamp's ``capture_us``: the one nearest ``now_us``."""
    period = 1 << TIME_BITS
    base = now_us - (now_us % period) + capture_us
    candidates = (base - period, base, base + period)
    return min(candidates, key=lambda t: abs(t - now_us))

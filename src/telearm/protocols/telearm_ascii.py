"""The telearm ASCII protocol v1 (docs/protocol.md): the paper's ``< servo id + angle + speed >``, made exact.

Both ends live here: :func:`encode_batch` is what the host writes; :class:`LineParser` is the controller's
byte-at-a-time parser (the Python emulator uses it; the firmware's C++ parser implements the same grammar,
and both are checked against ``tests/vectors/protocol.json``); :func:`parse_reply` reads what comes back.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import reduce

import numpy as np
from numpy.typing import NDArray

from telearm.protocols.base import ChannelState, Reply
from telearm.servo_command import ServoCommand

__all__ = ["ChannelState", "Reply", "TelearmAscii", "encode_batch", "parse_reply"]

PROTOCOL_VERSION = 1
MAX_LINE = 255  # bytes before the LF
MAX_FRAMES = 16
MAX_ANGLE_TENTHS = 1800
MAX_SPEED = 1000
MAX_WATCHDOG_MS = 60000


def checksum(body: bytes) -> int:
    """XOR of every byte of a frame's body (between ``<`` and ``*``)."""
    return reduce(lambda a, b: a ^ b, body, 0)


def tenths(angle: float) -> int:
    """Degrees to whole tenths, rounded half away from zero as the spec's canonical form asks.

    The tiny epsilon makes decimal halves that binary floats store just below .x5 (45.55 is 45.54999...)
    round up, as their decimal text does.
    """
    a = float(angle)
    t = math.floor(abs(a) * 10.0 + 0.5 + 1e-9)
    return t if a >= 0 else -t


def _move_body(servo_id: int, angle: float, speed: float) -> str:
    """A move frame's body (between ``<`` and ``>``) in canonical form; ValueError for anything the controller
    would reject."""
    t = tenths(angle)
    spd = round(speed)
    if not 0 <= servo_id <= 99:
        raise ValueError(f"servo id {servo_id} outside 0..99")
    if not 0 <= t <= MAX_ANGLE_TENTHS:
        raise ValueError(f"angle {angle} outside 0.0..180.0")
    if not 0 <= spd <= MAX_SPEED:
        raise ValueError(f"speed {speed} outside 0..{MAX_SPEED}")
    return f"{servo_id},{t // 10}.{t % 10},{spd}"


def encode_move(servo_id: int, angle: float, speed: float, with_checksum: bool = False) -> bytes:
    """One move frame in canonical form; raises ValueError for anything the controller would reject."""
    return _frame(_move_body(servo_id, angle, speed).encode("ascii"), with_checksum)


def _frame(body: bytes, with_checksum: bool) -> bytes:
    if with_checksum:
        return b"<" + body + b"*" + f"{checksum(body):02X}".encode("ascii") + b">"
    return b"<" + body + b">"


def encode_batch(commands: Sequence[ServoCommand], with_checksum: bool = False) -> bytes:
    """One line: all of a frame's moves, applied together by the controller at the LF.

    Without a checksum the line is built as one string and encoded once: the live path sends a line a frame,
    and per-move byte strings cost more than the text."""
    if len(commands) > MAX_FRAMES:
        raise ValueError(f"at most {MAX_FRAMES} commands per line, got {len(commands)}")
    if with_checksum:
        return b"".join(encode_move(c.servo_id, c.angle, c.speed, True) for c in commands) + b"\n"
    return ("".join([f"<{_move_body(c.servo_id, c.angle, c.speed)}>" for c in commands]) + "\n").encode("ascii")


def _xor(text: str) -> int:
    return checksum(text.encode("ascii"))


#: Every move's angle text with its comma ("90.0,") and every speed's text, by whole tenths and whole deg/s:
#: the batch encoder indexes these instead of formatting a number per move (``_move_body``'s canonical form).
_ANGLE_TEXT = np.array([f"{t // 10}.{t % 10}," for t in range(MAX_ANGLE_TENTHS + 1)], dtype=object)
_SPEED_TEXT = [f"{s}" for s in range(MAX_SPEED + 1)]
_ANGLE_XOR = np.array([_xor(a) for a in _ANGLE_TEXT], dtype=np.int64)
_SPEED_XOR = np.array([_xor(s) for s in _SPEED_TEXT], dtype=np.int64)
_SPEED_END = np.array([f"{s}>" for s in _SPEED_TEXT], dtype=object)
_SPEED_STAR = np.array([f"{s}*" for s in _SPEED_TEXT], dtype=object)
_HEX_END = np.array([f"{x:02X}>" for x in range(256)], dtype=object)


def encode_table(
    servo_ids: Sequence[int], angles: NDArray[np.float64], speeds: NDArray[np.float64], with_checksum: bool = False
) -> list[str] | None:
    """:func:`encode_batch` of every frame of a chunk at once, as text: ``angles`` and ``speeds`` (T, S) per
    servo of ``servo_ids``; a servo whose angle is not finite is left out of its frame's line (the pipeline's
    ``only_finite``), a frame with no move is ``""``. The numbers become text by table look-up of the same
    whole tenths and speeds ``_move_body`` computes, so each line is ``encode_batch``'s to the byte (tests hold
    them equal). None when some frame holds a move ``encode_batch`` would refuse (or too many): the caller
    then encodes frame by frame, which raises the error."""
    a = np.asarray(angles, dtype=np.float64)
    v = np.asarray(speeds, dtype=np.float64)
    send = np.isfinite(a)
    if len(servo_ids) > MAX_FRAMES or not all(0 <= int(i) <= 99 for i in servo_ids):
        return None if send.any() else [""] * len(a)
    with np.errstate(invalid="ignore"):
        mag = np.floor(np.abs(a) * 10.0 + 0.5 + 1e-9)  # tenths(), in its order of operations
        t = np.where(a >= 0, mag, -mag)
        spd = np.rint(v)  # round(): half to even, as Python's
        ok = (t >= 0) & (t <= MAX_ANGLE_TENTHS) & (spd >= 0) & (spd <= MAX_SPEED)
    if not ok[send].all():
        return None
    ti = np.where(send, t, 0).astype(np.intp)
    si = np.where(send, spd, 0).astype(np.intp)
    empty = np.full(len(a), "", dtype=object)
    line = empty
    for k, sid in enumerate(int(i) for i in servo_ids):
        head = f"<{sid},"
        piece = head + _ANGLE_TEXT[ti[:, k]]
        if with_checksum:
            cs = _xor(f"{sid},") ^ _ANGLE_XOR[ti[:, k]] ^ _SPEED_XOR[si[:, k]]
            piece = piece + _SPEED_STAR[si[:, k]] + _HEX_END[cs]
        else:
            piece = piece + _SPEED_END[si[:, k]]
        line = line + np.where(send[:, k], piece, empty)
    nl = np.where(send.any(axis=1), "\n", empty)
    return (line + nl).tolist()  # type: ignore[no-any-return]


def encode_status(with_checksum: bool = False) -> bytes:
    return _frame(b"?", with_checksum) + b"\n"


def encode_detach(servo_id: int | None = None, with_checksum: bool = False) -> bytes:
    body = b"X" if servo_id is None else f"X,{servo_id}".encode("ascii")
    return _frame(body, with_checksum) + b"\n"


def encode_watchdog(millis: int, with_checksum: bool = False) -> bytes:
    if not 0 <= millis <= MAX_WATCHDOG_MS:
        raise ValueError(f"watchdog {millis} ms outside 0..{MAX_WATCHDOG_MS}")
    return _frame(f"W,{millis}".encode("ascii"), with_checksum) + b"\n"


# ----------------------------------------------------------------------------------------------------------
# Controller side


@dataclass(frozen=True)
class Move:
    servo_id: int
    tenths: int
    speed: int

    @property
    def angle(self) -> float:
        return self.tenths / 10.0


@dataclass(frozen=True)
class Line:
    """What one received line asks for, once it has passed every check (or the error it failed with)."""

    moves: tuple[Move, ...] = ()
    detach: tuple[int, ...] | None = None  # () means all channels
    watchdog_ms: int | None = None
    status: bool = False
    version: bool = False
    frames: int = 0
    error: str | None = None


class _LineError(Exception):
    def __init__(self, code: str) -> None:
        self.code = code


@dataclass
class LineParser:
    """Byte-at-a-time parser of host lines. ``feed`` returns the completed lines (empty lines are skipped).

    ``ids`` are the controller's configured channel ids; any other id fails its line with ``ID``.
    """

    ids: frozenset[int]
    _buf: bytearray = field(default_factory=bytearray)
    _overflow_error: str | None = None  # set once a line passes MAX_LINE bytes; the rest is discarded

    def feed(self, data: bytes) -> list[Line]:
        out: list[Line] = []
        for b in data:
            if b == 0x0A:
                if self._overflow_error is not None:
                    out.append(Line(error=self._overflow_error))
                else:
                    line = self._parse(bytes(self._buf))
                    if line is not None:
                        out.append(line)
                self._buf.clear()
                self._overflow_error = None
            elif self._overflow_error is None:
                self._buf.append(b)
                if len(self._buf) > MAX_LINE:
                    # The first error in byte order wins: LENGTH only if nothing earlier failed.
                    early = self._parse(bytes(self._buf[:MAX_LINE]), complete=False)
                    self._overflow_error = early.error if early and early.error else "LENGTH"
                    self._buf.clear()
        return out

    def _parse(self, raw: bytes, complete: bool = True) -> Line | None:
        text = raw[:-1] if complete and raw.endswith(b"\r") else raw
        try:
            frames = list(_split_frames(text, complete))
        except _LineError as e:
            return Line(error=e.code)
        if complete and not frames:
            return None
        moves: list[Move] = []
        detach: list[int] | None = None
        watchdog = None
        status = version = False
        try:
            for n, (body, cs) in enumerate(frames, start=1):
                if n > MAX_FRAMES:
                    raise _LineError("FULL")
                kind = _check_frame(body, cs, self.ids)
                if kind[0] in ("status", "version") and len(frames) > 1:
                    raise _LineError("SYNTAX")
                if kind[0] == "move":
                    assert isinstance(kind[1], Move)
                    moves.append(kind[1])
                elif kind[0] == "detach":
                    detach = [] if detach is None else detach
                    if kind[1] is None:
                        detach = [-1]
                    elif -1 not in detach:
                        assert isinstance(kind[1], int)
                        detach.append(kind[1])
                elif kind[0] == "watchdog":
                    assert isinstance(kind[1], int)
                    watchdog = kind[1]
                elif kind[0] == "status":
                    status = True
                else:
                    version = True
        except _LineError as e:
            return Line(error=e.code)
        if not complete:
            return Line()
        det = None if detach is None else (() if -1 in detach else tuple(detach))
        return Line(tuple(moves), det, watchdog, status, version, frames=len(frames))


def _split_frames(text: bytes, complete: bool) -> Iterable[tuple[bytes, bytes | None]]:
    """Frames of a line in byte order: (body, checksum or None). Raises on bytes outside the grammar."""
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c in (0x20, 0x09):
            i += 1
            continue
        if c != 0x3C:  # '<'
            raise _LineError("SYNTAX")
        j = i + 1
        while j < n and text[j] not in (0x3E, 0x3C):  # '>' '<'
            j += 1
        if j == n:
            if complete:
                raise _LineError("SYNTAX")  # LF inside a frame
            # Line cut at MAX_LINE: check what there is of this frame, in byte order.
            _check_partial(text[i + 1 : j])
            return
        if text[j] == 0x3C:
            raise _LineError("SYNTAX")
        inner = text[i + 1 : j]
        if b"*" in inner:
            body, _, cs = inner.partition(b"*")
            yield body, cs
        else:
            yield inner, None
        i = j + 1


def _check_partial(inner: bytes) -> None:
    body = inner.partition(b"*")[0]
    if not body:
        return
    allowed = set(b"0123456789.,?VXW*")
    if any(b not in allowed for b in inner):
        raise _LineError("SYNTAX")


def _number(field_: bytes, digits: int, decimals: int = 0) -> int:
    """A field of 1..digits digits with an optional one-digit decimal; returns it in units of 10**-decimals."""
    whole, dot, frac = field_.partition(b".")
    if not whole or len(whole) > digits or not whole.isdigit():
        raise _LineError("SYNTAX")
    if dot:
        if decimals == 0 or len(frac) != 1 or not frac.isdigit():
            raise _LineError("SYNTAX")
        return int(whole) * 10 + int(frac)
    scale: int = 10**decimals
    return int(whole) * scale


def _check_frame(body: bytes, cs: bytes | None, ids: frozenset[int]) -> tuple[str, object]:
    """Validate one frame in byte order: fields as they end, the checksum at the '>'."""
    kind: tuple[str, object]
    if body == b"?":
        kind = ("status", None)
    elif body == b"V":
        kind = ("version", None)
    elif body[:1] == b"X":
        if body == b"X":
            kind = ("detach", None)
        elif body[:2] == b"X," and body[2:]:
            sid = _number(body[2:], 2)
            if sid not in ids:
                raise _LineError("ID")
            kind = ("detach", sid)
        else:
            raise _LineError("SYNTAX")
    elif body[:2] == b"W,":
        ms = _number(body[2:], 5)
        if ms > MAX_WATCHDOG_MS:
            raise _LineError("RANGE")
        kind = ("watchdog", ms)
    else:
        parts = body.split(b",")
        sid = _number(parts[0], 2)
        if sid not in ids:
            raise _LineError("ID")
        if len(parts) < 2:
            raise _LineError("SYNTAX")
        angle = _number(parts[1], 3, decimals=1)
        if angle > MAX_ANGLE_TENTHS:
            raise _LineError("RANGE")
        if len(parts) != 3:
            raise _LineError("SYNTAX")
        speed = _number(parts[2], 4)
        if speed > MAX_SPEED:
            raise _LineError("RANGE")
        kind = ("move", Move(sid, angle, speed))
    if cs is not None:
        if len(cs) != 2 or any(c not in b"0123456789abcdefABCDEF" for c in cs):
            raise _LineError("SYNTAX")
        if int(cs, 16) != checksum(body):
            raise _LineError("CHECKSUM")
    return kind


# ----------------------------------------------------------------------------------------------------------
# Host side: replies


def parse_reply(line: bytes | str) -> Reply:
    """One controller line (without or with its LF). Raises ValueError on a line outside the grammar."""
    text = (line.decode("ascii", "replace") if isinstance(line, bytes) else line).rstrip("\r\n")
    word, _, rest = text.partition(" ")
    if word == "OK" and rest.isdigit():
        return Reply("OK", count=int(rest), text=text)
    if word == "ERR" and rest:
        return Reply("ERR", code=rest, text=text)
    if word == "EVT" and rest:
        return Reply("EVT", code=rest, text=text)
    if word == "VER":
        return Reply("VER", text=text)
    if word == "POS":
        states = []
        for item in rest.split():
            try:
                sid, cur, tgt, st = item.split(":")
                states.append(ChannelState(int(sid), float(cur), float(tgt), st == "A"))
            except ValueError:
                raise ValueError(f"bad POS entry {item!r} in {text!r}") from None
        return Reply("POS", channels=tuple(states), text=text)
    raise ValueError(f"not a controller reply: {text!r}")


class TelearmAscii:
    """Our firmware's protocol as a :class:`~telearm.protocols.base.WireProtocol`."""

    name = "telearm-ascii"
    max_id = 99
    has_checksum = True
    angle_range = (0.0, 180.0)
    max_speed = float(MAX_SPEED)
    pulse_range_us = (200.0, 2500.0)  # what the firmware's channel table accepts (firmware/src/config.h)
    answers_every_line = True

    def encode(self, commands: Sequence[ServoCommand], checksum: bool = False) -> bytes:
        return encode_batch(commands, checksum)

    def encode_table(
        self, servo_ids: Sequence[int], angles: NDArray[np.float64], speeds: NDArray[np.float64],
        checksum: bool = False,
    ) -> list[str] | None:  # fmt: skip
        """Every frame of a chunk at once (:func:`encode_table`): a stateless protocol can."""
        return encode_table(servo_ids, angles, speeds, checksum)

    def status_query(self, checksum: bool = False) -> bytes | None:
        return encode_status(checksum)

    def parse_reply(self, line: bytes) -> Reply | None:
        return parse_reply(line)

    def watchdog_command(self, millis: int, checksum: bool = False) -> bytes | None:
        return encode_watchdog(millis, checksum)

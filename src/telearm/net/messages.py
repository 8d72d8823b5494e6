"""The two messages between the stations, as JSON objects of a versioned schema (schema/*.json).

``ArmFrame`` (operator -> robot) is the operator's arm state as the operator station computed it: angle
channel values, confidences and channel names at one capture time, with the session id, a sequence number
and the sender's wall-clock time. ``RobotState`` (robot -> operator) is what the robot did with it.
JSON Schema files in ``schema/`` are the contract (docs/network.md); this module checks the same rules by
hand because a general validator costs a few hundred microseconds per frame, and a test keeps both in step.

Decoding never trusts the sender: oversized input, invalid UTF-8 or JSON, duplicate keys, NaN/Infinity
literals, wrong types, out-of-range numbers and mismatched array lengths raise :class:`MessageError`
with a reason that the robot counts. Unknown top-level fields are ignored, so a later version can add
optional fields (for example the operator's segment directions) that older robots skip.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.strict_json import StrictJsonError, loads_object

FloatArray = NDArray[np.float64]

#: The schema version this module reads and writes ("v" in every message).
SCHEMA_VERSION = 1
ARM_KIND, STATE_KIND = "arm", "robot-state"
#: Largest message accepted, in bytes (an 8-channel frame is about 400 bytes).
MAX_MESSAGE = 16 * 1024
MAX_CHANNELS = 64
#: Channel values are degrees; anything beyond this is not an angle (the robot clamps to its limits anyway).
MAX_ABS_VALUE = 1e6
#: Sequence numbers stay below 2**53 so every JSON implementation keeps them exact; nanosecond times need
#: 64 bits (JSON parsers that read numbers as doubles round them, which only blurs a latency figure).
MAX_SEQ = 2**53 - 1
MAX_NS = 2**63 - 1
_ID = re.compile(r"[0-9a-f]{32}\Z")
_CHANNEL = re.compile(r"[A-Za-z0-9_.\-]{1,64}\Z")


class MessageError(ValueError):
    """A message that is not a valid v1 message; ``reason`` is the counter it is filed under."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


@dataclass(frozen=True)
class ArmFrame:
    """One frame of the operator's arm state. ``values`` NaN and ``confidence`` 0 mean "not tracked"."""

    session: str  # 32 hex digits, new for every run of the operator station
    robot: str  # the boot id of the robot station it is addressed to ("" until the operator heard it)
    seq: int  # 0, 1, 2, ... within the session
    sent_ns: int  # the operator's wall clock at sending (shown as latency, never used for timers)
    t: float  # capture time of the skeleton, on the source's own clock (s)
    channels: tuple[str, ...]
    values: FloatArray
    confidence: FloatArray
    mono_ns: int = 0  # the operator's monotonic clock at sending: only differences are used (a frame's age)


@dataclass(frozen=True)
class RobotState:
    """What the robot station is doing, sent back to the operator a few times a second."""

    robot: str  # boot id of this robot station run (random at start)
    seq: int
    sent_ns: int
    session: str = ""  # the operator session it follows ("" none yet)
    mode: str = "waiting"  # waiting, tracking, holding, resting
    echo_seq: int = -1  # newest arm frame accepted (-1: none yet)
    echo_sent_ns: int = 0  # that frame's sent_ns, returned so the operator can time the round trip
    held_ns: int = 0  # robot time between receiving that frame and sending this state
    one_way_ms: float = float("nan")  # receive time minus sent_ns: meaningful only with synchronised clocks
    servo_ids: tuple[int, ...] = ()
    targets: tuple[float, ...] = ()  # degrees last sent per servo (NaN: never sent)
    servo_states: tuple[str, ...] = ()
    dropped: dict[str, int] = field(default_factory=dict)  # arm frames refused, by reason
    link: str = ""  # the serial link's state as its status says
    replies: dict[str, int] = field(default_factory=dict)  # controller replies by kind
    link_drops: int = 0  # command lines the link's rate limit dropped


def new_id() -> str:
    """A fresh random 128-bit id (session ids, robot boot ids)."""
    import secrets

    return secrets.token_hex(16)


# -- encoding -------------------------------------------------------------------------------------------


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def encode_arm(frame: ArmFrame) -> bytes:
    msg = {
        "v": SCHEMA_VERSION,
        "kind": ARM_KIND,
        "session": frame.session,
        "robot": frame.robot,
        "seq": frame.seq,
        "sent_ns": frame.sent_ns,
        "mono_ns": frame.mono_ns,
        "t": frame.t,
        "channels": list(frame.channels),
        "values": [_finite_or_none(v) for v in frame.values.tolist()],
        "confidence": [
            min(max(float(c), 0.0), 1.0) if math.isfinite(c) else 0.0 for c in frame.confidence.tolist()
        ],
    }
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode("utf-8")


def encode_state(state: RobotState) -> bytes:
    msg = {
        "v": SCHEMA_VERSION,
        "kind": STATE_KIND,
        "robot": state.robot,
        "seq": state.seq,
        "sent_ns": state.sent_ns,
        "session": state.session,
        "mode": state.mode,
        "echo_seq": state.echo_seq,
        "echo_sent_ns": state.echo_sent_ns,
        "held_ns": state.held_ns,
        "one_way_ms": _finite_or_none(state.one_way_ms),
        "servo_ids": list(state.servo_ids),
        "targets": [_finite_or_none(v) for v in state.targets],
        "servo_states": list(state.servo_states),
        "dropped": dict(state.dropped),
        "link": state.link,
        "replies": dict(state.replies),
        "link_drops": state.link_drops,
    }
    return json.dumps(msg, separators=(",", ":"), allow_nan=False).encode("utf-8")


# -- decoding -------------------------------------------------------------------------------------------


def parse_message(
    data: bytes, kind: str, limit: int = MAX_MESSAGE, version: int = SCHEMA_VERSION
) -> dict[str, Any]:
    """The JSON object of a message of ``kind`` and schema ``version``, at most ``limit`` bytes; MessageError
    otherwise. Shared with the camera channel's signalling, which has its own kinds, size and version."""
    try:
        msg = loads_object(data, limit)
    except StrictJsonError as e:
        raise MessageError(e.reason, e.detail) from None
    v = msg.get("v")
    if isinstance(v, bool) or v != version:
        raise MessageError("bad_version", f"v = {v!r}, expected {version}"[:120])
    if msg.get("kind") != kind:
        raise MessageError("bad_kind", f"kind = {msg.get('kind')!r}, expected {kind!r}"[:120])
    return msg


def checked_int(msg: dict[str, Any], key: str, lo: int, hi: int) -> int:
    v = msg.get(key)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise MessageError("bad_value", f"{key!r} must be an integer {lo}..{hi}, got {v!r}"[:120])
    return v


def _float(v: Any, what: str, bound: float) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise MessageError("bad_value", f"{what} is not a number: {v!r}"[:120])
    f = float(v)
    if not math.isfinite(f) or abs(f) > bound:
        raise MessageError("bad_value", f"{what} = {v!r} is out of range"[:120])
    return f


def checked_id(msg: dict[str, Any], key: str, allow_empty: bool = False) -> str:
    v = msg.get(key)
    if not isinstance(v, str) or not (_ID.match(v) or (allow_empty and v == "")):
        raise MessageError("bad_id", f"{key!r} must be 32 lower-case hex digits, got {v!r}"[:120])
    return v


def _list(msg: dict[str, Any], key: str, n: int | None = None) -> list[Any]:
    v = msg.get(key)
    if not isinstance(v, list) or len(v) > MAX_CHANNELS or (n is not None and len(v) != n):
        want = f"{n} items" if n is not None else f"at most {MAX_CHANNELS} items"
        raise MessageError("bad_shape", f"{key!r} must be a list of {want}"[:120])
    return v


def decode_arm(data: bytes) -> ArmFrame:
    """One arm frame from the wire, or :class:`MessageError`."""
    msg = parse_message(data, ARM_KIND)
    channels = _list(msg, "channels")
    if not channels or not all(isinstance(c, str) and _CHANNEL.match(c) for c in channels):
        raise MessageError("bad_channels", "'channels' must be non-empty names like 'right.alpha'")
    if len(set(channels)) != len(channels):
        raise MessageError("bad_channels", "'channels' repeats a name")
    n = len(channels)
    values = np.array(
        [
            np.nan if v is None else _float(v, f"values[{i}]", MAX_ABS_VALUE)
            for i, v in enumerate(_list(msg, "values", n))
        ]
    )
    conf = np.array([_float(c, f"confidence[{i}]", 1.0) for i, c in enumerate(_list(msg, "confidence", n))])
    if np.any(conf < 0.0):
        raise MessageError("bad_value", "confidence must be within 0..1")
    return ArmFrame(
        session=checked_id(msg, "session"),
        robot=checked_id(msg, "robot", allow_empty=True),
        seq=checked_int(msg, "seq", 0, MAX_SEQ),
        sent_ns=checked_int(msg, "sent_ns", 0, MAX_NS),
        t=_float(msg.get("t"), "t", 1e12),
        channels=tuple(channels),
        values=values,
        confidence=conf,
        mono_ns=checked_int(msg, "mono_ns", 0, MAX_NS),
    )


def _counts(msg: dict[str, Any], key: str) -> dict[str, int]:
    v = msg.get(key, {})
    if not isinstance(v, dict) or len(v) > MAX_CHANNELS:
        raise MessageError("bad_shape", f"{key!r} must be an object of counts")
    out = {}
    for k, c in v.items():
        if not isinstance(k, str) or len(k) > 64 or isinstance(c, bool) or not isinstance(c, int) or c < 0:
            raise MessageError("bad_value", f"{key!r} must map names to counts")
        out[k] = c
    return out


def decode_state(data: bytes) -> RobotState:
    """One robot state from the wire, or :class:`MessageError` (the operator only displays it)."""
    msg = parse_message(data, STATE_KIND)
    ids = _list(msg, "servo_ids")
    n = len(ids)
    targets = _list(msg, "targets", n)
    states = _list(msg, "servo_states", n)
    if not all(isinstance(i, int) and not isinstance(i, bool) and 0 <= i <= 255 for i in ids):
        raise MessageError("bad_value", "'servo_ids' must be integers 0..255")
    if not all(isinstance(s, str) and len(s) <= 16 for s in states):
        raise MessageError("bad_value", "'servo_states' must be short names")
    mode, link = msg.get("mode"), msg.get("link", "")
    if not isinstance(mode, str) or len(mode) > 16 or not isinstance(link, str) or len(link) > 64:
        raise MessageError("bad_value", "'mode' and 'link' must be short strings")
    one_way = msg.get("one_way_ms")
    return RobotState(
        robot=checked_id(msg, "robot"),
        seq=checked_int(msg, "seq", 0, MAX_SEQ),
        sent_ns=checked_int(msg, "sent_ns", 0, MAX_NS),
        session=checked_id(msg, "session", allow_empty=True),
        mode=mode,
        echo_seq=checked_int(msg, "echo_seq", -1, MAX_SEQ),
        echo_sent_ns=checked_int(msg, "echo_sent_ns", 0, MAX_NS),
        held_ns=checked_int(msg, "held_ns", 0, MAX_NS),
        one_way_ms=float("nan") if one_way is None else _float(one_way, "one_way_ms", 1e9),
        servo_ids=tuple(ids),
        targets=tuple(float("nan") if v is None else _float(v, "targets", 1e6) for v in targets),
        servo_states=tuple(states),
        dropped=_counts(msg, "dropped"),
        link=link,
        replies=_counts(msg, "replies"),
        link_drops=checked_int(msg, "link_drops", 0, MAX_NS),
    )

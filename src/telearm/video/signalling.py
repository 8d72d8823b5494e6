"""The camera channel's signalling: a WebRTC offer from the operator, the robot's answer, over Zenoh.

They ride on the stations' authenticated Zenoh session (QUIC, mutual TLS), so the SDP, and with it the
DTLS fingerprints that authenticate the media, comes only from a station of the same CA. They have their
own key expressions and a low priority: the arm frames (``Priority.INTERACTIVE_HIGH``) never queue behind
them, and the media itself never touches Zenoh (its own UDP sockets, DTLS-SRTP). aiortc gathers every ICE
candidate before it writes its SDP, so one offer and one answer carry the candidates too.

Messages are JSON objects read strictly (:mod:`telearm.strict_json`), version 1:

* offer (operator -> robot, ``telearm/<name>/video/offer``): ``session`` (the operator's run), ``offer``
  (its number within the session: a retry is a new number), ``sdp``;
* answer (robot -> operator, ``telearm/<name>/video/answer``): the same ``session`` and ``offer``,
  ``robot`` (boot id), and ``sdp``, or ``error`` (why the robot would not answer) with an empty ``sdp``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

from telearm.errors import ExtraMissingError
from telearm.net.messages import MessageError, checked_id, checked_int, parse_message
from telearm.net.transport import HINT

SCHEMA_VERSION = 1
MAX_SIGNAL = 64 * 1024  # an SDP with a few candidates is 2-6 KiB
MAX_SDP = 60_000
MAX_OFFER = 2**31 - 1


def offer_key(robot_name: str) -> str:
    return f"telearm/{robot_name}/video/offer"


def answer_key(robot_name: str) -> str:
    return f"telearm/{robot_name}/video/answer"


@dataclass(frozen=True)
class Offer:
    session: str
    offer: int
    sdp: str


@dataclass(frozen=True)
class Answer:
    session: str
    offer: int
    robot: str
    sdp: str
    error: str = ""


def encode_offer(o: Offer) -> bytes:
    msg = {"v": SCHEMA_VERSION, "kind": "video-offer", "session": o.session, "offer": o.offer, "sdp": o.sdp}
    return json.dumps(msg, separators=(",", ":")).encode()


def encode_answer(a: Answer) -> bytes:
    msg: dict[str, Any] = {
        "v": SCHEMA_VERSION, "kind": "video-answer", "session": a.session, "offer": a.offer, "robot": a.robot,
        "sdp": a.sdp,
    }  # fmt: skip
    if a.error:
        msg["error"] = a.error[:200]
    return json.dumps(msg, separators=(",", ":")).encode()


def _text(msg: dict[str, Any], key: str, limit: int, required: bool = True) -> str:
    v = msg.get(key, None if required else "")
    if not isinstance(v, str) or len(v) > limit:
        raise MessageError("bad_value", f"{key!r} must be text of at most {limit} characters"[:120])
    return v


def decode_offer(data: bytes) -> Offer:
    """An :class:`Offer`, or :class:`MessageError` naming what is wrong (never anything else)."""
    msg = parse_message(data, "video-offer", MAX_SIGNAL, SCHEMA_VERSION)
    sdp = _text(msg, "sdp", MAX_SDP)
    if not sdp.startswith("v=0"):
        raise MessageError("bad_sdp", "'sdp' is not a session description (must start with v=0)")
    return Offer(checked_id(msg, "session"), checked_int(msg, "offer", 0, MAX_OFFER), sdp)


def decode_answer(data: bytes) -> Answer:
    """An :class:`Answer`, or :class:`MessageError` naming what is wrong (never anything else)."""
    msg = parse_message(data, "video-answer", MAX_SIGNAL, SCHEMA_VERSION)
    sdp = _text(msg, "sdp", MAX_SDP)
    error = _text(msg, "error", 200, required=False)
    if not error and not sdp.startswith("v=0"):
        raise MessageError("bad_sdp", "'sdp' is not a session description (must start with v=0)")
    return Answer(
        checked_id(msg, "session"), checked_int(msg, "offer", 0, MAX_OFFER), checked_id(msg, "robot"), sdp, error
    )


def signal_publisher(session: Any, key: str) -> Any:
    """A publisher for signalling: reliable (an offer is worth its retransmission), low priority, so the
    arm frames' queue never waits behind it."""
    try:
        import zenoh
    except ImportError:
        raise ExtraMissingError(HINT) from None
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.DROP,
        reliability=zenoh.Reliability.RELIABLE,
        priority=zenoh.Priority.DATA_LOW,
    )

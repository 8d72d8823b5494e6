"""The camera channel's offer and answer messages: read back exactly, anything else refused with a reason."""

from __future__ import annotations

import json

import pytest

from telearm.net.messages import MessageError
from telearm.video.signalling import (
    MAX_SIGNAL,
    Answer,
    Offer,
    answer_key,
    decode_answer,
    decode_offer,
    encode_answer,
    encode_offer,
    offer_key,
)

SESSION, BOOT = "a" * 32, "b" * 32
SDP = "v=0\r\no=- 1 1 IN IP4 127.0.0.1\r\n"


def test_offers_and_answers_read_back_exactly() -> None:
    o = Offer(SESSION, 3, SDP)
    assert decode_offer(encode_offer(o)) == o
    a = Answer(SESSION, 3, BOOT, SDP)
    assert decode_answer(encode_answer(a)) == a
    refused = Answer(SESSION, 4, BOOT, "", "offer refused: no video section")
    assert decode_answer(encode_answer(refused)) == refused
    assert offer_key("r2") == "telearm/r2/video/offer" and answer_key("r2") == "telearm/r2/video/answer"


def _offer(**change: object) -> bytes:
    msg: dict[str, object] = {"v": 1, "kind": "video-offer", "session": SESSION, "offer": 1, "sdp": SDP}
    msg.update(change)
    return json.dumps({k: v for k, v in msg.items() if v is not None}).encode()


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"\xff", "bad_json"),
        (b"[1]", "not_object"),
        (b'{"v": 1, "v": 1}', "duplicate_key"),
        (b" " * (MAX_SIGNAL + 1), "oversized"),
        (_offer(v=2), "bad_version"),
        (_offer(kind="video-answer"), "bad_kind"),
        (_offer(session="A" * 32), "bad_id"),
        (_offer(offer=-1), "bad_value"),
        (_offer(offer=True), "bad_value"),
        (_offer(sdp=7), "bad_value"),
        (_offer(sdp="v=0" + "x" * 60_000), "bad_value"),
        (_offer(sdp="hello"), "bad_sdp"),
    ],
)
def test_a_bad_offer_is_refused_with_its_reason(data: bytes, reason: str) -> None:
    with pytest.raises(MessageError) as e:
        decode_offer(data)
    assert e.value.reason == reason


def test_an_answer_needs_a_robot_id_and_a_description_or_an_error() -> None:
    good = json.loads(encode_answer(Answer(SESSION, 1, BOOT, SDP)))
    for change, reason in [({"robot": ""}, "bad_id"), ({"sdp": ""}, "bad_sdp"), ({"error": 5}, "bad_value")]:
        with pytest.raises(MessageError) as e:
            decode_answer(json.dumps(good | change).encode())
        assert e.value.reason == reason


def test_a_pages_mdns_candidates_are_dropped_and_the_rest_kept() -> None:
    from telearm.video.page_camera import without_mdns_candidates

    sdp = "\r\n".join([
        "v=0", "m=video 9 UDP/TLS/RTP/SAVPF 96",
        "a=candidate:1 1 udp 2113937151 0b6c3d2e-1111-4a2b-9c3d-123456789abc.local 50000 typ host",
        "a=candidate:2 1 udp 2113937151 127.0.0.1 50001 typ host", "a=end-of-candidates", "",
    ])  # fmt: skip
    kept = without_mdns_candidates(sdp).split("\r\n")
    assert [ln for ln in kept if ln.startswith("a=candidate")] == [
        "a=candidate:2 1 udp 2113937151 127.0.0.1 50001 typ host"
    ]
    assert kept[:2] == ["v=0", "m=video 9 UDP/TLS/RTP/SAVPF 96"] and kept[-2:] == ["a=end-of-candidates", ""]

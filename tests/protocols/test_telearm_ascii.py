"""Host encoder and controller parser against the shared vectors (the firmware reads the same file)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from telearm.protocols.telearm_ascii import (
    LineParser,
    checksum,
    encode_batch,
    encode_detach,
    encode_move,
    encode_status,
    parse_reply,
)
from telearm.servo_command import ServoCommand

VECTORS = json.loads((Path(__file__).parents[1] / "vectors" / "protocol.json").read_text())
IDS = frozenset(VECTORS["controller_config"]["ids"])


def reply_for(line) -> str | None:
    """The reply the controller owes a line, per docs/protocol.md (status/version need channel state)."""
    if line.error:
        return f"ERR {line.error}"
    if line.version:
        return f"VER telearm-fw 1 {VECTORS['controller_config']['channels']}"
    if line.status:
        return None
    return f"OK {len(line.moves) + (1 if line.detach is not None else 0)}"


@pytest.mark.parametrize("vec", VECTORS["encode"], ids=lambda v: v["name"])
def test_encode_vectors(vec: dict) -> None:
    cmds = [ServoCommand(c["id"], c["angle"], 0.0, c["speed"]) for c in vec["commands"]]
    assert encode_batch(cmds, with_checksum=vec["checksum"]) == vec["bytes"].encode("ascii")


@pytest.mark.parametrize("vec", VECTORS["encode"], ids=lambda v: v["name"])
def test_encoded_bytes_decode_back(vec: dict) -> None:
    (line,) = LineParser(frozenset(range(100))).feed(vec["bytes"].encode("ascii"))
    assert line.error is None
    got = [(m.servo_id, m.angle, m.speed) for m in line.moves]
    want = [(c["id"], round(c["angle"] + 1e-9, 1), c["speed"]) for c in vec["commands"]]
    assert got == want


@pytest.mark.parametrize("vec", VECTORS["controller"], ids=lambda v: v["name"])
def test_controller_vectors(vec: dict) -> None:
    parser = LineParser(IDS)
    lines = parser.feed(vec["input"].encode("ascii"))
    replies = [reply_for(line) for line in lines]
    assert replies == vec["replies"]
    applied = [
        {"id": m.servo_id, "angle": m.angle, "speed": m.speed} for ln in lines if not ln.error for m in ln.moves
    ]
    assert applied == vec["applied"]
    if "detached" in vec:
        det = next(ln.detach for ln in lines if ln.detach is not None)
        assert det == (() if vec["detached"] == "all" else tuple(vec["detached"]))
    if "watchdog_ms" in vec:
        assert lines[0].watchdog_ms == vec["watchdog_ms"]


def test_parser_is_byte_at_a_time() -> None:
    data = b"<1,90.0,60*20><2,45.5,0>\n<1,9x\n<3,1.0,1>\n"
    whole = LineParser(IDS).feed(data)
    p = LineParser(IDS)
    pieces = [ln for b in data for ln in p.feed(bytes([b]))]
    assert pieces == whole
    assert [ln.error for ln in whole] == [None, "SYNTAX", None]


def test_checksum_is_xor_of_body() -> None:
    assert checksum(b"1,90.0,60") == 0x20
    assert encode_move(1, 90.0, 60, with_checksum=True) == b"<1,90.0,60*20>"


@pytest.mark.parametrize(("sid", "angle", "speed"), [(100, 90, 0), (1, 180.06, 0), (1, -0.1, 0), (1, 90, 1001)])
def test_encoder_refuses_what_the_controller_would_reject(sid: int, angle: float, speed: float) -> None:
    with pytest.raises(ValueError):
        encode_move(sid, angle, speed)


def test_other_frames() -> None:
    assert encode_status() == b"<?>\n"
    assert encode_detach() == b"<X>\n"
    assert encode_detach(2, with_checksum=True) == b"<X,2*46>\n"


def test_parse_replies() -> None:
    assert parse_reply(b"OK 8\n").count == 8
    assert parse_reply("ERR RANGE").code == "RANGE"
    pos = parse_reply("POS 1:90.0:120.0:A 2:0.0:0.0:D")
    assert [(c.servo_id, c.current, c.target, c.attached) for c in pos.channels] == [
        (1, 90.0, 120.0, True),
        (2, 0.0, 0.0, False),
    ]
    with pytest.raises(ValueError):
        parse_reply("HELLO")

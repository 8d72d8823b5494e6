"""Host encoder and controller parser against the shared vectors (the firmware reads the same file)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from telearm.protocols.base import ChannelState, Reply
from telearm.protocols.telearm_ascii import (
    LineParser,
    TelearmAscii,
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


def _cs(body: bytes) -> bytes:
    return b"%02X" % checksum(body)


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        (b"<1,180.0,1000>", "moves 1"),
        (b" <1,90.0,10>\t<2,0,0> ", "moves 2"),  # blanks and tabs between frames
        (b"<1,90.0,10*" + _cs(b"1,90.0,10").lower() + b">", "moves 1"),  # either case of hex
        (b"<?>", "status"),
        (b"<V>", "version"),
        (b"<X>", "detach all"),
        (b"<X,3><X,4>", "detach 3 4"),
        (b"<W,60000>", "watchdog 60000"),
        (b"<W,0>", "watchdog 0"),
        (b"<1,90.0>", "SYNTAX"),
        (b"<1>", "SYNTAX"),
        (b"<1,90.0,10,5>", "SYNTAX"),
        (b"<100,90.0,10>", "SYNTAX"),  # ids have 1..2 digits
        (b"<1,1000.0,10>", "SYNTAX"),  # angles 1..3 digits
        (b"<1,90.0,12345>", "SYNTAX"),  # speeds 1..4 digits
        (b"<W,123456>", "SYNTAX"),  # watchdog 1..5 digits
        (b"<1,90.05,10>", "SYNTAX"),
        (b"<1,90,1.5>", "SYNTAX"),  # a speed has no decimals
        (b"<X,>", "SYNTAX"),
        (b"<X1>", "SYNTAX"),
        (b"<X,123>", "SYNTAX"),
        (b"<1,90.0,10<2,90.0,10>", "SYNTAX"),
        (b"<1,90.0,10", "SYNTAX"),  # the LF came inside a frame
        (b"1,90.0,10", "SYNTAX"),
        (b"<1,90.0,10*4>", "SYNTAX"),
        (b"<1,90.0,10*GG>", "SYNTAX"),
        (b"<1,90.0,10*" + _cs(b"1,90.0,10") + b"*00>", "SYNTAX"),
        (b"<?><1,90.0,10>", "SYNTAX"),  # a status query stands alone
        (b"<9,90.0,10>", "ID"),
        (b"<X,9>", "ID"),
        (b"<9>", "ID"),  # the id is checked as soon as it ends
        (b"<1,180.1,10>", "RANGE"),
        (b"<1,90.0,1001>", "RANGE"),
        (b"<W,60001>", "RANGE"),
        (b"<1,90.0,10*00>", "CHECKSUM"),
    ],
)
def test_parser_accepts_the_grammar_and_names_the_first_error(line: bytes, expected: str) -> None:
    (got,) = LineParser(IDS).feed(line + b"\n")
    if got.error is not None:
        assert got.error == expected
        return
    if expected.startswith("moves"):
        assert len(got.moves) == int(expected.split()[1]) and got.moves[0].servo_id == 1
    elif expected == "status":
        assert got.status and not got.version and got.moves == ()
    elif expected == "version":
        assert got.version and not got.status
    elif expected.startswith("detach"):
        assert got.detach == (() if expected == "detach all" else (3, 4))
    else:
        assert got.watchdog_ms == int(expected.split()[1])
    assert expected[0].islower(), f"expected {expected}, the line was accepted"


def test_a_line_cut_at_the_limit_reports_the_first_error_in_byte_order() -> None:
    from telearm.protocols.telearm_ascii import MAX_LINE

    long_good = b"<1,90.0,10>" * (MAX_LINE // 11 + 2)
    (line,) = LineParser(IDS).feed(long_good + b"\n")
    assert line.error == "FULL"  # the 17th frame ends long before the 255th byte
    bad_inside = b"<1,90.0,10>" * 3 + b"<1,9a" + b"0" * MAX_LINE
    (line,) = LineParser(IDS).feed(bad_inside + b"\n")
    assert line.error == "SYNTAX"  # the 'a' comes before the length runs out
    cut_frame = b"<1,90.0,10>" * 3 + b"<1," + b"9" * MAX_LINE
    (line,) = LineParser(IDS).feed(cut_frame + b"\n")
    assert line.error == "LENGTH"  # nothing wrong before the cut


def test_encoders_refuse_what_the_controller_would_and_default_to_no_checksum() -> None:
    from telearm.protocols.telearm_ascii import MAX_FRAMES, encode_watchdog

    assert encode_move(0, 0.0, 0) == b"<0,0.0,0>" and encode_move(99, 180.0, 1000) == b"<99,180.0,1000>"
    assert encode_watchdog(0) == b"<W,0>\n" and encode_watchdog(60000) == b"<W,60000>\n"
    assert encode_watchdog(250, True) == b"<W,250*" + _cs(b"W,250") + b">\n"
    assert encode_status() == b"<?>\n" and encode_status(True) == b"<?*3F>\n"
    assert encode_detach(3, True) == b"<X,3*" + _cs(b"X,3") + b">\n"
    for bad, message in [((100, 90.0, 10), "servo id 100 outside 0..99"), ((-1, 90.0, 10), "servo id -1"),
                         ((1, 180.06, 10), "angle 180.06 outside 0.0..180.0"),
                         ((1, 90.0, 1000.6), "speed 1000.6 outside 0..1000")]:  # fmt: skip
        with pytest.raises(ValueError, match=f"^{message}"):
            encode_move(*bad)
    for ms in (-1, 60001):
        with pytest.raises(ValueError, match=rf"^watchdog {ms} ms outside 0\.\.60000$"):
            encode_watchdog(ms)
    cmds = [ServoCommand(1, 90.0, 1500.0, 10.0)] * MAX_FRAMES
    assert encode_batch(cmds).count(b"<") == MAX_FRAMES
    with pytest.raises(ValueError, match=rf"^at most {MAX_FRAMES} commands per line, got {MAX_FRAMES + 1}$"):
        encode_batch([*cmds, cmds[0]])
    assert b"*" not in encode_batch(cmds[:1])


@pytest.mark.parametrize(
    ("line", "reply"),
    [
        (b"OK 3\n", Reply("OK", count=3, text="OK 3")),
        (b"OK 0\r\n", Reply("OK", count=0, text="OK 0")),
        ("ERR SYNTAX", Reply("ERR", code="SYNTAX", text="ERR SYNTAX")),
        (b"EVT WATCHDOG\n", Reply("EVT", code="WATCHDOG", text="EVT WATCHDOG")),
        (b"VER telearm-fw 1 8\n", Reply("VER", text="VER telearm-fw 1 8")),
        (b"POS 1:90.0:95.5:A 12:0.0:0.0:D\n", Reply("POS", text="POS 1:90.0:95.5:A 12:0.0:0.0:D", channels=(
            ChannelState(1, 90.0, 95.5, True), ChannelState(12, 0.0, 0.0, False)))),
        (b"POS\n", Reply("POS", text="POS")),
    ],
)  # fmt: skip
def test_replies_are_read_exactly(line: bytes | str, reply: Reply) -> None:
    assert parse_reply(line) == reply
    if isinstance(line, bytes):
        assert TelearmAscii().parse_reply(line) == reply


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (b"OK\n", "not a controller reply: 'OK'"),
        (b"OK three\n", "not a controller reply: 'OK three'"),
        (b"ERR\n", "not a controller reply: 'ERR'"),
        (b"EVT\n", "not a controller reply: 'EVT'"),
        (b" 3\n", "not a controller reply: ' 3'"),
        (b"\xffOK 1\n", "not a controller reply: '\ufffdOK 1'"),  # undecodable bytes are shown, not raised
        (b"POS 1:90.0:90.0\n", "bad POS entry '1:90.0:90.0' in 'POS 1:90.0:90.0'"),
        (b"POS 1:up:90.0:A\n", "bad POS entry '1:up:90.0:A' in 'POS 1:up:90.0:A'"),
    ],
)
def test_garbage_replies_are_refused_with_the_line(line: bytes, message: str) -> None:
    with pytest.raises(ValueError) as e:
        parse_reply(line)
    assert str(e.value) == message


def test_the_protocol_object_is_the_module_functions() -> None:
    p = TelearmAscii()
    cmds = [ServoCommand(1, 90.0, 1500.0, 10.0), ServoCommand(2, 45.5, 1000.0, 0.0)]
    assert p.encode(cmds) == encode_batch(cmds) and p.encode(cmds, True) == encode_batch(cmds, True)
    assert p.status_query() == b"<?>\n" and p.status_query(True) == b"<?*3F>\n"
    assert (p.name, p.max_id, p.has_checksum, p.angle_range) == ("telearm-ascii", 99, True, (0.0, 180.0))

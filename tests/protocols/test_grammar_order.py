"""The order in which the controller's parser checks a frame, and what a parsed line carries."""

from __future__ import annotations

from telearm.protocols.telearm_ascii import LineParser, encode_move

IDS = frozenset(range(1, 9))


def _one(line: bytes):  # type: ignore[no-untyped-def]
    (got,) = LineParser(IDS).feed(line + b"\n")
    return got


def test_each_field_is_checked_as_it_ends() -> None:
    assert _one(b"<1,999.9>").error == "RANGE"  # the angle's range comes before the missing speed
    assert _one(b"<X12>").error == "SYNTAX"  # detach is X or X,<id>
    assert _one(b"<V><1,90.0,10>").error == "SYNTAX"  # a version query stands alone too


def test_a_parsed_line_carries_exactly_what_it_asked_for() -> None:
    line = _one(b"<1,90.0,10><2,45.5,0>")
    assert line.frames == 2 and line.error is None
    assert line.watchdog_ms is None and line.status is False and line.version is False and line.detach is None


def test_angles_below_one_degree_keep_their_sign() -> None:
    assert encode_move(1, 0.5, 10) == b"<1,0.5,10>" and encode_move(1, 0.04, 10) == b"<1,0.0,10>"


def test_a_checksum_must_be_two_hex_digits() -> None:
    assert _one(b"<1,90.0,10*X1>").error == "SYNTAX"

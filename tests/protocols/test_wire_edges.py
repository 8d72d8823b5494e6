"""Edges of the wire formats that the firmware must agree on: cut lines, empty bodies, trailing bytes."""

from __future__ import annotations

import sys

import pytest

from telearm.protocols.telearm_ascii import MAX_LINE, LineParser, checksum, parse_reply
from telearm.servo_command import ServoCommand

IDS = frozenset(range(1, 9))


def _cut(prefix: bytes) -> str | None:
    (line,) = LineParser(IDS).feed(prefix + b"1" * MAX_LINE + b"\n")
    return line.error


def test_a_cut_line_is_checked_in_byte_order_with_every_command_letter() -> None:
    assert _cut(b"<W,") == "LENGTH"  # watchdog, detach, status and version letters are grammar
    assert _cut(b"<X,") == "LENGTH"
    assert _cut(b"<1,90.0,10><V") == "LENGTH"
    assert _cut(b"<1,90.0,10><?") == "LENGTH"
    assert _cut(b"<w,") == "SYNTAX"  # lower case is not
    assert _cut(b"<*z") == "LENGTH"  # nothing before the '*' to check yet
    assert _cut(b"<1*z") == "SYNTAX"


def test_checksum_of_nothing_is_zero_and_replies_have_no_trailing_blanks() -> None:
    assert checksum(b"") == 0 and checksum(b"A") == 0x41 and checksum(b"AB") == 0x41 ^ 0x42
    with pytest.raises(ValueError, match=r"^not a controller reply: 'OK 2 '$"):
        parse_reply(b"OK 2 \n")


def test_protocol_1_dynamixel_packets_are_protocol_1() -> None:
    pytest.importorskip("dynamixel_sdk", reason="the dynamixel extra is not installed")
    from telearm.protocols.dynamixel import Dynamixel

    out = Dynamixel(1, "AX-12A").encode([ServoCommand(3, 150.0, 0.0, 0.0)])
    # Protocol 1.0: FF FF, then the broadcast id FE (no FD 00 as in 2.0), length, SYNC_WRITE 0x83.
    assert out[:3] == b"\xff\xff\xfe" and out[4] == 0x83
    assert b"\xff\xff\xfd\x00" not in out


def test_without_the_dynamixel_extra_the_error_says_how_to_install_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from telearm.errors import ExtraMissingError
    from telearm.protocols import dynamixel

    monkeypatch.setitem(sys.modules, "dynamixel_sdk", None)  # import now fails as if it were not installed
    with pytest.raises(ExtraMissingError) as e:
        dynamixel.sdk()
    assert str(e.value).startswith(dynamixel.INSTALL_HINT) and "dynamixel_sdk" in str(e.value)

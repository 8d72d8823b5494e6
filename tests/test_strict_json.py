"""The one strict JSON parse every network input goes through."""

from __future__ import annotations

import pytest

from telearm.strict_json import StrictJsonError, loads_object


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b'{"t": 1, "t": 2}', "duplicate_key"),
        (b'{"a": {"b": 1, "b": 1}}', "duplicate_key"),
        (b'{"t": NaN}', "non_finite"),
        (b'{"t": -Infinity}', "non_finite"),
        (b'{"t": 1', "bad_json"),
        (b"\xff\xfe", "bad_json"),
        (b"[1, 2]", "not_object"),
        (b'{"t": ' + b"9" * 5000 + b"}", "bad_value"),
        (b'{"pad": "' + b"x" * 100 + b'"}', "oversized"),
    ],
)
def test_what_is_refused_and_why(data: bytes, reason: str) -> None:
    with pytest.raises(StrictJsonError) as e:
        loads_object(data, max_bytes=100 if reason == "oversized" else 10_000)
    assert e.value.reason == reason


def test_a_plain_object_reads_as_python_would() -> None:
    assert loads_object(b'{"t": 1.5, "joints": {"Head": [0, 1, 2]}}', 100) == {
        "t": 1.5,
        "joints": {"Head": [0, 1, 2]},
    }

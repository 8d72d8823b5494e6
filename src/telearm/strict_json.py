"""JSON from the network, read strictly: one parse for every input that arrives as a JSON object.

Python's ``json`` accepts what standard JSON does not (NaN, Infinity) and keeps the last of two equal keys,
where another parser keeps the first (RFC 8259 leaves duplicates undefined): a hostile sender can use either
to make two readers see two different frames. So duplicate keys and the non-finite constants are refused
at parse time, as is anything larger than the caller allows or not an object.
"""

from __future__ import annotations

import json
from typing import Any


class StrictJsonError(ValueError):
    """Why a message was refused: a short ``reason`` (for counters) and a ``detail`` (for logs)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise StrictJsonError("duplicate_key", f"key {k!r} appears twice"[:120])
        out[k] = v
    return out


def _reject_constant(name: str) -> float:
    raise StrictJsonError("non_finite", f"JSON constant {name}")


def loads_object(data: bytes, max_bytes: int) -> dict[str, Any]:
    """``data`` (UTF-8) as a JSON object, or :class:`StrictJsonError` with reason ``oversized``, ``bad_json``,
    ``bad_value`` (e.g. an integer literal too long to convert), ``non_finite``, ``duplicate_key`` or
    ``not_object``."""
    if len(data) > max_bytes:
        raise StrictJsonError("oversized", f"{len(data)} bytes > {max_bytes}")
    try:
        msg = json.loads(data.decode("utf-8"), object_pairs_hook=_unique_keys, parse_constant=_reject_constant)
    except StrictJsonError:
        raise
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise StrictJsonError("bad_json", str(e)[:120]) from None
    except (ValueError, OverflowError) as e:
        raise StrictJsonError("bad_value", str(e)[:120]) from None
    if not isinstance(msg, dict):
        raise StrictJsonError("not_object", f"top level is {type(msg).__name__}")
    return msg

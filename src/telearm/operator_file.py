"""The operator file: one person's arm lengths and shoulder width, written by ``telearm calibrate --operator``.

The tracking gate (telearm.pose.gate) learns these online from the first confident frames; a calibrated operator
file seeds it instead, so the gate judges the very first frames by the person's real arms and a tracker that
starts on a bad frame cannot teach it a wrong length. The file is TOML and is read back exactly as a
hand-edited one: every key required, nothing unknown, each a length in metres a human arm can have.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from pathlib import Path
from typing import Any

from telearm.errors import TelearmError
from telearm.pose.gate import LENGTHS

#: File keys, in the gate's LENGTHS order.
KEYS: tuple[str, ...] = ("right_upper_arm", "right_forearm", "left_upper_arm", "left_forearm", "shoulder_width")
#: What a human's segment can measure (metres): wide enough for a child and a tall adult, a tracker's skeleton
#: included (a Kinect's joints sit inside the body, its shoulders narrower than the skin's).
PLAUSIBLE_M = (0.08, 0.8)


class OperatorFileError(TelearmError, ValueError):
    """An operator file that cannot be used: names the file and the key."""


def parse_operator(data: dict[str, Any], file: str = "<operator>") -> tuple[float, ...]:
    """The five lengths (gate ``LENGTHS`` order, metres) of a parsed operator file."""
    unknown_top = [k for k in data if k != "operator"]
    if unknown_top or not isinstance(data.get("operator"), dict):
        raise OperatorFileError(
            f"{file}: expected one [operator] table" + (f", found {unknown_top}" if unknown_top else "")
        )
    table = data["operator"]
    for key in table:
        if key not in KEYS:
            near = difflib.get_close_matches(key, KEYS, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else f"; known: {', '.join(KEYS)}"
            raise OperatorFileError(f"{file}: [operator]: unknown key {key!r}{hint}")
    out = []
    lo, hi = PLAUSIBLE_M
    for key in KEYS:
        if key not in table:
            raise OperatorFileError(f"{file}: [operator]: '{key}' is missing (metres)")
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise OperatorFileError(f"{file}: [operator]: '{key}' must be a number of metres, got {v!r}")
        if not lo <= v <= hi:
            raise OperatorFileError(f"{file}: [operator]: '{key}' {v} m is not a human's ({lo}..{hi} m)")
        out.append(float(v))
    return tuple(out)


def load_operator(path: str | Path) -> tuple[float, ...]:
    """Read an operator file; a malformed one stops here with the file and key."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise OperatorFileError(f"{p}: no such operator file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise OperatorFileError(f"{p}: cannot read the operator file: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise OperatorFileError(f"{p}: not valid TOML: {e}") from None
    return parse_operator(data, str(p))


def write_operator(path: str | Path, lengths: tuple[float, ...], note: str = "") -> tuple[float, ...]:
    """Write an operator file and read it back as any operator file (nothing is left if it would not load)."""
    import tomlkit

    if len(lengths) != len(LENGTHS):
        raise ValueError(f"expected {len(LENGTHS)} lengths, got {len(lengths)}")
    doc = tomlkit.document()
    doc.add(tomlkit.comment("telearm operator file (telearm calibrate --operator), metres: give it as --operator"))
    if note:
        doc.add(tomlkit.comment(note))
    table = tomlkit.table()
    for key, value in zip(KEYS, lengths, strict=True):
        table[key] = round(float(value), 4)
    doc["operator"] = table
    p = Path(path)
    tmp = p.with_name(p.name + ".tmp")
    tmp.write_text(tomlkit.dumps(doc), encoding="utf-8")
    try:
        checked = load_operator(tmp)
    except OperatorFileError as e:
        tmp.unlink(missing_ok=True)
        raise OperatorFileError(str(e).replace(str(tmp), str(p))) from None
    tmp.replace(p)
    return checked


__all__ = ["KEYS", "PLAUSIBLE_M", "OperatorFileError", "load_operator", "parse_operator", "write_operator"]

"""Comparing a result's JSON with a recorded one: the same keys in the same order, the same texts, numbers
equal to 1e-12 relative (another BLAS may move the last bits). The order matters: scripts read these files."""

from __future__ import annotations

import json
import math
from typing import Any


def ordered(text: str) -> Any:
    """JSON with every object as a list of (key, value) pairs, so key order is compared too."""
    return json.loads(text, object_pairs_hook=lambda pairs: [("{}", k, v) for k, v in pairs])


def mismatches(got: Any, want: Any, path: str = "") -> list[str]:
    """Where two ``ordered`` trees differ."""
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{path}: {len(got)} items, recorded {len(want)}"]
        out = []
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            if isinstance(w, tuple) and isinstance(g, tuple):  # an object's entry: key, then value
                if g[1] != w[1]:
                    return [f"{path}: key {g[1]!r} where {w[1]!r} was recorded (entry {i})"]
                out += mismatches(g[2], w[2], f"{path}/{w[1]}")
            else:
                out += mismatches(g, w, f"{path}[{i}]")
        return out
    if isinstance(want, float) and isinstance(got, int | float) and not isinstance(got, bool):
        if math.isnan(want) and math.isnan(got):
            return []
        return [] if math.isclose(got, want, rel_tol=1e-12, abs_tol=1e-12) else [f"{path}: {got!r} != {want!r}"]
    return [] if (type(got), got) == (type(want), want) else [f"{path}: {got!r} != {want!r}"]

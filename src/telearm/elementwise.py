"""Maths written once for one frame or a whole recording: the few operations that are not arithmetic.

A per-frame kernel (the VA, the torso frame, the arm pose) is written with ``+ - *`` and the methods of an op
set, so the same function runs on Python floats (``FLOATS``: one live frame, where numpy's per-call cost would
be most of the work) and on numpy arrays (``ARRAYS``: one array per component over a recording's frames).
Both do the same IEEE operations in the same order, so both give the same bits: tests prove it on recordings.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

NAN3 = (math.nan, math.nan, math.nan)


class FloatOps:
    """The operations on Python floats (one frame)."""

    minimum = staticmethod(min)
    sqrt = staticmethod(math.sqrt)
    isfinite = staticmethod(math.isfinite)

    @staticmethod
    def unit(x: float, y: float, z: float) -> tuple[float, float, float]:
        """``v / |v|``; NaN where ``|v|`` is (nearly) zero or not finite."""
        n = math.sqrt(x * x + y * y + z * z)
        return (x / n, y / n, z / n) if n > 1e-9 else NAN3

    @staticmethod
    def ratio(a: float, b: float) -> float:
        """``a / b`` where ``b > 0``, else NaN."""
        return a / b if b > 0.0 else math.nan

    @staticmethod
    def clip1(c: float) -> float:
        """``c`` clipped to [-1, 1]; NaN stays NaN (``max(nan, -1.0)`` is nan), as with ``np.clip``."""
        return min(max(c, -1.0), 1.0)

    @staticmethod
    def where(cond: bool, a: Any, b: Any) -> Any:
        return a if cond else b


class ArrayOps:
    """The same operations on numpy arrays, element-wise (a recording)."""

    minimum = staticmethod(np.minimum)
    sqrt = staticmethod(np.sqrt)
    isfinite = staticmethod(np.isfinite)

    @staticmethod
    def unit(x: Any, y: Any, z: Any) -> tuple[Any, Any, Any]:
        n = np.sqrt(x * x + y * y + z * z)
        ok = n > 1e-9
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(ok, x / n, np.nan), np.where(ok, y / n, np.nan), np.where(ok, z / n, np.nan)

    @staticmethod
    def ratio(a: Any, b: Any) -> Any:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(b > 0.0, a / b, np.nan)

    @staticmethod
    def clip1(c: Any) -> Any:
        return np.clip(c, -1.0, 1.0)

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return np.where(cond, a, b)


FLOATS, ARRAYS = FloatOps(), ArrayOps()

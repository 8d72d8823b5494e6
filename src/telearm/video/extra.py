"""The ``[video]`` extra (aiortc, which brings PyAV), imported on first use with a one-line hint if missing."""

from __future__ import annotations

import importlib
from typing import Any

from telearm.errors import ExtraMissingError

HINT = "the robot's camera channel needs the [video] extra: pip install 'telearm[video]'"


def require(module: str = "aiortc") -> Any:
    """``module`` (aiortc, av or one of theirs), or :class:`ExtraMissingError` with the install hint."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ExtraMissingError(f"{HINT} ({e.name or module} is not installed)") from None

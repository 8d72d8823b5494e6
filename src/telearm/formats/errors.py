"""The one error every reader raises for a bad file.

A bad recording must stop at load time with enough detail to fix it by hand, never become a partial or
silently wrong sequence (docs/design.md, "Rules of the house"). So the message always has the same three parts:
the file, where in it (line, row, frame or field), and what was expected against what was found, e.g.
``a01_s01_e01_skeleton3D.txt line 41: expected 4 numbers "x y z confidence", found 3``.
"""

from __future__ import annotations

from os import PathLike

from telearm.errors import TelearmError


class FormatError(TelearmError, ValueError):
    """A malformed or unreadable recording. Subclasses ValueError so generic callers can catch it."""

    def __init__(self, path: str | PathLike[str], where: str, expected: str, found: str) -> None:
        self.path = str(path)
        self.where = where
        self.expected = expected
        self.found = found
        super().__init__(f"{self.path} {where}: expected {expected}, found {found}")


def shorten(text: str, limit: int = 40) -> str:
    """A quoted excerpt of offending text for an error message (long lines would drown the message)."""
    text = text.strip()
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return repr(text)

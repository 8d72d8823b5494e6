"""The base of every error telearm reports to its user, so a user's mistake and a bug look different.

The command line catches :class:`TelearmError` only and prints its message; anything else is a bug and keeps
its traceback. Each subclass also derives from the built-in it refines (``ValueError``, ``ConnectionError``)
so generic callers can still catch it that way.
"""

from __future__ import annotations


class TelearmError(Exception):
    """An error caused by input, configuration or the environment, with a message a user can act on."""


class ParameterError(TelearmError, ValueError):
    """A ``--param``/``--joint-param`` pair or a filter parameter that cannot be used."""


class LinkError(TelearmError, ConnectionError):
    """A serial port or controller that cannot be opened or stopped answering."""


class ExtraMissingError(TelearmError, ImportError):
    """An optional extra that a command needs is not installed; the message says how to install it."""


class SourceError(TelearmError, OSError):
    """A live source (camera, video, sensor runtime, recording path) that cannot be opened."""


class SourceNotFoundError(SourceError, FileNotFoundError):
    """A file a source or reader was pointed at does not exist."""

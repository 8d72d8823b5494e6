"""Live sources of skeletons: iterators of ``Skeleton`` with real timestamps."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from telearm.errors import ParameterError, SourceNotFoundError
from telearm.skeleton import SkeletonSequence
from telearm.sources.base import LiveSource, Source

SOURCE_SPECS = "udp://host:port, webcam:N, video:path, openni:[file.oni], file:path (or a plain recording path)"


def load_recording(path: str | Path, fmt: str | None = None) -> SkeletonSequence:
    """Any recording: a session ``.mcap`` or a file :func:`telearm.formats.read_skeletons` reads.

    A directory, a missing or an unreadable path is a :class:`~telearm.formats.FormatError` (or
    :class:`~telearm.errors.SourceNotFoundError`) naming it, never a traceback from deep inside a reader.
    """
    from telearm.formats import FormatError, read_skeletons

    p = Path(path)
    if p.is_dir():
        raise FormatError(p, "path", "a recording file", "a directory")
    if not p.exists():
        raise SourceNotFoundError(f"{p}: no such recording")
    try:
        if p.suffix.lower() == ".mcap" and fmt in (None, "mcap"):
            from telearm.sources.mcap_io import read_session

            return read_session(path).skeletons
        return read_skeletons(path, fmt)
    except UnicodeDecodeError as e:
        raise FormatError(p, f"byte {e.start}", "a text file (UTF-8)", e.reason) from None
    except FileNotFoundError:
        raise
    except OSError as e:  # permissions, I/O errors, special files
        raise FormatError(p, "file", "a readable file", e.strerror or str(e)) from None


def read_recording_chunks(
    path: str | Path, fmt: str | None = None, frames: int = 8192
) -> Iterator[SkeletonSequence]:
    """:func:`load_recording`'s frames as consecutive chunks of at most ``frames``: a generic CSV is read as it
    goes (memory follows the chunk); any other format is read whole, then cut. Errors are load_recording's."""
    from telearm.formats import FormatError
    from telearm.formats.csv_generic import read_csv_chunks

    p = Path(path)
    if p.is_file() and p.suffix.lower() != ".mcap" and _is_generic_csv(p, fmt):
        try:
            yield from read_csv_chunks(p, frames)
        except UnicodeDecodeError as e:
            raise FormatError(p, f"byte {e.start}", "a text file (UTF-8)", e.reason) from None
        except OSError as e:
            raise FormatError(p, "file", "a readable file", e.strerror or str(e)) from None
        return
    seq = load_recording(path, fmt)
    for k in range(0, len(seq), frames):
        yield seq.slice(k, k + frames)


def _is_generic_csv(path: Path, fmt: str | None) -> bool:
    from telearm.formats import FormatError, detect_format

    if fmt is not None:
        return fmt.strip().lower() == "csv"
    try:
        return detect_format(path) == "csv"
    except (FormatError, OSError, UnicodeDecodeError):  # load_recording says what is wrong
        return False


def open_source(spec: str, **options: Any) -> Source:
    """The live source named by ``spec``; iterate it for skeletons.

    ``udp://127.0.0.1:9000`` (options: ``timeout``, ``stop_after``), ``webcam:0`` and ``video:clip.mp4``
    (options: ``model`` ``full``, ``lite`` or a ``.task`` file, ``smooth``, ``every``, ``max_frames``),
    ``openni:`` or ``openni:session.oni``
    (OpenNI2/NiTE2; option ``max_frames``), ``file:session.mcap`` or any recording
    (options: ``speed``, 1 = real time, and ``format``). The returned object has ``stop()`` where the
    source can be stopped from another thread (UDP, MediaPipe).
    """
    kind, sep, rest = spec.partition(":")
    kind = kind.lower() if sep else ""
    if kind == "udp":
        from telearm.sources.udp import UdpSource, parse_address

        host, port = parse_address(spec)
        return UdpSource(host, port, **{k: v for k, v in options.items() if k in ("timeout", "stop_after")})
    if kind in ("webcam", "video"):
        from telearm.sources.mediapipe_pose import MediaPipeSource

        if kind == "webcam" and not rest.isdigit():
            raise ParameterError(f"expected webcam:N with N a camera index, got {spec!r}")
        device: int | str = int(rest) if kind == "webcam" else rest
        keep = {k: v for k, v in options.items() if k in ("model", "smooth", "every", "max_frames")}
        return MediaPipeSource(device, **keep)
    if kind == "openni":
        from telearm.sources.openni_nite import NiteSource

        if rest and not Path(rest).is_file():
            raise SourceNotFoundError(f"OpenNI recording {rest} not found")
        return NiteSource(rest or None, **{k: v for k, v in options.items() if k in ("max_frames",)})
    path = rest if kind == "file" else spec
    from telearm.sources.replay import replay

    seq = load_recording(path, options.get("format"))
    return replay(seq, float(options.get("speed", 1.0)))


__all__ = ["SOURCE_SPECS", "LiveSource", "Source", "load_recording", "open_source", "read_recording_chunks"]

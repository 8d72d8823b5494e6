"""Recording readers, one module per file format, behind one entry point: :func:`read_skeletons`.

Every reader returns a :class:`~telearm.skeleton.SkeletonSequence` in the project's convention (seconds,
metres, Kinect axes: x horizontal, y up, z away from the sensor; BlazePose is the one exception, in flipped
normalised image units) or raises :class:`FormatError` naming the file, the line or frame, and what was
expected. Formats, units and decisions are documented in docs/formats.md.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from telearm.errors import SourceNotFoundError
from telearm.formats._common import PathArg
from telearm.formats.csv_generic import read_csv, write_csv
from telearm.formats.dhp19 import read_dhp19
from telearm.formats.errors import FormatError, shorten
from telearm.formats.keraal import (
    read_keraal_blazepose,
    read_keraal_kinect,
    read_keraal_kinect_orientations,
    read_keraal_vicon,
    read_keraal_vicon_orientations,
)
from telearm.formats.krajjat import read_krajjat
from telearm.formats.msr_action3d import read_msr_action3d
from telearm.formats.msrc12 import read_msrc12
from telearm.skeleton import SkeletonSequence

_READERS: dict[str, Callable[..., SkeletonSequence]] = {
    "csv": read_csv,
    "msr-action3d": read_msr_action3d,
    "msrc12": read_msrc12,
    "keraal-kinect": read_keraal_kinect,
    "keraal-vicon": read_keraal_vicon,
    "keraal-blazepose": read_keraal_blazepose,
    "krajjat": read_krajjat,
    "dhp19": read_dhp19,
}

#: Format names accepted by :func:`read_skeletons` and the CLI's ``--format`` ("_" may stand for "-").
FORMATS: tuple[str, ...] = tuple(_READERS)


def _normalise(name: str) -> str:
    return name.strip().lower().replace("_", "-")


def _first_line(path: Path) -> str:
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        for line in fh:
            if line.strip():
                return line.strip()
    return ""


def detect_format(path: PathArg) -> str:
    """The format of ``path`` from its name, extension and (for ``.csv``) its first line.

    ``*_skeleton3D.txt`` is MSR Action3D, ``*-Kinect-*.txt`` / ``*-Vicon-*.txt`` / ``*-BP-*.json`` are
    KERAAL, ``.mat`` is DHP19, ``.tsv`` is Krajjat; a ``.csv`` whose header starts with ``t,`` is the
    generic CSV and one of whitespace-separated numbers is MSRC-12.
    """
    p = Path(path)
    name = p.name.lower()
    suffix = p.suffix.lower()
    if name.endswith("_skeleton3d.txt"):
        return "msr-action3d"
    if suffix == ".txt" and re.search(r"(^|[-_])kinect[-_]", name):
        return "keraal-kinect"
    if suffix == ".txt" and re.search(r"(^|[-_])vicon[-_]", name):
        return "keraal-vicon"
    if suffix == ".json":
        return "keraal-blazepose"
    if suffix == ".mat":
        return "dhp19"
    if suffix == ".tsv":
        return "krajjat"
    if suffix == ".csv":
        first = _first_line(p)
        if re.match(r"t\s*,", first):
            return "csv"
        if first and "," not in first and re.fullmatch(r"[-+0-9.eE\s]+", first):
            return "msrc12"
        raise FormatError(
            path, "line 1", 'a generic CSV header "t,..." or MSRC-12 rows of numbers', shorten(first or "nothing")
        )
    raise FormatError(
        path,
        "file name",
        f"a name or extension of a known format (or pass format=, one of {', '.join(FORMATS)})",
        p.name,
    )


def read_skeletons(path: PathArg, format: str | None = None, **options: Any) -> SkeletonSequence:
    """Read any supported recording; ``format`` is one of :data:`FORMATS`, or None to detect it.

    ``options`` go to the reader (e.g. ``frame_rate=`` for the files without timestamps).
    """
    p = Path(path)
    if p.is_dir():
        raise FormatError(path, "path", "a recording file", "a directory")
    if not p.exists():
        raise SourceNotFoundError(f"{path}: no such recording")
    if not os.access(p, os.R_OK):
        raise FormatError(path, "path", "a readable file", "no read permission")
    name = detect_format(path) if format is None else _normalise(format)
    if name not in _READERS:
        raise FormatError(path, f"unknown format {format!r}", f"one of {', '.join(FORMATS)}", "no such reader")
    return _READERS[name](path, **options)


__all__ = [
    "FORMATS",
    "FormatError",
    "detect_format",
    "read_csv",
    "read_dhp19",
    "read_keraal_blazepose",
    "read_keraal_kinect",
    "read_keraal_kinect_orientations",
    "read_keraal_vicon",
    "read_keraal_vicon_orientations",
    "read_krajjat",
    "read_msr_action3d",
    "read_msrc12",
    "read_skeletons",
    "write_csv",
]

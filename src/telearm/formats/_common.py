"""Parsing helpers the text readers share: numeric tables with exact error locations, sanity checks.

Speed matters (``telearm angles`` reads whole recordings), so a table is parsed by numpy in one call; only
when that fails is it re-scanned line by line, to say exactly which line and column is wrong and why.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from telearm.formats.errors import FormatError, shorten

FloatArray = NDArray[np.float64]
PathArg = str | PathLike[str]
#: (1-based line number in the file, the line's text) for each non-blank line.
NumberedLines = list[tuple[int, str]]


def read_lines(path: PathArg) -> list[str]:
    """The file's lines as text; a BOM is dropped, and bytes that are not UTF-8 are a FormatError."""
    data = Path(path).read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        line = data.count(b"\n", 0, e.start) + 1
        raise FormatError(path, f"line {line}", "UTF-8 text", f"byte 0x{data[e.start]:02x}") from None
    return text.splitlines()


def numbered(lines: Sequence[str], first: int = 1) -> NumberedLines:
    """Non-blank lines with their line numbers (blank lines, e.g. a trailing one, carry no data)."""
    return [(first + i, s) for i, s in enumerate(lines) if s.strip()]


def _split(text: str, delimiter: str | None) -> list[str]:
    if delimiter is None:
        return text.split()
    return [tok.strip() for tok in text.split(delimiter)]


def parse_table(
    path: PathArg,
    rows: NumberedLines,
    columns: Sequence[str],
    layout: str,
    *,
    delimiter: str | None = None,
    empty_as_nan: bool = False,
) -> FloatArray:
    """Parse ``rows`` into a float array ``(len(rows), len(columns))``.

    ``columns`` name each column for messages, ``layout`` describes a row (``'"x y z confidence"'``), and
    ``empty_as_nan`` lets delimited formats leave a cell empty for "no value".
    """
    ncols = len(columns)
    if not rows:
        return np.empty((0, ncols))
    texts = [s for _, s in rows]
    if empty_as_nan and delimiter is not None:
        texts = [delimiter.join(tok if tok.strip() else "nan" for tok in s.split(delimiter)) for s in texts]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            table = np.loadtxt(texts, delimiter=delimiter, comments=None, ndmin=2, dtype=np.float64)
        if table.shape == (len(rows), ncols):
            return table
    except (ValueError, UserWarning):
        pass
    scan_table(path, rows, columns, layout, delimiter=delimiter, empty_as_nan=empty_as_nan)
    # numpy refused something that Python's float() accepts line by line: still never return half a table.
    raise FormatError(path, f"lines {rows[0][0]}-{rows[-1][0]}", f"rows of {layout}", "unparseable numbers")


def scan_table(
    path: PathArg,
    rows: NumberedLines,
    columns: Sequence[str],
    layout: str,
    *,
    delimiter: str | None = None,
    empty_as_nan: bool = False,
) -> None:
    """Raise a FormatError at the first row with the wrong number of cells or a cell that is not a number."""
    ncols = len(columns)
    kind = "numbers" if delimiter is None else "values"
    for line_no, text in rows:
        tokens = _split(text, delimiter)
        if len(tokens) != ncols:
            raise FormatError(path, f"line {line_no}", f"{ncols} {kind} {layout}", str(len(tokens)))
        for j, tok in enumerate(tokens):
            if tok == "" and empty_as_nan:
                continue
            try:
                float(tok)
            except ValueError:
                found = "an empty cell" if tok == "" else shorten(tok)
                raise FormatError(
                    path, f"line {line_no} column {j + 1} ({columns[j]})", "a number", found
                ) from None


def check_timestamps(path: PathArg, t: FloatArray, line_numbers: Sequence[int], unit: str = "line") -> None:
    """Timestamps must be finite and strictly increasing: filters divide by the step between frames."""
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise FormatError(path, f"{unit} {line_numbers[i]}", "a finite timestamp", repr(float(t[i])))
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise FormatError(
            path,
            f"{unit} {line_numbers[i]}",
            f"a timestamp later than the previous one ({float(t[i - 1])!r})",
            repr(float(t[i])),
        )


def check_confidence(
    path: PathArg, conf: FloatArray, line_numbers: Sequence[int], columns: Sequence[str], unit: str = "line"
) -> None:
    """Confidence cells ``conf (rows, k)`` must lie in [0, 1] (NaN is allowed and means 0)."""
    bad = np.argwhere((conf < 0) | (conf > 1))
    if bad.size:
        i, j = (int(v) for v in bad[0])
        where = f"{unit} {line_numbers[i]} ({columns[j]})"
        raise FormatError(path, where, "a confidence in [0, 1]", repr(float(conf[i, j])))


def present(positions: FloatArray) -> NDArray[np.bool_]:
    """Joints with a real position: finite and not the all-zero "not tracked" marker of Kinect files."""
    ok: NDArray[np.bool_] = np.all(np.isfinite(positions), axis=-1) & np.any(positions != 0.0, axis=-1)
    return ok


def mask_confidence(positions: FloatArray, confidence: FloatArray) -> FloatArray:
    """Confidence with untracked joints (NaN, all-zero position, NaN confidence) forced to 0."""
    conf = np.where(np.isfinite(confidence), confidence, 0.0)
    return np.where(present(positions), conf, 0.0)


def frame_times(n: int, frame_rate: float, path: PathArg) -> FloatArray:
    """Timestamps of a file without any: frame / rate, starting at 0."""
    if not (np.isfinite(frame_rate) and frame_rate > 0):
        raise ValueError(f"{path}: frame_rate must be a positive number of frames per second, got {frame_rate}")
    return np.arange(n, dtype=np.float64) / float(frame_rate)

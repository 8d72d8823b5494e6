"""The generic CSV that any tracker can write, and that telearm can write back (spec: docs/formats.md).

``t,<Joint>_x,<Joint>_y,<Joint>_z[,<Joint>_c],...``: one header line, then one row per frame. ``t`` is
seconds (strictly increasing), positions are metres in the Kinect convention (x horizontal, y up, z away
from the sensor), joint names are the canonical ones (:data:`telearm.skeleton.CANONICAL_JOINTS`), each joint
has all of x, y, z and optionally c, a confidence in [0, 1]. An empty cell is "no value": an empty position
makes the joint missing (confidence 0), an empty or absent confidence means 1 where the position is there.
An all-zero position means "not tracked" (as in Kinect files), so confidence 0: do not centre data on a joint.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Iterator, Sequence
from itertools import islice
from typing import Any, BinaryIO

import numpy as np

from telearm.formats._common import (
    FloatArray,
    PathArg,
    check_confidence,
    check_timestamps,
    mask_confidence,
    numbered,
    parse_table,
    read_lines,
)
from telearm.formats.errors import FormatError, shorten
from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, JointSet, SkeletonSequence

HEADER_SPEC = "t,<Joint>_x,<Joint>_y,<Joint>_z[,<Joint>_c]..."
_AXES = ("x", "y", "z")


def _parse_header(
    path: PathArg, line_no: int, columns: list[str]
) -> tuple[tuple[str, ...], dict[str, dict[str, int]]]:
    """Joints in order of first appearance, and for each its column index per suffix (x, y, z, c)."""
    if not columns or columns[0] != "t":
        raise FormatError(path, f"line {line_no}", f'a header "{HEADER_SPEC}"', shorten(",".join(columns)))
    cols: dict[str, dict[str, int]] = {}
    for k, col in enumerate(columns[1:], start=1):
        where = f"line {line_no} column {k + 1}"
        joint, _, suffix = col.rpartition("_")
        if suffix not in ("x", "y", "z", "c") or not joint:
            raise FormatError(path, where, "a column named <Joint>_x, _y, _z or _c", shorten(col))
        if joint not in CANONICAL_JOINTS:
            raise FormatError(path, where, "a canonical joint name (SpineBase, ..., ThumbRight)", shorten(joint))
        if suffix in cols.setdefault(joint, {}):
            raise FormatError(path, where, "each column once", f"{col} again")
        cols[joint][suffix] = k
    for joint, have in cols.items():
        lacking = [a for a in _AXES if a not in have]
        if lacking:
            raise FormatError(
                path, f"line {line_no}", f"columns {joint}_x, {joint}_y and {joint}_z", f"no {joint}_{lacking[0]}"
            )
    return tuple(cols), cols


def read_csv(path: PathArg) -> SkeletonSequence:
    """Read a generic CSV; the joint set is :data:`CANONICAL` if all 25 joints come in canonical order."""
    rows = numbered(read_lines(path))
    if not rows:
        raise FormatError(path, "line 1", f'a header "{HEADER_SPEC}"', "an empty file")
    header_no, header = rows[0]
    columns = [c.strip() for c in header.split(",")]
    joints, cols = _parse_header(path, header_no, columns)
    data = rows[1:]
    if not data:
        raise FormatError(path, f"line {header_no + 1}", "at least one row after the header", "no rows")
    layout = f"({HEADER_SPEC} with {len(joints)} joints)"
    table = parse_table(path, data, columns, layout, delimiter=",", empty_as_nan=True)
    line_numbers = [n for n, _ in data]
    check_timestamps(path, table[:, 0], line_numbers)
    xyz = np.array([[cols[j][a] for a in _AXES] for j in joints])
    positions = np.ascontiguousarray(table[:, xyz])
    conf = np.ones(positions.shape[:2])
    with_c = [i for i, j in enumerate(joints) if "c" in cols[j]]
    if with_c:
        c_cols = [cols[joints[i]]["c"] for i in with_c]
        check_confidence(path, table[:, c_cols], line_numbers, [columns[k] for k in c_cols])
        given = table[:, c_cols]
        conf[:, with_c] = np.where(np.isnan(given), 1.0, given)
    conf = mask_confidence(positions, conf)
    joint_set = (
        CANONICAL if joints == CANONICAL_JOINTS else JointSet("generic_csv", joints, {j: j for j in joints})
    )
    return SkeletonSequence(np.ascontiguousarray(table[:, 0]), positions, conf, joint_set, str(path))


def _cell(v: float) -> str:
    """Shortest text that reads back as exactly the same float; empty for "no value"."""
    return repr(float(v)) if np.isfinite(v) else ""


def write_csv(path: PathArg, seq: SkeletonSequence, *, confidence: bool = True) -> None:
    """Write ``seq`` as generic CSV under canonical names; joints with no canonical name are left out.

    Values are written with Python's shortest round-trip representation, so reading the file back gives
    identical arrays. Without ``confidence`` columns a reader will assume 1 for every present joint.
    """
    own: Sequence[str] = [n for n in seq.joint_set.names if n in seq.joint_set.canonical]
    if not own:
        raise ValueError(f"joint set {seq.joint_set.name} has no joints with canonical names to write")
    idx = [seq.joint_set.names.index(n) for n in own]
    names = [seq.joint_set.canonical[n] for n in own]
    suffixes = ("x", "y", "z", "c") if confidence else _AXES
    header = ",".join(["t", *(f"{j}_{s}" for j in names for s in suffixes)])
    lines = [header]
    for f in range(len(seq)):
        cells = [_cell(seq.timestamps[f])]
        for i in idx:
            cells += [_cell(v) for v in seq.positions[f, i]]
            if confidence:
                cells.append(_cell(seq.confidence[f, i]))
        lines.append(",".join(cells))
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")


#: Rows per chunk of :func:`read_csv_chunks`: large enough that numpy's per-call cost vanishes, small enough
#: that a chunk's text and arrays stay a few tens of MB whatever the recording's length.
CHUNK_FRAMES = 8192


def read_csv_chunks(path: PathArg, frames: int = CHUNK_FRAMES) -> Iterator[SkeletonSequence]:
    """:func:`read_csv`'s recording as consecutive chunks of at most ``frames`` rows, read as it goes.

    The same arrays as :func:`read_csv`, cut in pieces. Each chunk's rows are parsed in one call: by pyarrow's
    CSV reader where it is installed (the ``parquet`` extra; it parses numbers several times faster than
    numpy's text parsing), else by one ``np.fromstring``. Anything that fast path does not take exactly (an
    empty-looking cell with spaces, a quote, a bad number, a row of the wrong width, text that is not UTF-8,
    timestamps out of order, a confidence out of range) hands over to :func:`read_csv` itself, so the error
    raised is its own, naming the line.
    """
    if frames < 1:
        raise ValueError(f"frames per chunk must be >= 1, got {frames}")
    done = 0  # frames already yielded
    try:
        with open(path, "rb") as fh:
            header_no, header = _first_row(fh)
            if header is None:
                raise _NotFastError
            if "\r" in header:  # a line ended by CR alone: read_csv splits lines as text does
                raise _NotFastError
            columns = [c.strip() for c in header.split(",")]
            joints, cols = _parse_header(path, header_no, columns)
            xyz = np.array([[cols[j][a] for a in _AXES] for j in joints])
            with_c = [i for i, j in enumerate(joints) if "c" in cols[j]]
            c_cols = [cols[joints[i]]["c"] for i in with_c]
            joint_set = (
                CANONICAL
                if joints == CANONICAL_JOINTS
                else JointSet("generic_csv", joints, {j: j for j in joints})
            )
            last_t = -np.inf
            parse = _arrow_table if _arrow_csv() is not None else _text_table
            while True:
                lines = list(islice(fh, frames))
                if not lines:
                    break
                if not any(line.strip() for line in lines):
                    continue  # blank lines carry no rows (a file's trailing ones), as in read_csv
                table = parse(lines, len(columns))
                if table is None:
                    raise _NotFastError
                t = table[:, 0]
                if not (np.all(np.isfinite(t)) and t[0] > last_t and np.all(np.diff(t) > 0)):
                    raise _NotFastError
                last_t = float(t[-1])
                positions = np.ascontiguousarray(table[:, xyz])
                conf = np.ones(positions.shape[:2])
                if with_c:
                    given = table[:, c_cols]
                    if np.any((given < 0) | (given > 1)):
                        raise _NotFastError
                    conf[:, with_c] = np.where(np.isnan(given), 1.0, given)
                conf = mask_confidence(positions, conf)
                yield SkeletonSequence(np.ascontiguousarray(t), positions, conf, joint_set, str(path))
                done += len(t)
        if done == 0:
            raise _NotFastError  # a header and no rows: read_csv's message
    except (_NotFastError, UnicodeDecodeError):
        whole = read_csv(path)  # raises the exact error; if it does not, the file was fine after all
        for k in range(done, len(whole), frames):
            yield whole.slice(k, k + frames)


#: What str.splitlines (read_csv) ends a line at besides CR and LF.
_OTHER_LINE_BREAKS = ("\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029")


class _NotFastError(Exception):
    """The fast path cannot take this text as it is: read_csv decides."""


def _first_row(fh: BinaryIO) -> tuple[int, str | None]:
    for no, raw in enumerate(fh, start=1):
        line = raw.decode("utf-8-sig" if no == 1 else "utf-8")  # a BOM only opens the file
        if line.strip():
            return no, line.rstrip("\r\n")
    return 0, None


def _text_table(lines: list[bytes], ncols: int) -> FloatArray | None:
    """:func:`_fast_table` of raw lines (UnicodeDecodeError if they are not UTF-8)."""
    return _fast_table([b.decode("utf-8") for b in lines], ncols)


def _arrow_csv() -> Any:
    """pyarrow's CSV module, or None without the ``parquet`` extra (then numpy parses)."""
    try:
        import pyarrow.csv
    except ImportError:
        return None
    return pyarrow.csv


def _arrow_table(lines: list[bytes], ncols: int) -> FloatArray | None:
    """Rows of ``ncols`` comma-separated numbers (empty cells: NaN) as one array, parsed by pyarrow, or None
    where the text is not exactly that (read_csv then says which): the rules of :func:`_fast_table`, with
    quotes taken as text (no quoting, as read_csv has none) so that a quoted number is not a number."""
    import pyarrow as pa

    pc = _arrow_csv()
    block = b"".join(lines)
    if b" " in block or b"\t" in block:  # read_csv strips each cell; pyarrow would refuse or keep the blanks
        return None
    if block.count(b"\r") != block.count(b"\r\n"):  # a line ended by CR alone: read_csv's line numbers
        return None
    names = [f"c{k}" for k in range(ncols)]
    try:
        table = pc.read_csv(
            io.BytesIO(block),
            read_options=pc.ReadOptions(column_names=names, use_threads=False, block_size=max(len(block), 1)),
            parse_options=pc.ParseOptions(quote_char=False, double_quote=False, escape_char=False),
            convert_options=pc.ConvertOptions(
                column_types=dict.fromkeys(names, pa.float64()), null_values=[""], strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )  # fmt: skip
    except pa.ArrowInvalid:  # a bad number, a row of the wrong width, ...
        return None
    if table.num_columns != ncols or table.num_rows == 0:
        return None
    out = np.empty((table.num_rows, ncols))
    for j, column in enumerate(table.columns):
        out[:, j] = column.to_numpy()  # a null (an empty cell) is NaN
    return out


def _fast_table(lines: list[str], ncols: int) -> FloatArray | None:
    """Rows of ``ncols`` comma-separated numbers (empty cells: NaN) as one array, or None if any row is not
    exactly that (read_csv then says which)."""
    rows = [s.rstrip("\r\n") for s in lines]
    rows = [s for s in rows if s.strip()]
    if not rows or any(s.count(",") != ncols - 1 for s in rows):
        return None
    text = "," + ",".join(rows) + ","
    if " " in text or "\t" in text:  # np.fromstring reads blanks its own way: read_csv strips each cell
        return None
    if any(c in text for c in _OTHER_LINE_BREAKS):  # np.fromstring skips them; read_csv ends a line there
        return None
    while ",," in text:
        text = text.replace(",,", ",nan,")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            values = np.fromstring(text[1:-1], dtype=np.float64, sep=",")
    except (ValueError, DeprecationWarning):
        return None
    if values.size != len(rows) * ncols:
        return None
    return values.reshape(len(rows), ncols)

"""Kinect v2 recordings saved by the Krajjat toolbox as TSV (``krajjat_sequence_*.tsv``).

A header block of ``key<TAB>value`` lines (FrameID, Date recording, Floor plane, processing steps, ...), then a
table whose header is ``Timestamp<TAB><Joint>_X<TAB><Joint>_Y<TAB><Joint>_Z...`` and one row per frame.
Joint names are the Kinect v2 SDK's (the sample has 21 of the 25: no hand tips or thumbs), positions are
metres in Kinect camera space (left shoulder at smaller x), and timestamps are real seconds with a variable
step (median 0.06 s, 0.047 to 0.153 s in the sample): they are kept as written. Empty cells mean "no value"
and give NaN with confidence 0, as do all-zero joints. The joint set is the file's own joints, in file order.
"""

from __future__ import annotations

import numpy as np

from telearm.formats._common import (
    PathArg,
    check_timestamps,
    numbered,
    parse_table,
    present,
    read_lines,
)
from telearm.formats.errors import FormatError, shorten
from telearm.skeleton import CANONICAL_JOINTS, JointSet, SkeletonSequence

_AXES = ("X", "Y", "Z")


def _joints_from_header(path: PathArg, line_no: int, columns: list[str]) -> tuple[str, ...]:
    """Joint names from ``Timestamp, J_X, J_Y, J_Z, ...``: every joint canonical, complete and once."""
    where = f"line {line_no}"
    body = columns[1:]
    if not body or len(body) % 3:
        expected = "Timestamp then 3 columns <Joint>_X, <Joint>_Y, <Joint>_Z per joint"
        raise FormatError(path, where, expected, f"{len(columns)} columns")
    joints: list[str] = []
    for k in range(0, len(body), 3):
        name = body[k].rpartition("_")[0]
        wanted = [f"{name}_{a}" for a in _AXES]
        if body[k : k + 3] != wanted:
            found = ", ".join(body[k : k + 3])
            raise FormatError(path, f"{where} column {k + 2}", ", ".join(wanted), found)
        if name not in CANONICAL_JOINTS:
            raise FormatError(path, f"{where} column {k + 2}", "a Kinect v2 joint name", shorten(name))
        if name in joints:
            raise FormatError(path, f"{where} column {k + 2}", "each joint once", f"{name} again")
        joints.append(name)
    return tuple(joints)


def read_krajjat(path: PathArg) -> SkeletonSequence:
    """Read a Krajjat Kinect v2 TSV; timestamps are the file's own seconds."""
    lines = read_lines(path)
    if not any(s.strip() for s in lines):
        raise FormatError(path, "line 1", "key<TAB>value header lines then a Timestamp table", "an empty file")
    start = next((i for i, s in enumerate(lines) if s.split("\t", 1)[0].strip() == "Timestamp"), None)
    if start is None:
        raise FormatError(
            path, f"lines 1-{len(lines)}", "a table header line starting with 'Timestamp<TAB>'", "none"
        )
    columns = [c.strip() for c in lines[start].split("\t")]
    joints = _joints_from_header(path, start + 1, columns)
    rows = numbered(lines[start + 1 :], first=start + 2)
    if not rows:
        raise FormatError(path, f"line {start + 2}", "at least one row of numbers", "no rows")
    layout = f"(Timestamp then {len(joints)} joints x X Y Z)"
    table = parse_table(path, rows, columns, layout, delimiter="\t", empty_as_nan=True)
    check_timestamps(path, table[:, 0], [n for n, _ in rows])
    positions = np.ascontiguousarray(table[:, 1:].reshape(len(rows), len(joints), 3))
    conf = present(positions).astype(np.float64)
    joint_set = JointSet("kinect_v2_krajjat", joints, {j: j for j in joints})
    return SkeletonSequence(np.ascontiguousarray(table[:, 0]), positions, conf, joint_set, str(path))

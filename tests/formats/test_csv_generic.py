"""Generic CSV: exact write/read round trip, optional confidence, and every header or row mistake."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import FormatError, read_csv, read_keraal_blazepose, read_keraal_kinect, write_csv
from telearm.skeleton import CANONICAL, SkeletonSequence, to_canonical


def _same(a: SkeletonSequence, b: SkeletonSequence) -> None:
    np.testing.assert_array_equal(a.timestamps, b.timestamps)
    np.testing.assert_array_equal(a.positions, b.positions)  # NaN == NaN here
    np.testing.assert_array_equal(a.confidence, b.confidence)


def test_round_trip_of_a_real_recording(tmp_path: Path, project_data: Path) -> None:
    seq = to_canonical(read_keraal_kinect(project_data / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"))
    write_csv(tmp_path / "k.csv", seq)
    back = read_csv(tmp_path / "k.csv")
    assert back.joint_set is CANONICAL
    _same(back, seq)


def test_round_trip_with_missing_and_inferred_joints(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    pos = rng.normal(size=(6, 25, 3)) / 3.0
    conf = rng.choice([0.5, 1.0], size=(6, 25))
    pos[2, 4] = np.nan
    conf[2, 4] = 0.0
    pos[3] = 0.0  # an untracked frame
    conf[3] = 0.0
    t = np.cumsum(rng.uniform(0.01, 0.05, 6))
    seq = SkeletonSequence(t, pos, conf, CANONICAL)
    write_csv(tmp_path / "s.csv", seq)
    _same(read_csv(tmp_path / "s.csv"), seq)
    write_csv(tmp_path / "noc.csv", seq, confidence=False)
    back = read_csv(tmp_path / "noc.csv")
    np.testing.assert_array_equal(back.positions, seq.positions)
    assert back.confidence[2, 4] == 0.0 and np.all(back.confidence[3] == 0.0)
    assert back.confidence[0].tolist() == [1.0] * 25


def test_writer_uses_canonical_names_and_drops_unmapped_joints(tmp_path: Path, project_data: Path) -> None:
    seq = read_keraal_blazepose(project_data / "keraal" / "G3-BP-CTK-P1T1-Unknown-C-0.json")
    write_csv(tmp_path / "bp.csv", seq)
    header = (tmp_path / "bp.csv").read_text().splitlines()[0].split(",")
    assert header[:5] == ["t", "Head_x", "Head_y", "Head_z", "Head_c"] and "Left_eye_x" not in header
    back = read_csv(tmp_path / "bp.csv")
    assert len(back.joint_set) == len(seq.joint_set.canonical)
    np.testing.assert_array_equal(back.joint("ShoulderLeft"), seq.joint("ShoulderLeft"))


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "track.csv"
    p.write_text(text)
    return p


def test_optional_confidence_and_empty_cells(tmp_path: Path) -> None:
    text = "t,Head_x,Head_y,Head_z,HandLeft_x,HandLeft_y,HandLeft_z,HandLeft_c\n0,1,2,3,4,5,6,0.5\n0.1,1,2,3,,,,\n"
    seq = read_csv(_write(tmp_path, text))
    assert seq.joint_set.names == ("Head", "HandLeft") and seq.joint_set.name == "generic_csv"
    assert seq.confidence.tolist() == [[1.0, 0.5], [1.0, 0.0]]
    assert np.all(np.isnan(seq.positions[1, 1]))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", r"line 1: expected a header \"t,<Joint>_x.*found an empty file"),
        ("0,1,2,3\n", r"line 1: expected a header \"t,<Joint>_x.*found '0,1,2,3'"),
        ("time,Head_x,Head_y,Head_z\n", r"line 1: expected a header"),
        (
            "t,Elbow_x,Elbow_y,Elbow_z\n0,1,2,3\n",
            r"line 1 column 2: expected a canonical joint name .* found 'Elbow'",
        ),
        (
            "t,Head_x,Head_y,Head_w\n",
            r"line 1 column 4: expected a column named <Joint>_x, _y, _z or _c, found 'Head_w'",
        ),
        ("t,Head_x,Head_y\n0,1,2\n", r"line 1: expected columns Head_x, Head_y and Head_z, found no Head_z"),
        ("t,Head_x,Head_y,Head_z,Head_x\n", r"line 1 column 5: expected each column once, found Head_x again"),
        ("t,Head_x,Head_y,Head_z\n", r"line 2: expected at least one row after the header, found no rows"),
        ("t,Head_x,Head_y,Head_z\n0,1,2,3\n0.1,1,2\n", r"line 3: expected 4 values .* found 3"),
        (
            "t,Head_x,Head_y,Head_z\n0,1,2,3\n0.1,1,two,3\n",
            r"line 3 column 3 \(Head_y\): expected a number, found 'two'",
        ),
        (
            "t,Head_x,Head_y,Head_z\n0,1,2,3\n0,1,2,3\n",
            r"line 3: expected a timestamp later than the previous one",
        ),
        ("t,Head_x,Head_y,Head_z\n,1,2,3\n", r"line 2: expected a finite timestamp, found nan"),
        (
            "t,Head_x,Head_y,Head_z,Head_c\n0,1,2,3,2\n",
            r"line 2 \(Head_c\): expected a confidence in \[0, 1\], found 2.0",
        ),
    ],
)
def test_broken_files(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(FormatError, match=r"track\.csv " + message):
        read_csv(_write(tmp_path, text))


def test_a_bad_cell_after_an_empty_one_is_still_found(tmp_path: Path) -> None:
    p = _write(tmp_path, "t,Head_x,Head_y,Head_z\n0.0,1,2,3\n0.1,,up,3\n")
    with pytest.raises(FormatError) as e:
        read_csv(p)
    assert (e.value.where, e.value.expected, e.value.found) == ("line 3 column 3 (Head_y)", "a number", "'up'")

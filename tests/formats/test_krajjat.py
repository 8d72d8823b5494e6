"""Krajjat Kinect v2 TSV reader: header block, real variable timestamps, joint names, broken inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import FormatError, read_krajjat


@pytest.fixture(scope="module")
def real(shared_data: Path) -> Path:
    return shared_data / "kinect_v2" / "krajjat_sequence_ainhoa_trimmed.tsv"


def test_real_file(real: Path) -> None:
    seq = read_krajjat(real)
    assert seq.positions.shape == (1100, 21, 3)
    assert len(seq.joint_set) == 21 and seq.joint_set.has("HandRight") and not seq.joint_set.has("ThumbLeft")
    step = np.diff(seq.timestamps)
    assert seq.timestamps[0] == 0.0 and seq.duration == pytest.approx(67.91, abs=0.01)
    assert 0.055 < np.median(step) < 0.065 and step.min() > 0.04 and step.max() < 0.16
    assert np.all(seq.confidence == 1.0)
    width = np.linalg.norm(seq.joint("ShoulderLeft") - seq.joint("ShoulderRight"), axis=1)
    arm = np.linalg.norm(seq.joint("ShoulderLeft") - seq.joint("ElbowLeft"), axis=1)
    assert 0.25 < np.median(width) < 0.5 and 0.2 < np.median(arm) < 0.4
    assert np.all(seq.joint("ShoulderLeft")[:, 0] < seq.joint("ShoulderRight")[:, 0])
    assert np.all(seq.joint("Head")[:, 1] > seq.joint("SpineBase")[:, 1])
    assert np.all((seq.joint("SpineMid")[:, 2] > 1.0) & (seq.joint("SpineMid")[:, 2] < 4.0))


def _write(tmp_path: Path, table: list[str], header: bool = True) -> Path:
    head = ["FrameID\t1", "system\tkinect"] if header else []
    p = tmp_path / "seq.tsv"
    p.write_text("\n".join([*head, *table]) + "\n")
    return p


COLS = "Timestamp\tHead_X\tHead_Y\tHead_Z\tHandLeft_X\tHandLeft_Y\tHandLeft_Z"


def test_small_file_and_empty_cells(tmp_path: Path) -> None:
    seq = read_krajjat(_write(tmp_path, [COLS, "0.0\t1\t2\t3\t4\t5\t6", "0.05\t1\t2\t3\t\t\t"]))
    assert seq.joint_set.names == ("Head", "HandLeft")
    np.testing.assert_array_equal(seq.timestamps, [0.0, 0.05])
    assert seq.confidence.tolist() == [[1.0, 1.0], [1.0, 0.0]]
    assert np.all(np.isnan(seq.positions[1, 1]))


def test_missing_table_header(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"seq\.tsv lines 1-3: expected a table header line starting with"):
        read_krajjat(_write(tmp_path, ["0.0\t1\t2\t3\t4\t5\t6"]))


def test_unknown_joint(tmp_path: Path) -> None:
    cols = COLS.replace("HandLeft", "Tail")
    with pytest.raises(
        FormatError, match=r"seq\.tsv line 3 column 5: expected a Kinect v2 joint name, found 'Tail'"
    ):
        read_krajjat(_write(tmp_path, [cols, "0.0\t1\t2\t3\t4\t5\t6"]))


def test_incomplete_joint_columns(tmp_path: Path) -> None:
    cols = COLS.replace("HandLeft_Y", "HandLeft_Q")
    with pytest.raises(FormatError, match=r"line 3 column 5: expected HandLeft_X, HandLeft_Y, HandLeft_Z"):
        read_krajjat(_write(tmp_path, [cols, "0.0\t1\t2\t3\t4\t5\t6"]))


def test_text_and_truncated_rows(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"seq\.tsv line 5 column 3 \(Head_Y\): expected a number, found 'up'"):
        read_krajjat(_write(tmp_path, [COLS, "0.0\t1\t2\t3\t4\t5\t6", "0.1\t1\tup\t3\t4\t5\t6"]))
    with pytest.raises(FormatError, match=r"seq\.tsv line 4: expected 7 values .* found 5"):
        read_krajjat(_write(tmp_path, [COLS, "0.0\t1\t2\t3\t4"]))


def test_time_must_increase_and_file_must_not_be_empty(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"line 5: expected a timestamp later than the previous one \(0.1\)"):
        read_krajjat(_write(tmp_path, [COLS, "0.1\t1\t2\t3\t4\t5\t6", "0.1\t1\t2\t3\t4\t5\t6"]))
    p = tmp_path / "empty.tsv"
    p.write_text("")
    with pytest.raises(FormatError, match=r"empty\.tsv line 1: .* found an empty file"):
        read_krajjat(p)
    with pytest.raises(FormatError, match=r"seq\.tsv line 4: expected at least one row of numbers, found no rows"):
        read_krajjat(_write(tmp_path, [COLS]))


HEADER = "Timestamp then 3 columns <Joint>_X, <Joint>_Y, <Joint>_Z per joint"


@pytest.mark.parametrize(
    ("lines", "where", "expected", "found"),
    [
        ([], "line 1", "key<TAB>value header lines then a Timestamp table", "an empty file"),
        (["FrameID\t1", "0.0\t1\t2\t3"], "lines 1-4", "a table header line starting with 'Timestamp<TAB>'",
         "none"),
        (["Timestamp\tHead_X\tHead_Y"], "line 3", HEADER, "3 columns"),
        (["Timestamp"], "line 3", HEADER, "1 columns"),
        (["Timestamp\t\tHead_X\tHead_Y\tHead_Z"], "line 3", HEADER, "5 columns"),  # an empty cell
        ([COLS.replace("HandLeft_Y", "HandLeft_Q")], "line 3 column 5", "HandLeft_X, HandLeft_Y, HandLeft_Z",
         "HandLeft_X, HandLeft_Q, HandLeft_Z"),
        ([COLS.replace("Head_Y", "Head_Q")], "line 3 column 2", "Head_X, Head_Y, Head_Z",
         "Head_X, Head_Q, Head_Z"),
        (["Timestamp\tHand_Left_X\tHand_Left_Y\tHand_Left_Z"], "line 3 column 2", "a Kinect v2 joint name",
         "'Hand_Left'"),
        ([COLS.replace("HandLeft", "Head")], "line 3 column 5", "each joint once", "Head again"),
        ([COLS], "line 4", "at least one row of numbers", "no rows"),
        ([COLS, "0.0\t1\t2\t3\t4"], "line 4", "7 values (Timestamp then 2 joints x X Y Z)", "5"),
        ([COLS, "0.2\t1\t2\t3\t4\t5\t6", "0.1\t1\t2\t3\t4\t5\t6"], "line 5",
         "a timestamp later than the previous one (0.2)", "0.1"),
    ],
)  # fmt: skip
def test_every_error_names_file_place_expectation_and_finding(
    tmp_path: Path, lines: list[str], where: str, expected: str, found: str
) -> None:
    path = tmp_path / "seq.tsv"
    path.write_text("\n".join(["FrameID\t1", "Date recording\t2024", *lines]) if lines else "")
    with pytest.raises(FormatError) as e:
        read_krajjat(path)
    assert (e.value.path, e.value.where, e.value.expected, e.value.found) == (str(path), where, expected, found)
    assert str(e.value) == f"{path} {where}: expected {expected}, found {found}"


def test_the_joint_set_is_the_files_own_joints_in_order(tmp_path: Path) -> None:
    seq = read_krajjat(_write(tmp_path, [COLS, "0.0\t0\t0\t0\t4\t5\t6"]))
    assert seq.joint_set.name == "kinect_v2_krajjat" and seq.joint_set.names == ("Head", "HandLeft")
    assert dict(seq.joint_set.canonical) == {"Head": "Head", "HandLeft": "HandLeft"}
    assert seq.confidence.dtype == np.float64 and seq.confidence.tolist() == [[0.0, 1.0]]  # all-zero: untracked
    assert seq.source == str(tmp_path / "seq.tsv")


def test_a_header_key_that_starts_with_timestamp_is_not_the_table(tmp_path: Path) -> None:
    p = tmp_path / "seq.tsv"
    p.write_text("Timestamp offset\t0.5\n" + COLS + "\n0.0\t1\t2\t3\t4\t5\t6\n")
    seq = read_krajjat(p)
    assert seq.joint_set.names == ("Head", "HandLeft") and seq.timestamps.tolist() == [0.0]

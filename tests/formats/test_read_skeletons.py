"""read_skeletons: format detection from names and content, explicit formats, options, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import FormatError, detect_format, read_skeletons, write_csv
from telearm.skeleton import KINECT_V1, SkeletonSequence


@pytest.mark.parametrize(
    ("relative", "expected", "frames"),
    [
        ("kinect_v1/msr_action3d/a01_s01_e01_skeleton3D.txt", "msr-action3d", 54),
        ("kinect_v1/msrc12/P1_1_1_p06.csv", "msrc12", 1027),
        ("paired/keraal/G3-Kinect-CTK-P1T1-Unknown-C-0.txt", "keraal-kinect", 197),
        ("paired/keraal/G3-Vicon-CTK-P1T1-Unknown-C-0.txt", "keraal-vicon", 390),
        ("paired/keraal/G3-BP-CTK-P1T1-Unknown-C-0.json", "keraal-blazepose", 196),
        ("kinect_v2/krajjat_sequence_ainhoa_trimmed.tsv", "krajjat", 1100),
        ("mocap/dhp19/S1_1_1.mat", "dhp19", 2379),
    ],
)
def test_detects_every_real_format(shared_data: Path, relative: str, expected: str, frames: int) -> None:
    path = shared_data / relative
    assert detect_format(path) == expected
    assert len(read_skeletons(path)) == frames


def test_generic_csv_is_told_apart_from_msrc12(tmp_path: Path) -> None:
    seq = SkeletonSequence(np.array([0.0, 0.5]), np.ones((2, 20, 3)), np.ones((2, 20)), KINECT_V1)
    write_csv(tmp_path / "mine.csv", seq)
    assert detect_format(tmp_path / "mine.csv") == "csv"
    back = read_skeletons(tmp_path / "mine.csv")
    np.testing.assert_array_equal(back.joint("SpineBase"), seq.joint("SpineBase"))
    (tmp_path / "other.csv").write_text("timestamp,signal\n0,1\n")
    with pytest.raises(FormatError, match=r"other\.csv line 1: expected a generic CSV header"):
        read_skeletons(tmp_path / "other.csv")


def test_explicit_format_and_options(project_data: Path) -> None:
    path = project_data / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
    seq = read_skeletons(path, "KERAAL_kinect", frame_rate=10.0)
    assert len(seq) == 197 and seq.timestamps[1] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="unknown format 'kinect9'"):
        read_skeletons(path, "kinect9")
    # The wrong explicit format is caught by the reader, with the line and what was expected.
    with pytest.raises(FormatError, match=r"line 1: expected 119 numbers"):
        read_skeletons(path, "keraal-vicon")


def test_unknown_file_kind(tmp_path: Path) -> None:
    (tmp_path / "notes.md").write_text("hello")
    with pytest.raises(FormatError, match=r"notes\.md file name: expected a name or extension of a known format"):
        read_skeletons(tmp_path / "notes.md")


@pytest.mark.parametrize(
    ("name", "content", "expected"),
    [
        ("a01_s02_e03_skeleton3D.txt", b"", "msr-action3d"),
        ("G3-Kinect-CTK.txt", b"", "keraal-kinect"),
        ("kinect_take.txt", b"", "keraal-kinect"),
        ("G3-Vicon-CTK.txt", b"", "keraal-vicon"),
        ("G3-BP-CTK.json", b"", "keraal-blazepose"),
        ("S1_1_1.mat", b"", "dhp19"),
        ("take.tsv", b"", "krajjat"),
        ("mine.csv", b"t,Head_x,Head_y,Head_z\n", "csv"),
        ("bom.csv", "\ufefft ,Head_x,Head_y,Head_z\n".encode(), "csv"),  # a BOM and a blank before the comma
        ("P1_1_1_p06.csv", b"\n\n40 0.1 -2.5E-01 1e+00\n", "msrc12"),  # blank lines, exponents either case
    ],
)
def test_detection_by_name_and_first_line(tmp_path: Path, name: str, content: bytes, expected: str) -> None:
    (tmp_path / name).write_bytes(content)
    assert detect_format(tmp_path / name) == expected


@pytest.mark.parametrize(
    ("name", "content", "where", "found"),
    [
        ("notes.txt", b"1 2 3\n", "file name", "notes.txt"),  # a .txt must be named as MSR or KERAAL
        ("vicon.dat", b"", "file name", "vicon.dat"),
        ("empty.csv", b"\n\n", "line 1", "'nothing'"),
        ("words.csv", b"hello world\n", "line 1", "'hello world'"),
        ("commas.csv", b"1,2,3\n", "line 1", "'1,2,3'"),
        ("binary.csv", b"\xff\xfe1 2 3\n", "line 1", "'\ufffd\ufffd1 2 3'"),  # undecodable bytes, not a crash
    ],
)
def test_undetectable_files_say_why(tmp_path: Path, name: str, content: bytes, where: str, found: str) -> None:
    (tmp_path / name).write_bytes(content)
    with pytest.raises(FormatError) as e:
        detect_format(tmp_path / name)
    assert (e.value.where, e.value.found) == (where, found)
    if where == "file name":
        assert e.value.expected == (
            "a name or extension of a known format (or pass format=, one of csv, msr-action3d, msrc12, "
            "keraal-kinect, keraal-vicon, keraal-blazepose, krajjat, dhp19)"
        )
    else:
        assert e.value.expected == 'a generic CSV header "t,..." or MSRC-12 rows of numbers'


def test_paths_that_are_not_recordings(tmp_path: Path) -> None:
    from telearm.errors import SourceNotFoundError

    with pytest.raises(FormatError) as e:
        read_skeletons(tmp_path)
    assert (e.value.path, e.value.where, e.value.expected, e.value.found) == (
        str(tmp_path), "path", "a recording file", "a directory"
    )
    with pytest.raises(SourceNotFoundError, match=r"^/.*/gone\.csv: no such recording$"):
        read_skeletons(tmp_path / "gone.csv")
    (tmp_path / "take.csv").write_text("t,Head_x,Head_y,Head_z\n0,1,2,3\n")
    with pytest.raises(FormatError) as e:
        read_skeletons(tmp_path / "take.csv", format="bvh")
    assert (e.value.where, e.value.found) == ("unknown format 'bvh'", "no such reader")
    assert e.value.expected == (
        "one of csv, msr-action3d, msrc12, keraal-kinect, keraal-vicon, keraal-blazepose, krajjat, dhp19"
    )

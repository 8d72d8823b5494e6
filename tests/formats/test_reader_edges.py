"""Edges of the readers and the CSV writer: slow frame rates, exact layouts in messages, what is written."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import (
    FormatError,
    read_csv,
    read_dhp19,
    read_keraal_blazepose,
    read_keraal_kinect,
    read_keraal_vicon,
    read_skeletons,
    write_csv,
)
from telearm.skeleton import CANONICAL, JointSet, SkeletonSequence

KINECT_LAYOUT = '(25 kinect_v2 joints x "x y z qx qy qz qw")'


def test_a_vicon_target_at_the_origin_is_untracked_even_with_an_orientation(tmp_path: Path) -> None:
    row = np.zeros((17, 7))
    row[:, 0:3] = [100.0, 200.0, 300.0]
    row[:, 6] = 1.0
    row[14] = [0.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.8]  # Head: no position, a real orientation
    p = tmp_path / "G3-Vicon-x.txt"
    p.write_text(" ".join(repr(float(v)) for v in row.ravel()) + "\n")
    assert read_keraal_vicon(p).joint_confidence("Head").tolist() == [0.0]


def test_frame_rates_below_one_per_second_are_rates_too(tmp_path: Path) -> None:
    p = tmp_path / "G3-Kinect-x.txt"
    p.write_text(("1.0 " * 175 + "\n") * 2)
    np.testing.assert_array_equal(read_keraal_kinect(p, frame_rate=0.5).timestamps, [0.0, 2.0])
    bp = tmp_path / "G3-BP-x.json"
    bp.write_text('{"positions": {"1.0": {}, "2.0": {}}}')
    np.testing.assert_array_equal(read_keraal_blazepose(bp, frame_rate=0.5).timestamps, [0.0, 2.0])


def test_layouts_in_messages_say_what_a_row_is(tmp_path: Path) -> None:
    p = tmp_path / "G3-Kinect-x.txt"
    p.write_text("1.0 2.0\n")
    with pytest.raises(FormatError) as e:
        read_keraal_kinect(p)
    assert (e.value.where, e.value.expected, e.value.found) == ("line 1", f"175 numbers {KINECT_LAYOUT}", "2")
    p.write_text("\n")
    with pytest.raises(FormatError) as e:
        read_keraal_kinect(p)
    assert e.value.expected == f"rows of 175 numbers {KINECT_LAYOUT}"
    c = tmp_path / "take.csv"
    c.write_text("t,Head_x,Head_y,Head_z\n0,1,2\n")
    with pytest.raises(FormatError) as e:
        read_csv(c)
    assert (e.value.where, e.value.found) == ("line 2", "3")
    assert e.value.expected == "4 values (t,<Joint>_x,<Joint>_y,<Joint>_z[,<Joint>_c]... with 1 joints)"


def test_csv_joint_names_are_split_at_their_last_underscore(tmp_path: Path) -> None:
    c = tmp_path / "take.csv"
    c.write_text("t,Hand_Left_x,Hand_Left_y,Hand_Left_z\n0,1,2,3\n")
    with pytest.raises(FormatError) as e:
        read_csv(c)
    assert (e.value.where, e.value.found) == ("line 1 column 2", "'Hand_Left'")
    assert e.value.expected == "a canonical joint name (SpineBase, ..., ThumbRight)"


def test_the_writer_leaves_missing_values_empty_and_refuses_sets_without_canonical_names(tmp_path: Path) -> None:
    pos = np.ones((2, len(CANONICAL), 3))
    pos[1, 0] = np.nan
    conf = np.ones((2, len(CANONICAL)))
    out = tmp_path / "w.csv"
    write_csv(out, SkeletonSequence(np.array([0.0, 0.5]), pos, conf, CANONICAL))
    second = out.read_text().splitlines()[2].split(",")
    assert second[:5] == ["0.5", "", "", "", "1.0"]  # SpineBase x, y, z empty; its confidence as given
    odd = JointSet("odd", ("Tail",), {})
    with pytest.raises(ValueError, match=r"^joint set odd has no joints with canonical names to write$"):
        write_csv(out, SkeletonSequence(np.array([0.0]), np.ones((1, 1, 3)), np.ones((1, 1)), odd))


def test_a_bad_rate_or_format_names_the_file(tmp_path: Path) -> None:
    import scipy.io

    from telearm.formats.dhp19 import DHP19_NAMES

    m = tmp_path / "S1_1_1.mat"
    scipy.io.savemat(str(m), {"XYZPOS": {n: np.ones((2, 3)) for n in DHP19_NAMES}})
    with pytest.raises(ValueError, match=r"S1_1_1\.mat: frame_rate must be a positive number"):
        read_dhp19(m, frame_rate=0.0)
    with pytest.raises(FormatError) as e:
        read_skeletons(m, format="bvh")
    assert e.value.path == str(m)

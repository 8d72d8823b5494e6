"""MSRC-12 reader: microsecond ticks to seconds, leading untracked rows, anatomy, broken inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import FormatError, read_msrc12
from telearm.skeleton import KINECT_V1


@pytest.fixture(scope="module", params=["P1_1_1_p06.csv", "P1_1_1_p19.csv"])
def real(request: pytest.FixtureRequest, shared_data: Path) -> Path:
    return shared_data / "kinect_v1" / "msrc12" / request.param


def test_shape_and_seconds(real: Path) -> None:
    seq = read_msrc12(real)
    raw = np.loadtxt(real)
    assert seq.joint_set is KINECT_V1
    assert seq.positions.shape == (raw.shape[0], 20, 3)
    assert seq.timestamps[0] == 0.0
    np.testing.assert_allclose(seq.timestamps, (raw[:, 0] - raw[0, 0]) * 1e-6)
    step = np.median(np.diff(seq.timestamps))
    assert 1 / 31 < step < 1 / 29  # ticks are microseconds: the Kinect's 30 frames/s
    np.testing.assert_array_equal(seq.positions, raw[:, 1:].reshape(-1, 20, 4)[:, :, :3])


def test_leading_zero_rows_are_untracked(real: Path) -> None:
    seq = read_msrc12(real)
    assert np.all(seq.confidence[:20] == 0.0)
    assert np.all(seq.confidence[20:] == 1.0)
    assert not seq[0].tracked and seq[20].tracked


def test_anatomy_and_left_right(real: Path) -> None:
    seq = read_msrc12(real).slice(20, None)  # type: ignore[arg-type]
    width = np.linalg.norm(seq.joint("ShoulderLeft") - seq.joint("ShoulderRight"), axis=1)
    arm = np.linalg.norm(seq.joint("ShoulderRight") - seq.joint("ElbowRight"), axis=1)
    assert 0.25 < np.median(width) < 0.5
    assert 0.2 < np.median(arm) < 0.4
    assert np.all(seq.joint("ShoulderLeft")[:, 0] < seq.joint("ShoulderRight")[:, 0])
    assert np.all(seq.joint("Head")[:, 1] > seq.joint("SpineBase")[:, 1])


def _rows(n: int) -> list[str]:
    rng = np.random.default_rng(1)
    return [" ".join([str(1000 + 33333 * i), *(f"{v:.5f}" for v in rng.uniform(0.1, 1, 80))]) for i in range(n)]


def test_comma_separated_variant(tmp_path: Path) -> None:
    p = tmp_path / "g.csv"
    p.write_text("\n".join(r.replace(" ", ",") for r in _rows(3)))
    seq = read_msrc12(p)
    np.testing.assert_allclose(seq.timestamps, [0, 0.033333, 0.066666])


def test_truncated_row(tmp_path: Path) -> None:
    rows = _rows(4)
    rows[2] = rows[2].rsplit(" ", 1)[0]
    p = tmp_path / "t.csv"
    p.write_text("\n".join(rows))
    with pytest.raises(FormatError, match=r"t\.csv line 3: expected 81 numbers \(a timestamp.*found 80$"):
        read_msrc12(p)


def test_text_in_a_number_field(tmp_path: Path) -> None:
    rows = _rows(4)
    cells = rows[3].split()
    cells[6] = "0.1.2"
    rows[3] = " ".join(cells)
    p = tmp_path / "x.csv"
    p.write_text("\n".join(rows))
    with pytest.raises(FormatError, match=r"x\.csv line 4 column 7 \(Spine_y\): expected a number, found '0.1.2'"):
        read_msrc12(p)


def test_time_going_backwards(tmp_path: Path) -> None:
    rows = _rows(4)
    rows[2], rows[3] = rows[3], rows[2]
    p = tmp_path / "b.csv"
    p.write_text("\n".join(rows))
    with pytest.raises(FormatError, match=r"b\.csv line 4: expected a timestamp later than the previous one"):
        read_msrc12(p)


def test_empty_file(tmp_path: Path) -> None:
    p = tmp_path / "e.csv"
    p.write_text("")
    with pytest.raises(FormatError, match=r"e\.csv line 1: .* found an empty file"):
        read_msrc12(p)


def test_an_empty_cell_in_the_comma_variant_is_named(tmp_path: Path) -> None:
    p = tmp_path / "g.csv"
    rows = [r.replace(" ", ",") for r in _rows(2)]
    cells = rows[1].split(",")
    cells[2] = ""
    p.write_text("\n".join([rows[0], ",".join(cells)]))
    with pytest.raises(FormatError) as e:
        read_msrc12(p)
    assert (e.value.where, e.value.found) == ("line 2 column 3 (HipCenter_y)", "an empty cell")
    assert e.value.expected == "a number"


def test_the_separator_is_the_first_rows_and_empty_files_are_named(tmp_path: Path) -> None:
    p = tmp_path / "g.csv"
    rows = _rows(2)
    p.write_text("\n".join([rows[0].replace(" ", ","), rows[1]]))  # commas, then spaces: line 2 is wrong
    with pytest.raises(FormatError) as e:
        read_msrc12(p)
    assert e.value.where == "line 2" and e.value.found == "1"
    p.write_text(rows[0].replace(" ", ","))
    assert read_msrc12(p).confidence.dtype == np.float64
    p.write_text("\n \n")
    with pytest.raises(FormatError) as e:
        read_msrc12(p)
    assert (e.value.where, e.value.found) == ("line 1", "an empty file")
    assert e.value.expected.startswith("rows of 81 numbers (a timestamp, then 20 joints x")

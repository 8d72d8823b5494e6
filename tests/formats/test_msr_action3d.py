"""MSR Action3D reader: the real files (units, rate, left/right, untracked frames) and broken inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import FormatError, read_msr_action3d
from telearm.skeleton import MSR_ACTION3D


@pytest.fixture(scope="module")
def msr(shared_data: Path) -> Path:
    return shared_data / "kinect_v1" / "msr_action3d"


def _tracked(seq):  # frames where any joint has a real position
    return np.any(seq.positions != 0.0, axis=(1, 2))


def _dist(seq, a: str, b: str) -> np.ndarray:
    keep = _tracked(seq)
    return np.linalg.norm(seq.joint(a)[keep] - seq.joint(b)[keep], axis=1)


def test_first_file_shape_rate_and_columns(msr: Path) -> None:
    path = msr / "a01_s01_e01_skeleton3D.txt"
    seq = read_msr_action3d(path)
    raw = np.loadtxt(path).reshape(-1, 20, 4)
    assert len(seq) == 54 == raw.shape[0]
    assert seq.joint_set is MSR_ACTION3D
    np.testing.assert_array_equal(seq.timestamps, np.arange(54) / 15.0)
    np.testing.assert_array_equal(seq.positions, raw[:, :, :3])
    np.testing.assert_array_equal(seq.confidence, np.any(raw[:, :, :3] != 0, axis=-1).astype(float))
    kept = read_msr_action3d(path, confidence="file")
    np.testing.assert_array_equal(kept.confidence, raw[:, :, 3])  # the file's column, on request
    assert seq.source == str(path)


def test_every_file_is_metres_in_kinect_space(msr: Path) -> None:
    files = sorted(msr.glob("*_skeleton3D.txt"))
    assert len(files) == 292
    widths, arms = [], []
    for f in files:
        seq = read_msr_action3d(f)
        if not _tracked(seq).any():
            continue
        widths.append(np.median(_dist(seq, "ShoulderLeft", "ShoulderRight")))
        arms.append(np.median(_dist(seq, "ShoulderLeft", "ElbowLeft")))
        arms.append(np.median(_dist(seq, "ShoulderRight", "ElbowRight")))
        depth = seq.joint("SpineShoulder")[_tracked(seq), 2]
        assert np.all((depth > 1.0) & (depth < 5.0)), f.name
        # y is up: the head is above the hips (in the median frame: action 13 is "bend").
        up = seq.joint("Head")[_tracked(seq), 1] - seq.joint("SpineBase")[_tracked(seq), 1]
        assert np.median(up) > 0.2, f.name
    assert len(widths) == 291
    assert min(widths) >= 0.25 and max(widths) <= 0.5
    assert min(arms) >= 0.2 and max(arms) <= 0.4


def test_left_shoulder_is_at_smaller_x(msr: Path) -> None:
    share = []
    for f in sorted(msr.glob("*_skeleton3D.txt")):
        seq = read_msr_action3d(f)
        keep = _tracked(seq)
        if keep.any():
            share.append(np.mean(seq.joint("ShoulderLeft")[keep, 0] < seq.joint("ShoulderRight")[keep, 0]))
    assert np.median(share) == 1.0
    assert np.mean(np.array(share) >= 0.9) > 0.95


def test_high_arm_wave_is_done_with_the_right_arm(msr: Path) -> None:
    """Action 1: chain 2-9-11-13 waves in every file, and it is the right arm (joint 2 at larger x)."""
    files = sorted(msr.glob("a01_*_skeleton3D.txt"))
    assert len(files) == 15
    for f in files:
        seq = read_msr_action3d(f)
        keep = _tracked(seq)
        head_y = seq.joint("Head")[keep, 1]
        right_up = np.max(seq.joint("HandRight")[keep, 1] - head_y)
        left_up = np.max(seq.joint("HandLeft")[keep, 1] - head_y)
        assert right_up > left_up + 0.5, f.name
        right_moves = np.std(seq.joint("HandRight")[keep], axis=0).sum()
        left_moves = np.std(seq.joint("HandLeft")[keep], axis=0).sum()
        assert right_moves > 4 * left_moves, f.name
        assert np.mean(seq.joint("ShoulderLeft")[keep, 0] < seq.joint("ShoulderRight")[keep, 0]) > 0.9


def test_all_zero_file_is_untracked_not_a_pose(msr: Path) -> None:
    seq = read_msr_action3d(msr / "a13_s09_e02_skeleton3D.txt")
    assert len(seq) == 38
    assert np.all(seq.confidence == 0.0)
    assert not any(frame.tracked for frame in seq)


def test_all_zero_frames_get_confidence_zero(msr: Path) -> None:
    seq = read_msr_action3d(msr / "a13_s09_e03_skeleton3D.txt", confidence="tracked")
    zero = ~_tracked(seq)
    assert zero.sum() == 740 and len(seq) == 936
    assert np.all(seq.confidence[zero] == 0.0)
    assert np.all(seq.confidence[~zero] == 1.0)


def test_tracked_mode_trusts_torso_joints_that_the_file_marks_zero(msr: Path) -> None:
    seq = read_msr_action3d(msr / "a01_s01_e01_skeleton3D.txt", confidence="file")
    tracked = read_msr_action3d(msr / "a01_s01_e01_skeleton3D.txt")  # the default
    # The file's fourth column is 0 for the spine in most frames although its position is sound.
    assert np.mean(seq.joint_confidence("SpineMid") == 0.0) > 0.5
    assert np.all(tracked.joint_confidence("SpineMid") == 1.0)
    np.testing.assert_array_equal(seq.positions, tracked.positions)
    with pytest.raises(ValueError, match="confidence"):
        read_msr_action3d(msr / "a01_s01_e01_skeleton3D.txt", confidence="maybe")  # type: ignore[arg-type]


# --- broken inputs -------------------------------------------------------------------------------------------


def _frames(n: int) -> list[str]:
    rng = np.random.default_rng(0)
    return [f"{x:.6f} {y:.6f} {z:.6f} 1.000000" for x, y, z in rng.uniform(0.1, 2.0, (20 * n, 3))]


def _write(tmp_path: Path, lines: list[str], name: str = "a01_s01_e01_skeleton3D.txt") -> Path:
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_good_synthetic_file_reads(tmp_path: Path) -> None:
    seq = read_msr_action3d(_write(tmp_path, _frames(3)), frame_rate=30.0)
    assert len(seq) == 3
    np.testing.assert_allclose(seq.timestamps, [0, 1 / 30, 2 / 30])


def test_truncated_row(tmp_path: Path) -> None:
    lines = _frames(3)
    lines[40] = " ".join(lines[40].split()[:3])
    with pytest.raises(FormatError) as e:
        read_msr_action3d(_write(tmp_path, lines))
    expected = 'a01_s01_e01_skeleton3D.txt line 41: expected 4 numbers "x y z confidence", found 3'
    assert str(e.value).endswith(expected)


def test_too_many_columns(tmp_path: Path) -> None:
    lines = _frames(2)
    lines[7] += " 0.5"
    with pytest.raises(FormatError, match=r'line 8: expected 4 numbers "x y z confidence", found 5'):
        read_msr_action3d(_write(tmp_path, lines))


def test_text_in_a_number_field(tmp_path: Path) -> None:
    lines = _frames(2)
    x, _, z, c = lines[4].split()
    lines[4] = f"{x} abc {z} {c}"
    with pytest.raises(FormatError) as e:
        read_msr_action3d(_write(tmp_path, lines))
    assert "skeleton3D.txt line 5 column 2 (y): expected a number, found 'abc'" in str(e.value)


def test_line_count_not_a_multiple_of_20(tmp_path: Path) -> None:
    lines = _frames(3)[:-7]
    with pytest.raises(FormatError) as e:
        read_msr_action3d(_write(tmp_path, lines))
    msg = str(e.value)
    assert "line 53:" in msg and "multiple of 20 lines" in msg and "found 53 lines" in msg
    assert "truncated frame of 13 lines" in msg


@pytest.mark.parametrize("content", ["", "\n\n  \n"])
def test_empty_file(tmp_path: Path, content: str) -> None:
    p = tmp_path / "a02_s01_e01_skeleton3D.txt"
    p.write_text(content)
    with pytest.raises(FormatError, match=r"a02_s01_e01_skeleton3D.txt line 1: expected 20 lines .* an empty"):
        read_msr_action3d(p)


def test_confidence_out_of_range(tmp_path: Path) -> None:
    lines = _frames(1)
    lines[2] = " ".join([*lines[2].split()[:3], "3.5"])
    with pytest.raises(FormatError, match=r"line 3 \(confidence\): expected a confidence in \[0, 1\], found 3.5"):
        read_msr_action3d(_write(tmp_path, lines))


def test_nan_joint_is_unconfident_not_an_error(tmp_path: Path) -> None:
    lines = _frames(2)
    lines[21] = "nan nan nan 1.0"
    seq = read_msr_action3d(_write(tmp_path, lines))
    assert seq.confidence[1, 1] == 0.0
    assert np.count_nonzero(seq.confidence == 0.0) == 1


def test_not_utf8(tmp_path: Path) -> None:
    p = tmp_path / "a03_s01_e01_skeleton3D.txt"
    p.write_bytes(b"0 0 0 1\n0 0 \xff 1\n")
    with pytest.raises(FormatError, match=r"line 2: expected UTF-8 text, found byte 0xff"):
        read_msr_action3d(p)


def test_confidence_errors_name_the_file_and_the_options_are_checked(tmp_path: Path) -> None:
    lines = _frames(1)
    lines[2] = " ".join([*lines[2].split()[:3], "-0.5"])
    path = _write(tmp_path, lines)
    with pytest.raises(FormatError) as e:
        read_msr_action3d(path)
    assert (e.value.path, e.value.where, e.value.found) == (str(path), "line 3 (confidence)", "-0.5")
    good = _write(tmp_path, _frames(1), name="a02_s01_e01_skeleton3D.txt")
    with pytest.raises(ValueError, match=r"^confidence must be 'file' or 'tracked', got 'maybe'$"):
        read_msr_action3d(good, confidence="maybe")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"a02_s01_e01_skeleton3D\.txt: frame_rate must be a positive number"):
        read_msr_action3d(good, frame_rate=0.0)
    seq = read_msr_action3d(good)
    assert seq.confidence.dtype == np.float64 and seq.source == str(good)


def test_a_truncated_frame_is_reported_with_the_file(tmp_path: Path) -> None:
    path = _write(tmp_path, _frames(2)[:25])
    with pytest.raises(FormatError) as e:
        read_msr_action3d(path)
    assert (e.value.path, e.value.where) == (str(path), "line 25")
    assert e.value.found == "25 lines: 1 frames and a truncated frame of 5 lines"

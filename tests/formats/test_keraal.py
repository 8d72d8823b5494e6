"""KERAAL readers (Kinect v2, Vicon, BlazePose) on the shipped copies and the shared originals."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from telearm.formats import (
    FormatError,
    read_keraal_blazepose,
    read_keraal_kinect,
    read_keraal_kinect_orientations,
    read_keraal_vicon,
    read_keraal_vicon_orientations,
)
from telearm.formats.keraal import VICON_TO_KINECT
from telearm.skeleton import BLAZEPOSE, KERAAL_VICON, KINECT_V2

STEM = "CTK-P1T1-Unknown-C-0"
KINECT = f"G3-Kinect-{STEM}.txt"
VICON = f"G3-Vicon-{STEM}.txt"
BP = f"G3-BP-{STEM}.json"


@pytest.fixture(params=["project", "shared"])
def folder(request: pytest.FixtureRequest, project_data: Path) -> Path:
    """The copies shipped in data/keraal (always there) and the originals in ../shared/data (if present)."""
    if request.param == "project":
        return project_data / "keraal"
    return request.getfixturevalue("shared_data") / "paired" / "keraal"


def test_shipped_copies_are_the_originals_with_licence(project_data: Path, shared_data: Path) -> None:
    for name in (KINECT, VICON, BP, "LICENSE"):
        ours = (project_data / "keraal" / name).read_bytes()
        assert ours == (shared_data / "paired" / "keraal" / name).read_bytes(), name
    licence = (project_data / "keraal" / "LICENSE").read_text()
    assert "BSD 2-Clause" in licence and "nguyensmai" in licence
    assert "Devanne" in (project_data / "keraal" / "README.md").read_text()


def _median_dist(seq, a: str, b: str) -> float:
    return float(np.median(np.linalg.norm(seq.joint(a) - seq.joint(b), axis=1)))


def test_kinect(folder: Path) -> None:
    seq = read_keraal_kinect(folder / KINECT)
    assert seq.joint_set is KINECT_V2
    assert seq.positions.shape == (197, 25, 3)
    np.testing.assert_array_equal(seq.timestamps, np.arange(197) / 30.0)
    assert np.all(seq.confidence == 1.0)
    assert 0.25 < _median_dist(seq, "ShoulderLeft", "ShoulderRight") < 0.5
    assert 0.2 < _median_dist(seq, "ShoulderLeft", "ElbowLeft") < 0.4
    assert np.all(seq.joint("ShoulderLeft")[:, 0] < seq.joint("ShoulderRight")[:, 0])
    assert np.all(seq.joint("Head")[:, 1] > seq.joint("SpineBase")[:, 1])
    # Seated, facing the sensor: the knees are nearer the sensor (smaller z) than the hips.
    assert np.all(seq.joint("KneeLeft")[:, 2] < seq.joint("SpineBase")[:, 2])
    assert read_keraal_kinect(folder / KINECT, frame_rate=15.0).duration == pytest.approx(2 * seq.duration)


def test_kinect_orientations(folder: Path) -> None:
    q = read_keraal_kinect_orientations(folder / KINECT)
    raw = np.loadtxt(folder / KINECT).reshape(-1, 25, 7)
    np.testing.assert_array_equal(q, raw[:, :, 3:])
    leaves = [KINECT_V2.index(j) for j in ("Head", "FootLeft", "FootRight", "HandTipLeft", "ThumbRight")]
    assert np.all(q[:, leaves] == 0.0)  # the SDK gives leaf joints no orientation
    inner = np.delete(q, [3, 15, 19, 21, 22, 23, 24], axis=1)
    np.testing.assert_allclose(np.linalg.norm(inner, axis=-1), 1.0, atol=1e-4)


def test_vicon_metres_and_kinect_axes(folder: Path) -> None:
    seq = read_keraal_vicon(folder / VICON)
    raw = np.loadtxt(folder / VICON).reshape(-1, 17, 7)
    assert seq.joint_set is KERAAL_VICON
    assert seq.positions.shape == (390, 17, 3)
    np.testing.assert_allclose(seq.timestamps[1], 1 / 60.0)
    assert np.all(seq.confidence == 1.0)
    np.testing.assert_allclose(seq.positions[:, :, 0], -raw[:, :, 1] / 1000)
    np.testing.assert_allclose(seq.positions[:, :, 1], raw[:, :, 2] / 1000)
    np.testing.assert_allclose(seq.positions[:, :, 2], -raw[:, :, 0] / 1000)

    def at(name: str) -> np.ndarray:
        return seq.positions[:, KERAAL_VICON.names.index(name)]

    # Targets sit on the shoulders' surface, not at the joint centres: narrower than a Kinect's shoulders.
    assert 0.15 < _median_dist(seq, "ShoulderLeft", "ShoulderRight") < 0.5
    assert np.all(at("LeftShoulder")[:, 0] < at("RightShoulder")[:, 0])
    assert np.all(at("LeftHand")[:, 0] < at("RightHand")[:, 0])
    # y up: head above chest above hips above tibias above feet.
    for upper, lower in [("Head", "Chest"), ("Chest", "Hips"), ("Hips", "LeftTibia"), ("LeftTibia", "LeftFoot")]:
        assert np.all(at(upper)[:, 1] > at(lower)[:, 1]), (upper, lower)
    # Facing -z (towards a Kinect): knees ahead of the hips, chest ahead of the shoulder targets.
    assert np.all(at("LeftTibia")[:, 2] < at("Hips")[:, 2] - 0.2)
    assert np.all(at("Chest")[:, 2] < at("LeftShoulder")[:, 2])
    assert 0.4 < float(np.median(at("Head")[:, 1] - at("Hips")[:, 1])) < 0.8


def test_vicon_spans_the_same_time_as_kinect(folder: Path) -> None:
    """At the assumed 60 and 30 frames/s the two recordings of one exercise last about as long."""
    vicon = read_keraal_vicon(folder / VICON)
    kinect = read_keraal_kinect(folder / KINECT)
    assert vicon.duration == pytest.approx(kinect.duration, rel=0.02)


def test_vicon_orientations_follow_the_axis_change(folder: Path) -> None:
    q = read_keraal_vicon_orientations(folder / VICON)
    raw = np.loadtxt(folder / VICON).reshape(-1, 17, 7)[:, :, 3:]
    expected = (Rotation.from_matrix(VICON_TO_KINECT) * Rotation.from_quat(raw.reshape(-1, 4))).as_matrix()
    got = Rotation.from_quat(q.reshape(-1, 4)).as_matrix()
    np.testing.assert_allclose(got, expected, atol=1e-5)


def test_blazepose(folder: Path) -> None:
    seq = read_keraal_blazepose(folder / BP)
    doc = json.loads((folder / BP).read_text())["positions"]
    assert seq.joint_set is BLAZEPOSE
    assert seq.positions.shape == (196, 33, 3)
    np.testing.assert_allclose(seq.timestamps, np.arange(196) / 30.0)
    assert np.all(seq.confidence == 1.0)
    nose = doc["1.0"]["Nose"]
    np.testing.assert_allclose(seq.positions[0, 0], [1 - nose[0], 1 - nose[1], nose[2]])
    xy = seq.positions[:, :, :2]
    assert xy.min() > 0.0 and xy.max() < 1.0  # normalised image units, not metres
    assert np.all(seq.joint("Head")[:, 1] > seq.joint("HipLeft")[:, 1])  # y up
    assert np.all(seq.joint("ShoulderLeft")[:, 0] < seq.joint("ShoulderRight")[:, 0])  # Kinect left/right


def test_blazepose_frames_sorted_numerically_and_missing_keypoints(tmp_path: Path) -> None:
    frames = {k: {"Nose": [0.1 * i, 0.2, 0.3]} for i, k in [(10, "10.0"), (2, "2.0"), (1, "1.0")]}
    p = tmp_path / "bp.json"
    p.write_text(json.dumps({"positions": frames}))
    seq = read_keraal_blazepose(p, frame_rate=10.0)
    np.testing.assert_allclose(seq.timestamps, [0.0, 0.1, 0.9])
    np.testing.assert_allclose(seq.positions[:, 0, 0], [0.9, 0.8, 0.0])
    assert np.all(seq.confidence[:, 0] == 1.0) and np.all(seq.confidence[:, 1:] == 0.0)
    assert np.all(np.isnan(seq.positions[:, 1:]))


# --- broken inputs -------------------------------------------------------------------------------------------


def _lines(folder: Path, name: str, n: int = 5) -> list[str]:
    return (folder / name).read_text().splitlines()[:n]


@pytest.mark.parametrize(
    ("name", "reader", "count"), [(KINECT, read_keraal_kinect, 175), (VICON, read_keraal_vicon, 119)]
)
def test_truncated_and_wrong_width_rows(tmp_path: Path, project_data: Path, name: str, reader, count: int) -> None:
    lines = _lines(project_data / "keraal", name)
    lines[3] = lines[3].rsplit(" ", 2)[0]
    p = tmp_path / name
    p.write_text("\n".join(lines))
    with pytest.raises(FormatError, match=rf"{name} line 4: expected {count} numbers .* found {count - 1}"):
        reader(p)
    other = VICON if name == KINECT else KINECT  # a file of the other system has the wrong width
    p2 = tmp_path / other
    p2.write_text("\n".join(_lines(project_data / "keraal", name)))
    with pytest.raises(FormatError, match=rf"line 1: expected {294 - count} numbers .* found {count}"):
        (read_keraal_vicon if name == KINECT else read_keraal_kinect)(p2)


def test_text_in_kinect_number_field(tmp_path: Path, project_data: Path) -> None:
    lines = _lines(project_data / "keraal", KINECT)
    cells = lines[1].split()
    cells[8] = "x"
    lines[1] = " ".join(cells)
    p = tmp_path / KINECT
    p.write_text("\n".join(lines))
    with pytest.raises(
        FormatError, match=rf"{KINECT} line 2 column 9 \(SpineMid_y\): expected a number, found 'x'"
    ):
        read_keraal_kinect(p)


@pytest.mark.parametrize("reader", [read_keraal_kinect, read_keraal_vicon, read_keraal_blazepose])
def test_empty_files(tmp_path: Path, reader) -> None:
    p = tmp_path / "empty.txt"
    p.write_text("\n")
    with pytest.raises(FormatError, match=r"empty\.txt line 1: expected .* found an empty file"):
        reader(p)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('{"positions": {"1.0": {"Nose": [1, 2, 3]}', r"line 1 column \d+: expected valid JSON"),
        ('{\n"frames": {}\n}', r'top level: expected a JSON object \{"positions"'),
        ('{"positions": {}}', r'"positions": expected at least one frame, found none'),
        ('{"positions": {"one": {}}}', r"frame 'one': expected a frame number"),
        ('{"positions": {"1.0": {"Nose": [1, 2]}}}', r"frame '1.0' keypoint Nose: expected \[x, y, z\] numbers"),
        (
            '{"positions": {"1.0": {"Nose": [1, "a", 2]}}}',
            r"frame '1.0' keypoint Nose: expected \[x, y, z\] numbers",
        ),
        (
            '{"positions": {"1.0": {"Tail": [1, 2, 3]}}}',
            r"frame '1.0': expected a BlazePose keypoint name, found 'Tail'",
        ),
        ('{"positions": {"1.0": {}, "1": {}}}', r"frame '1': expected distinct frame numbers, found a duplicate"),
    ],
)
def test_broken_blazepose(tmp_path: Path, text: str, message: str) -> None:
    p = tmp_path / "G3-BP-x.json"
    p.write_text(text)
    with pytest.raises(FormatError, match=r"G3-BP-x\.json " + message):
        read_keraal_blazepose(p)


@pytest.mark.parametrize(
    ("doc", "where", "expected", "found"),
    [
        ("", "line 1", 'a JSON object {"positions": {...}}', "an empty file"),
        ("[1, 2]", "top level", 'a JSON object {"positions": {<frame>: {...}}}', "list"),
        ('{"b": 1, "a": 2, "c": 3, "d": 4, "e": 5, "f": 6}', "top level",
         'a JSON object {"positions": {<frame>: {...}}}', "keys ['a', 'b', 'c', 'd', 'e']"),
        ('{"positions": {"1.0": [1, 2, 3]}}', "frame '1.0'", "an object of keypoints", "list"),
        ('{"positions": {"nan": {}}}', "frame 'nan'", 'a frame number as key (like "1.0")', "'nan'"),
        ('{"positions": {"2.0": {}, "1.0": {}, "2": {}}}', "frame '2'", "distinct frame numbers", "a duplicate"),
        ('{"positions": {"1.0": {"Nose": [1, true, 2]}}}', "frame '1.0' keypoint Nose", "[x, y, z] numbers",
         "'[1, True, 2]'"),
        ('{"positions": {"1.0": {"Nose": [1, 2, 3]}', "line 1 column 42", "valid JSON",
         "Expecting ',' delimiter"),
    ],
)  # fmt: skip
def test_every_blazepose_error_in_full(tmp_path: Path, doc: str, where: str, expected: str, found: str) -> None:
    p = tmp_path / "G3-BP-x.json"
    p.write_text(doc)
    with pytest.raises(FormatError) as e:
        read_keraal_blazepose(p)
    assert (e.value.path, e.value.where, e.value.expected, e.value.found) == (str(p), where, expected, found)


def test_a_null_keypoint_does_not_hide_the_next_ones(tmp_path: Path) -> None:
    p = tmp_path / "G3-BP-x.json"
    p.write_text('{"positions": {"1.0": {"Nose": null, "Left_shoulder": [0.25, 0.5, 0.125]}}}')
    seq = read_keraal_blazepose(p)
    np.testing.assert_array_equal(seq.joint("ShoulderLeft"), [[0.75, 0.5, 0.125]])
    assert seq.joint_confidence("ShoulderLeft").tolist() == [1.0]
    assert seq.joint_confidence("Head").tolist() == [0.0]


def test_a_vicon_target_at_the_origin_is_untracked_whatever_its_orientation(tmp_path: Path) -> None:
    row = np.zeros((17, 7))
    row[:, 0:3] = [100.0, 200.0, 300.0]
    row[:, 6] = 1.0
    row[14, 0:3] = 0.0  # Head: no position, an orientation all the same
    p = tmp_path / "G3-Vicon-x.txt"
    p.write_text(" ".join(repr(float(v)) for v in row.ravel()) + "\n")
    seq = read_keraal_vicon(p)
    assert seq.joint_confidence("Head").tolist() == [0.0] and seq.joint_confidence("SpineBase").tolist() == [1.0]
    assert seq.confidence.dtype == np.float64 and seq.source == str(p)


@pytest.mark.parametrize("reader", [read_keraal_kinect, read_keraal_vicon, read_keraal_blazepose])
def test_a_bad_frame_rate_names_the_file(tmp_path: Path, project_data: Path, reader) -> None:
    name = {read_keraal_kinect: KINECT, read_keraal_vicon: VICON, read_keraal_blazepose: BP}[reader]
    path = project_data / "keraal" / name
    for rate in (0.0, -30.0, float("nan")):
        with pytest.raises(ValueError, match=rf"^{path}: frame_rate must be a positive number of frames per"):
            reader(path, frame_rate=rate)

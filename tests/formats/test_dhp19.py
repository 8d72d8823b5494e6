"""DHP19 Vicon .mat reader: joint fields, millimetres to metres, z-up to Kinect axes, broken files."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from telearm.formats import FormatError, read_dhp19
from telearm.formats.dhp19 import DHP19, DHP19_NAMES


@pytest.fixture(scope="module", params=[1, 2, 3, 4])
def real(request: pytest.FixtureRequest, shared_data: Path) -> Path:
    return shared_data / "mocap" / "dhp19" / f"S1_1_{request.param}.mat"


def _dist(seq, a: str, b: str) -> np.ndarray:
    return np.linalg.norm(seq.joint(a) - seq.joint(b), axis=1)


def test_fields_are_the_13_joints(real: Path) -> None:
    fields = scipy.io.loadmat(str(real))["XYZPOS"].dtype.names
    assert tuple(fields) == DHP19_NAMES


def test_metres_rate_and_axes(real: Path) -> None:
    seq = read_dhp19(real)
    raw = scipy.io.loadmat(str(real))["XYZPOS"]
    assert seq.joint_set is DHP19 and seq.positions.shape[1:] == (13, 3)
    head = raw["head"][0, 0].astype(np.float64)
    np.testing.assert_allclose(seq.joint("Head"), np.stack([-head[:, 0], head[:, 2], head[:, 1]], 1) / 1000)
    np.testing.assert_allclose(np.diff(seq.timestamps), 0.01)
    assert np.all(seq.confidence == 1.0)
    assert 0.25 < np.median(_dist(seq, "ShoulderLeft", "ShoulderRight")) < 0.5
    for side in ("Left", "Right"):
        assert 0.2 < np.median(_dist(seq, f"Shoulder{side}", f"Elbow{side}")) < 0.4
    assert np.all(seq.joint("ShoulderLeft")[:, 0] < seq.joint("ShoulderRight")[:, 0])
    chain = ["Head", "ShoulderLeft", "HipLeft", "KneeLeft", "FootLeft"]  # y up
    for upper, lower in itertools.pairwise(chain):
        assert np.all(seq.joint(upper)[:, 1] > seq.joint(lower)[:, 1]), (upper, lower)
    # Facing -z: the head is ahead of the shoulder markers, the toes ahead of the knees.
    mid_shoulder = 0.5 * (seq.joint("ShoulderLeft") + seq.joint("ShoulderRight"))
    assert np.median(seq.joint("Head")[:, 2] - mid_shoulder[:, 2]) < -0.05
    assert np.median(seq.joint("FootLeft")[:, 2] - seq.joint("KneeLeft")[:, 2]) < -0.02


def test_upper_arm_is_rigid_in_the_first_file(shared_data: Path) -> None:
    seq = read_dhp19(shared_data / "mocap" / "dhp19" / "S1_1_1.mat")
    assert np.std(_dist(seq, "ShoulderRight", "ElbowRight")) < 0.001  # ~0.25 mm: ground-truth quality
    # S1_1_1 raises the left arm, S1_1_2 the right one.
    assert np.ptp(seq.joint("HandLeft")[:, 1]) > 0.5 > np.ptp(seq.joint("HandRight")[:, 1]) * 10
    other = read_dhp19(shared_data / "mocap" / "dhp19" / "S1_1_2.mat")
    assert np.ptp(other.joint("HandRight")[:, 1]) > 0.5 > np.ptp(other.joint("HandLeft")[:, 1]) * 10


def _mat(tmp_path: Path, fields: dict[str, np.ndarray], var: str = "XYZPOS") -> Path:
    p = tmp_path / "S9_9_9.mat"
    scipy.io.savemat(str(p), {var: fields})
    return p


def _good() -> dict[str, np.ndarray]:
    return {n: np.full((4, 3), 100.0 + i) for i, n in enumerate(DHP19_NAMES)}


def test_synthetic_file_and_nan_marker(tmp_path: Path) -> None:
    fields = _good()
    fields["handR"][2] = np.nan
    seq = read_dhp19(_mat(tmp_path, fields), frame_rate=50.0)
    assert len(seq) == 4 and seq.timestamps[1] == 0.02
    assert seq.joint_confidence("HandRight").tolist() == [1.0, 1.0, 0.0, 1.0]


def test_broken_files(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match=r"S9_9_9\.mat variable XYZPOS: expected a struct XYZPOS .* found POS"):
        read_dhp19(_mat(tmp_path, _good(), var="POS"))
    fields = _good()
    del fields["kneeL"]
    with pytest.raises(
        FormatError, match=r"variable XYZPOS: expected a field for each of the 13 joints, found no field kneeL"
    ):
        read_dhp19(_mat(tmp_path, fields))
    fields = _good() | {"tail": np.zeros((4, 3))}
    with pytest.raises(FormatError, match=r"S9_9_9\.mat XYZPOS\.tail: expected one of the joints"):
        read_dhp19(_mat(tmp_path, fields))
    fields = _good() | {"footL": np.zeros((3, 3))}
    with pytest.raises(FormatError, match=r"XYZPOS\.footL: expected 4 frames like XYZPOS\.head, found 3"):
        read_dhp19(_mat(tmp_path, fields))
    fields = _good() | {"elbowR": np.zeros((4, 2))}
    with pytest.raises(FormatError, match=r"XYZPOS\.elbowR: expected a \(frames, 3\) numeric array"):
        read_dhp19(_mat(tmp_path, fields))
    text = tmp_path / "notmat.mat"
    text.write_text("hello\n")
    with pytest.raises(FormatError, match=r"notmat\.mat header: expected a MATLAB \.mat file"):
        read_dhp19(text)


def _full(**fields: np.ndarray) -> dict[str, np.ndarray]:
    return _good() | fields


@pytest.mark.parametrize(
    ("content", "where", "expected", "found"),
    [
        ({"POS": _good(), "XYZ": np.zeros(2)}, "variable XYZPOS", "a struct XYZPOS with 13 joint fields",
         "POS, XYZ"),
        ({"XYZPOS": np.zeros((2, 3))}, "variable XYZPOS", "a 1x1 struct of joint fields", "float64 (2, 3)"),
        ({"XYZPOS": _full(tail=np.zeros((4, 3)))}, "XYZPOS.tail", "one of the joints " + ", ".join(DHP19_NAMES),
         "tail"),
        ({"XYZPOS": {k: v for k, v in _good().items() if k != "kneeL"}}, "variable XYZPOS",
         "a field for each of the 13 joints", "no field kneeL"),
        ({"XYZPOS": _full(elbowR=np.zeros((4, 2)))}, "XYZPOS.elbowR", "a (frames, 3) numeric array",
         "float64 (4, 2)"),
        ({"XYZPOS": _full(elbowR=np.array(["abc", "def", "ghi"]))}, "XYZPOS.elbowR", "a (frames, 3) numeric array",
         "<U3 (3,)"),
        ({"XYZPOS": _full(elbowR=np.full((4, 3), "x", dtype=object))}, "XYZPOS.elbowR",
         "a (frames, 3) numeric array", "object (4, 3)"),  # a cell array of the right shape
        ({"XYZPOS": _full(footL=np.zeros((5, 3)))}, "XYZPOS.footL", "4 frames like XYZPOS.head", "5"),
        ({}, "variable XYZPOS", "a struct XYZPOS with 13 joint fields", "no variables"),
        ({"XYZPOS": {n: np.zeros((0, 3)) for n in DHP19_NAMES}}, "XYZPOS.head", "at least one frame", "none"),
    ],
)  # fmt: skip
def test_every_error_names_file_place_expectation_and_finding(
    tmp_path: Path, content: dict, where: str, expected: str, found: str
) -> None:
    p = tmp_path / "S9_9_9.mat"
    scipy.io.savemat(str(p), content)
    with pytest.raises(FormatError) as e:
        read_dhp19(p)
    assert (e.value.path, e.value.where, e.value.expected, e.value.found) == (str(p), where, expected, found)


def test_a_struct_array_is_not_one_recording(tmp_path: Path) -> None:
    p = tmp_path / "S9_9_9.mat"
    scipy.io.savemat(str(p), {"XYZPOS": np.array([(1.0, 2.0), (3.0, 4.0)], dtype=[("head", "O"), ("handR", "O")])})
    with pytest.raises(FormatError) as e:
        read_dhp19(p)
    assert (e.value.where, e.value.expected) == ("variable XYZPOS", "a 1x1 struct of joint fields")
    assert e.value.found.endswith("(1, 2)")


def test_an_unreadable_file_says_what_scipy_said(tmp_path: Path) -> None:
    p = tmp_path / "bad.mat"
    p.write_bytes(b"\x00" * 200)
    with pytest.raises(FormatError) as e:
        read_dhp19(p)
    assert (e.value.where, e.value.expected) == ("header", "a MATLAB .mat file")
    name, _, message = e.value.found.partition(": ")
    assert name.endswith(("Error", "Warning")) and message
    with pytest.raises(FileNotFoundError):
        read_dhp19(tmp_path / "missing.mat")


def test_integer_millimetres_read_as_well(tmp_path: Path) -> None:
    fields = {n: np.full((2, 3), 100 + i, dtype=np.int32) for i, n in enumerate(DHP19_NAMES)}
    seq = read_dhp19(_mat(tmp_path, fields))
    np.testing.assert_allclose(seq.joint("Head")[0], [-0.1, 0.1, 0.1])
    assert seq.positions.dtype == np.float64 and seq.confidence.dtype == np.float64

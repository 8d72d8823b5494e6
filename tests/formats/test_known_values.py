"""Every reader on a tiny file of known values, written here: units, axes, joint mapping and timestamps.

The real recordings in ../shared/data are not in a user's clone, so these are what checks the conversions
there. Each file holds a few frames whose values are distinct per joint, axis and frame, and every expected
number is derived by hand from the format's documented convention (docs/formats.md), not from the reader.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from scipy.spatial.transform import Rotation

from telearm.formats import (
    FORMATS,
    detect_format,
    read_csv,
    read_dhp19,
    read_keraal_blazepose,
    read_keraal_kinect,
    read_keraal_kinect_orientations,
    read_keraal_vicon,
    read_keraal_vicon_orientations,
    read_krajjat,
    read_msr_action3d,
    read_msrc12,
    read_skeletons,
)
from telearm.formats.dhp19 import DHP19_NAMES
from telearm.skeleton import (
    BLAZEPOSE_NAMES,
    CANONICAL_JOINTS,
    KERAAL_VICON_NAMES,
    KINECT_V1_NAMES,
    MSR_ACTION3D_NAMES,
    to_canonical,
)


def _values(frames: int, joints: int, scale: float) -> np.ndarray:
    """(frames, joints, 3): x = 1 + joint/100, y = 2 + frame/10, z = 3 + joint/1000 + frame/10000, times scale.

    Every cell differs from every other, so a swapped axis, joint or frame changes some value.
    """
    f, j = np.meshgrid(np.arange(frames), np.arange(joints), indexing="ij")
    return np.stack([1 + j / 100, 2 + f / 10 + j / 50, 3 + j / 1000 + f / 10000], axis=-1) * scale


def _text(rows: np.ndarray) -> str:
    return "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"


# -- the tiny files, one writer per format ---------------------------------------------------------------


def _msr_file(tmp_path: Path, pos: np.ndarray, conf: np.ndarray) -> Path:
    path = tmp_path / "a01_s01_e01_skeleton3D.txt"  # 20 lines "x y z confidence" per frame
    path.write_text(_text(np.concatenate([pos, conf], axis=-1).reshape(-1, 4)))
    return path


def _msrc12_file(tmp_path: Path, ticks: np.ndarray, pos: np.ndarray, w: np.ndarray) -> Path:
    path = tmp_path / "P1_1_1_p19.csv"  # a row a frame: ticks, then 20 x "x y z w"
    path.write_text(_text(np.concatenate([ticks[:, None], np.concatenate([pos, w], -1).reshape(len(pos), -1)], 1)))
    return path


def _keraal_file(tmp_path: Path, system: str, pos: np.ndarray, quat: np.ndarray) -> Path:
    path = tmp_path / f"G3-{system}-X.txt"  # a row a frame: joints x "x y z qx qy qz qw"
    path.write_text(_text(np.concatenate([pos, quat], axis=-1).reshape(len(pos), -1)))
    return path


def _krajjat_file(tmp_path: Path) -> Path:
    path = tmp_path / "krajjat_sequence_x.tsv"
    path.write_text(
        "FrameID\t1\nDate recording\t2024-01-01\n"
        "Timestamp\tShoulderRight_X\tShoulderRight_Y\tShoulderRight_Z\tHandLeft_X\tHandLeft_Y\tHandLeft_Z\n"
        "12.5\t0.25\t0.4\t2.1\t-0.3\t0.1\t1.9\n"
        "12.56\t0.26\t0.41\t2.2\t-0.31\t0.11\t1.8\n"
    )
    return path


def _csv_file(tmp_path: Path) -> Path:
    path = tmp_path / "take.csv"
    path.write_text("t,WristRight_x,WristRight_y,WristRight_z,Head_x,Head_y,Head_z,Head_c\n"
                    "0.5,0.1,0.2,1.5,0.01,0.7,1.6,0.5\n0.52,0.11,0.21,1.4,0.02,0.71,1.61,\n")  # fmt: skip
    return path


def _blazepose_file(tmp_path: Path) -> Path:
    frames = {
        "10.0": {"Left_shoulder": [0.6, 0.3, -0.1], "Right_wrist": [0.35, 0.55, -0.25]},
        "2.0": {"Left_shoulder": [0.62, 0.31, -0.12], "Right_wrist": [0.36, 0.5, -0.2]},
    }
    path = tmp_path / "G3-BP-X.json"
    path.write_text(json.dumps({"positions": frames}))
    return path


def _dhp19_file(tmp_path: Path, mm: np.ndarray) -> Path:
    path = tmp_path / "S1_1_1.mat"
    scipy.io.savemat(str(path), {"XYZPOS": {n: mm[:, i] for i, n in enumerate(DHP19_NAMES)}})
    return path


#: A small file of each registered format, as the tests below write it, and the reader it is for.
EXAMPLES = {
    "msr-action3d": (lambda d: _msr_file(d, _values(2, 20, 1.0), np.ones((2, 20, 1))), read_msr_action3d),
    "msrc12": (
        lambda d: _msrc12_file(d, np.array([0.0, 33_000.0]), _values(2, 20, 1.0), np.ones((2, 20, 1))),
        read_msrc12,
    ),
    "keraal-kinect": (
        lambda d: _keraal_file(d, "Kinect", _values(2, 25, 1.0), np.zeros((2, 25, 4))),
        read_keraal_kinect,
    ),
    "keraal-vicon": (
        lambda d: _keraal_file(d, "Vicon", _values(2, 17, 1000.0), np.zeros((2, 17, 4))),
        read_keraal_vicon,
    ),
    "keraal-blazepose": (_blazepose_file, read_keraal_blazepose),
    "krajjat": (_krajjat_file, read_krajjat),
    "csv": (_csv_file, read_csv),
    "dhp19": (lambda d: _dhp19_file(d, _values(2, 13, 1000.0)), read_dhp19),
}


def test_every_registered_format_detects_and_reads_its_files(tmp_path: Path) -> None:
    assert set(EXAMPLES) == set(FORMATS)  # a new format comes with its known-value test
    for name, (write, reader) in EXAMPLES.items():
        (folder := tmp_path / name).mkdir()
        path = write(folder)
        assert detect_format(path) == name
        own = reader(path)
        for spelling in (None, name, name.upper().replace("-", "_")):  # "_" may stand for "-", any case
            got = read_skeletons(path, format=spelling)
            assert got.joint_set == own.joint_set and got.source == str(path)
            np.testing.assert_array_equal(got.positions, own.positions)
            np.testing.assert_array_equal(got.timestamps, own.timestamps)
    with pytest.raises(ValueError, match="unknown format 'bvh': expected one of csv, msr-action3d"):
        read_skeletons(_csv_file(tmp_path), format="bvh")


# -- Kinect v1: MSR Action3D and MSRC-12 (metres, Kinect camera space as written) ------------------------


def test_msr_action3d_is_metres_in_file_order_at_15_per_second(tmp_path: Path) -> None:
    pos = _values(3, 20, 1.0)
    conf = np.zeros((3, 20, 1))
    conf[:, :2] = 1.0  # the file marks only the shoulders as tracked
    pos[2, 13] = 0.0  # Knee1 untracked in the last frame: all zeros
    seq = read_skeletons(path := _msr_file(tmp_path, pos, conf))
    np.testing.assert_array_equal(seq.positions, pos)
    np.testing.assert_array_equal(seq.timestamps, [0.0, 1 / 15, 2 / 15])
    # The joint map (MSR's own order, chain 1 = left): each canonical joint is the file's row for it.
    for own, canonical in [("Shoulder1", "ShoulderLeft"), ("Elbow2", "ElbowRight"), ("Hand2", "HandRight"),
                           ("Wrist1", "WristLeft"), ("HipCenter", "SpineBase"), ("Head", "Head"),
                           ("ShoulderCenter", "SpineShoulder"), ("Foot2", "FootRight")]:  # fmt: skip
        np.testing.assert_array_equal(seq.joint(canonical), pos[:, MSR_ACTION3D_NAMES.index(own)])
    tracked = np.ones((3, 20))
    tracked[2, 13] = 0.0
    np.testing.assert_array_equal(seq.confidence, tracked)  # "tracked": a real position is confidence 1
    as_file = read_msr_action3d(path, confidence="file")
    np.testing.assert_array_equal(as_file.confidence, conf[:, :, 0])


def test_msrc12_ticks_are_microseconds_and_positions_metres(tmp_path: Path) -> None:
    pos = _values(3, 20, 1.0)
    w = np.ones((3, 20, 1))
    ticks = np.array([5_000_000.0, 5_033_000.0, 5_100_000.0])
    seq = read_skeletons(path := _msrc12_file(tmp_path, ticks, pos, w))
    assert seq.joint_set.names == KINECT_V1_NAMES
    np.testing.assert_allclose(seq.timestamps, [0.0, 0.033, 0.1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(seq.positions, pos)
    for own, canonical in [("HipCenter", "SpineBase"), ("Spine", "SpineMid"), ("ShoulderCenter", "SpineShoulder"),
                           ("ShoulderLeft", "ShoulderLeft"), ("WristRight", "WristRight")]:  # fmt: skip
        np.testing.assert_array_equal(seq.joint(canonical), pos[:, KINECT_V1_NAMES.index(own)])
    assert np.all(seq.confidence == 1.0)
    path.write_text(path.read_text().replace(" ", ","))  # the comma-separated variant reads the same
    np.testing.assert_array_equal(read_msrc12(path).positions, pos)


# -- Kinect v2: KERAAL's Kinect and Krajjat (metres, camera space, SDK names) ----------------------------


def test_keraal_kinect_is_metres_in_sdk_order_with_orientations(tmp_path: Path) -> None:
    pos = _values(2, 25, 1.0)
    quat = np.zeros((2, 25, 4))
    quat[:, :, 3] = 1.0
    quat[:, 9] = [0.0, np.sin(0.3), 0.0, np.cos(0.3)]  # the right elbow turned about y
    quat[:, 3] = 0.0  # the head is a leaf joint: no orientation
    seq = read_skeletons(path := _keraal_file(tmp_path, "Kinect", pos, quat))
    np.testing.assert_array_equal(seq.positions, pos)
    np.testing.assert_array_equal(seq.joint("ElbowRight"), pos[:, CANONICAL_JOINTS.index("ElbowRight")])
    np.testing.assert_array_equal(seq.timestamps, [0.0, 1 / 30])
    np.testing.assert_array_equal(read_keraal_kinect_orientations(path), quat)
    np.testing.assert_array_equal(read_keraal_kinect(path, frame_rate=10.0).timestamps, [0.0, 0.1])


def test_krajjat_keeps_its_seconds_metres_and_joint_names(tmp_path: Path) -> None:
    seq = read_skeletons(_krajjat_file(tmp_path))
    np.testing.assert_array_equal(seq.timestamps, [12.5, 12.56])
    np.testing.assert_array_equal(seq.joint("ShoulderRight"), [[0.25, 0.4, 2.1], [0.26, 0.41, 2.2]])
    np.testing.assert_array_equal(seq.joint("HandLeft"), [[-0.3, 0.1, 1.9], [-0.31, 0.11, 1.8]])


def test_generic_csv_is_metres_and_seconds_as_written(tmp_path: Path) -> None:
    seq = read_csv(_csv_file(tmp_path))
    np.testing.assert_array_equal(seq.timestamps, [0.5, 0.52])
    np.testing.assert_array_equal(seq.joint("WristRight"), [[0.1, 0.2, 1.5], [0.11, 0.21, 1.4]])
    np.testing.assert_array_equal(seq.joint("Head"), [[0.01, 0.7, 1.6], [0.02, 0.71, 1.61]])
    np.testing.assert_array_equal(seq.joint_confidence("Head"), [0.5, 1.0])
    np.testing.assert_array_equal(seq.joint_confidence("WristRight"), [1.0, 1.0])


# -- Motion capture: KERAAL's Vicon and DHP19 (millimetres, z up) -----------------------------------------


def test_keraal_vicon_millimetres_z_up_become_kinect_metres(tmp_path: Path) -> None:
    """Vicon (z up, facing +x, left at +y) -> Kinect (y up, facing -z, left at -x): (-y, z, -x) / 1000."""
    pos = _values(2, 17, 1000.0)  # millimetres
    quat = np.zeros((2, 17, 4))
    turn = Rotation.from_euler("z", 30, degrees=True)  # a target turned 30 degrees about the vertical
    quat[:, :, :] = turn.as_quat()
    quat[:, KERAAL_VICON_NAMES.index("Head")] = 0.0  # no orientation
    seq = read_skeletons(path := _keraal_file(tmp_path, "Vicon", pos, quat))
    x, y, z = pos[..., 0], pos[..., 1], pos[..., 2]
    np.testing.assert_allclose(seq.positions, np.stack([-y, z, -x], axis=-1) / 1000, rtol=1e-12)
    # RightShoulder is target 7: (1070, 2140, 3007) mm in the first frame, so (-2.14, 3.007, -1.07) m.
    np.testing.assert_allclose(seq.joint("ShoulderRight")[0], [-2.14, 3.007, -1.07], rtol=1e-12)
    np.testing.assert_array_equal(seq.timestamps, [0.0, 1 / 60])
    # A turn about the Vicon vertical (z) is a turn about the Kinect vertical (y), the same way round
    # once the axes are re-expressed: R_kinect = M R_vicon, with M the axis change.
    q = read_keraal_vicon_orientations(path)
    m = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    got = Rotation.from_quat(q[0, KERAAL_VICON_NAMES.index("Chest")]).as_matrix()
    np.testing.assert_allclose(got, m @ turn.as_matrix(), atol=1e-12)
    np.testing.assert_array_equal(q[:, KERAAL_VICON_NAMES.index("Head")], 0.0)


def test_dhp19_millimetres_z_up_become_kinect_metres(tmp_path: Path) -> None:
    """DHP19 (z up, facing -y, left at +x) -> Kinect (y up, facing -z, left at -x): (-x, z, y) / 1000."""
    mm = _values(3, 13, 1000.0)
    seq = read_dhp19(_dhp19_file(tmp_path, mm))  # 100 frames/s by default
    x, y, z = mm[..., 0], mm[..., 1], mm[..., 2]
    np.testing.assert_allclose(seq.positions, np.stack([-x, z, y], axis=-1) / 1000, rtol=1e-12)
    # handR is joint 7: (1070, 2140, 3007) mm in the first frame, so (-1.07, 3.007, 2.14) m.
    np.testing.assert_allclose(seq.joint("HandRight")[0], [-1.07, 3.007, 2.14], rtol=1e-12)
    np.testing.assert_allclose(seq.timestamps, [0.0, 0.01, 0.02], rtol=0, atol=1e-15)


def test_dhp19_person_standing_faces_minus_z_with_left_at_smaller_x(tmp_path: Path) -> None:
    """A person in DHP19's own axes, from its files' layout: head up (z), left side at +x, facing -y."""
    body = {
        "head": (0, -80, 1700), "shoulderL": (180, 0, 1450), "shoulderR": (-180, 0, 1450),
        "hipL": (100, 0, 950), "hipR": (-100, 0, 950), "footL": (100, -120, 50), "footR": (-100, -120, 50),
    }  # fmt: skip
    mm = np.zeros((1, 13, 3))
    for name, xyz in body.items():
        mm[0, DHP19_NAMES.index(name)] = xyz
    mm[0, [i for i, n in enumerate(DHP19_NAMES) if n not in body]] = (0, 0, 1000)
    seq = read_dhp19(_dhp19_file(tmp_path, mm))
    assert seq.joint("ShoulderLeft")[0, 0] < seq.joint("ShoulderRight")[0, 0]  # left at smaller x
    assert seq.joint("Head")[0, 1] > seq.joint("ShoulderLeft")[0, 1] > seq.joint("FootLeft")[0, 1]  # y up
    assert seq.joint("Head")[0, 2] < seq.joint("ShoulderLeft")[0, 2]  # the face is ahead: towards -z
    np.testing.assert_allclose(seq.joint("Head")[0], [0.0, 1.7, -0.08])


# -- BlazePose: normalised image units, x and y flipped ---------------------------------------------------


def test_keraal_blazepose_flips_x_and_y_and_keeps_its_units(tmp_path: Path) -> None:
    seq = read_skeletons(path := _blazepose_file(tmp_path))
    np.testing.assert_allclose(seq.timestamps, [0.0, 8 / 30])  # sorted numerically, (frame - first) / 30
    np.testing.assert_allclose(seq.joint("ShoulderLeft"), [[0.38, 0.69, -0.12], [0.4, 0.7, -0.1]])
    np.testing.assert_allclose(seq.joint("WristRight"), [[0.64, 0.5, -0.2], [0.65, 0.45, -0.25]])
    nose = BLAZEPOSE_NAMES.index("Nose")
    assert np.all(seq.confidence[:, nose] == 0.0) and np.all(np.isnan(seq.positions[:, nose]))
    np.testing.assert_allclose(read_keraal_blazepose(path, frame_rate=8.0).timestamps, [0.0, 1.0])


# -- Canonical order: what every stage downstream sees ---------------------------------------------------


def test_to_canonical_puts_each_reader_joint_where_its_name_says(tmp_path: Path) -> None:
    mm = _values(1, 13, 1000.0)
    seq = to_canonical(read_dhp19(_dhp19_file(tmp_path, mm)))
    x, y, z = mm[0, DHP19_NAMES.index("elbowL")]
    elbow = seq.positions[0, CANONICAL_JOINTS.index("ElbowLeft")]
    np.testing.assert_allclose(elbow, [-x / 1000, z / 1000, y / 1000])
    assert seq.confidence[0, CANONICAL_JOINTS.index("SpineMid")] == 0.0  # DHP19 has no spine marker

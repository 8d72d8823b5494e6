"""The torso frame: the paper's axes, invariant to turning the whole body, and not turned by the arms."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pose_skeletons import person, rot
from scipy.spatial.transform import Rotation

from telearm.formats import read_skeletons
from telearm.pose import body_frame, shoulder_frame
from telearm.skeleton import BLAZEPOSE, CANONICAL, CANONICAL_JOINTS, to_canonical


def test_axes_of_a_person_facing_the_sensor() -> None:
    pos, conf = person()
    f = body_frame(pos, conf, CANONICAL)
    np.testing.assert_allclose(f.rotation, np.eye(3), atol=1e-12)  # x right, y up, z away from the sensor
    assert f.confidence == 1.0 and bool(f.from_hips)


@pytest.mark.parametrize("axis,deg", [("y", 70.0), ("x", -25.0), ("z", 15.0)])
def test_turning_the_whole_body_turns_the_frame_with_it(axis: str, deg: float) -> None:
    r = rot(axis, deg)
    pos, conf = person(rotation=r)
    np.testing.assert_allclose(body_frame(pos, conf, CANONICAL).rotation, r, atol=1e-12)


def test_raising_one_shoulder_does_not_turn_it() -> None:
    pos, conf = person()
    pos[CANONICAL.index("ShoulderRight"), 1] += 0.08  # a shrug, as when the right arm goes up
    assert np.allclose(body_frame(pos, conf, CANONICAL).rotation, np.eye(3))
    tilt = np.degrees(np.arccos(shoulder_frame(pos, conf, CANONICAL).rotation[0, 0]))
    assert tilt > 10.0  # the paper's shoulder line does turn


def test_shoulders_are_the_fallback_without_hips() -> None:
    pos, conf = person(rotation=rot("y", 30.0))
    conf[CANONICAL.index("HipLeft")] = 0.0
    f = body_frame(pos, conf, CANONICAL)
    assert not bool(f.from_hips) and f.confidence == 1.0
    np.testing.assert_allclose(f.rotation, rot("y", 30.0), atol=1e-12)


def test_no_spine_uses_mid_hips_to_mid_shoulders_and_missing_torso_gives_no_frame() -> None:
    pos, conf = person()
    keep = [CANONICAL_JOINTS.index(n) for n in ("ShoulderLeft", "ShoulderRight", "HipLeft", "HipRight")]
    names = dict(zip(("Left_shoulder", "Right_shoulder", "Left_hip", "Right_hip"), keep, strict=True))
    bp = np.full((len(BLAZEPOSE), 3), np.nan)
    bc = np.zeros(len(BLAZEPOSE))
    for n, k in names.items():
        bp[BLAZEPOSE.names.index(n)] = pos[k]
        bc[BLAZEPOSE.names.index(n)] = 1.0
    np.testing.assert_allclose(body_frame(bp, bc, BLAZEPOSE).rotation, np.eye(3), atol=1e-12)
    conf[CANONICAL.index("SpineBase")] = 0.0
    conf[CANONICAL.index("HipRight")] = 0.0
    f = body_frame(pos, conf, CANONICAL)
    assert f.confidence == 0.0 and np.isnan(f.rotation).all()


def _turn_when_raised(seq, frame_fn) -> np.ndarray:
    """Degrees between the frame on arms-raised frames (both wrists above their shoulders) and the mean frame
    of arms-down frames (both wrists below SpineMid)."""
    c = to_canonical(seq)
    j = c.joint
    f = frame_fn(c.positions, c.confidence, c.joint_set)
    ok = f.confidence > 0
    raised = (
        ok & (j("WristLeft")[:, 1] > j("ShoulderLeft")[:, 1]) & (j("WristRight")[:, 1] > j("ShoulderRight")[:, 1])
    )
    low = ok & (j("WristLeft")[:, 1] < j("SpineMid")[:, 1]) & (j("WristRight")[:, 1] < j("SpineMid")[:, 1])
    assert raised.sum() > 50 and low.sum() > 20
    rest = Rotation.from_matrix(f.rotation[low]).mean()
    return np.degrees((rest.inv() * Rotation.from_matrix(f.rotation[raised])).magnitude())


def test_keraal_ctk_raising_both_hands_turns_the_shoulder_line_not_the_frame(project_data: Path) -> None:
    # The subject raises both hands to the face: the shoulders turn with the arms, the hips and spine do not.
    seq = read_skeletons(project_data / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt")
    hips = _turn_when_raised(seq, body_frame)
    shoulders = _turn_when_raised(seq, shoulder_frame)
    assert np.percentile(hips, 95) < 8.0
    assert np.percentile(shoulders, 95) > 2.0 * np.percentile(hips, 95)


@pytest.mark.parametrize("name", ["P1_1_1_p06.csv", "P1_1_1_p19.csv"])
def test_msrc12_lift_outstretched_arms(shared_data: Path, name: str) -> None:
    # Both arms rise together (symmetric), so the shoulder line turns little here either; the hip frame must
    # stay as steady as it. p19 moves the whole body a little between repetitions (both frames follow that).
    seq = read_skeletons(shared_data / "kinect_v1" / "msrc12" / name)
    hips = _turn_when_raised(seq, body_frame)
    shoulders = _turn_when_raised(seq, shoulder_frame)
    assert np.median(hips) <= np.median(shoulders) + 0.5
    assert np.percentile(hips, 95) < 20.0

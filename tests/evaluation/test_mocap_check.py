"""The mocap reader's self-check: a swapped pair of Vicon targets gives a warning that names them."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from telearm.evaluation.groundtruth import vicon_joint_skeleton
from telearm.evaluation.mocap_check import MocapWarning, arm_findings
from telearm.formats import read_keraal_vicon, read_keraal_vicon_orientations
from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, KERAAL_VICON, SkeletonSequence


def _skeleton(path: Path):  # type: ignore[no-untyped-def]
    return vicon_joint_skeleton(read_keraal_vicon(path), read_keraal_vicon_orientations(path))


def test_the_ctk_take_is_clean(project_data: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error", MocapWarning)
        _skeleton(project_data / "keraal" / "G3-Vicon-CTK-P1T1-Unknown-C-0.txt")


def test_swapped_left_arm_and_forearm_targets_are_named(project_data: Path, tmp_path: Path) -> None:
    # What a real export did on another KERAAL take: the left upper-arm and forearm targets swapped columns.
    src = project_data / "keraal" / "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"
    a, b = KERAAL_VICON.names.index("LeftArm"), KERAAL_VICON.names.index("LeftForearm")
    lines = []
    for line in src.read_text().splitlines():
        v = line.split()
        if v:
            v[7 * a : 7 * a + 7], v[7 * b : 7 * b + 7] = v[7 * b : 7 * b + 7], v[7 * a : 7 * a + 7]
            lines.append(" ".join(v))
    swapped = tmp_path / "G3-Vicon-swapped.txt"
    swapped.write_text("\n".join(lines) + "\n")
    with pytest.warns(MocapWarning, match="left shoulder centre.*LeftShoulder and LeftArm"):
        _, residuals = _skeleton(swapped)
    assert residuals["ShoulderLeft"] > 0.03 and residuals["ShoulderRight"] < 0.03


def test_an_upper_arm_shorter_than_half_its_forearm() -> None:
    pos = np.full((3, len(CANONICAL_JOINTS), 3), np.nan)
    conf = np.zeros((3, len(CANONICAL_JOINTS)))
    for name, p in {
        "ShoulderRight": (0.2, 0.0, 0.0), "ElbowRight": (0.2, -0.1, 0.0), "WristRight": (0.2, -0.37, 0.0),
        "ShoulderLeft": (-0.2, 0.0, 0.0), "ElbowLeft": (-0.2, -0.3, 0.0), "WristLeft": (-0.2, -0.56, 0.0),
    }.items():  # fmt: skip
        pos[:, CANONICAL.index(name)] = p
        conf[:, CANONICAL.index(name)] = 1.0
    found = arm_findings(SkeletonSequence(np.arange(3.0), pos, conf, CANONICAL, "x.txt"))
    assert len(found) == 1 and "right upper arm is 10.0 cm" in found[0] and "RightArm and RightForearm" in found[0]

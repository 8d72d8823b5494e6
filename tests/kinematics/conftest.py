"""The paper's robot and the bundled recorded take's arm segments, loaded once for the kinematics tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from telearm.formats import read_skeletons
from telearm.kinematics import RobotModel, load_robot_model
from telearm.skeleton import SkeletonSequence
from telearm.vectorize.paper import body_rotation

ROOT = Path(__file__).resolve().parents[2]
ROBOTS = ROOT / "robots"
TAKE = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"


@pytest.fixture(scope="session")
def telebot() -> RobotModel:
    return load_robot_model(ROBOTS / "telebot.toml")


@pytest.fixture(scope="session")
def take_segments() -> tuple[SkeletonSequence, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """The bundled take and, per side, the operator's upper arm and forearm in the body frame (the hands go
    to the face: out of Telebot's reach)."""
    seq = read_skeletons(TAKE)

    def joint(name: str) -> np.ndarray:
        return seq.positions[:, seq.joint_set.names.index(name)]

    R = body_rotation(joint("ShoulderLeft"), joint("ShoulderRight"), joint("SpineShoulder"), joint("SpineBase"))
    out = {}
    for side, cap in (("right", "Right"), ("left", "Left")):
        e = joint(f"Elbow{cap}")
        out[side] = (np.einsum("tji,tj->ti", R, e - joint(f"Shoulder{cap}")),
                     np.einsum("tji,tj->ti", R, joint(f"Wrist{cap}") - e))  # fmt: skip
    return seq, out

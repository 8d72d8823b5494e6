"""The paper's robot, loaded once for the kinematics tests."""

from __future__ import annotations

from pathlib import Path

import pytest

from telearm.kinematics import RobotModel, load_robot_model

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@pytest.fixture(scope="session")
def telebot() -> RobotModel:
    return load_robot_model(ROBOTS / "telebot.toml")

"""The servo map with an input range that does not start at 0, and a Dynamixel robot's model in the pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.filters import make_filter
from telearm.pipeline import Pipeline
from telearm.servo import ServoMap, parse_robot
from telearm.vectorize import PaperVectorizer


def test_an_input_range_away_from_zero_maps_linearly() -> None:
    robot = parse_robot({"servo": [{"id": 1, "angle": "a", "input_range": [20, 40], "servo_range": [0, 180]},
                                   {"id": 2, "angle": "a", "input_range": [20, 40], "servo_range": [30, 150],
                                    "invert": True}]})  # fmt: skip
    m = ServoMap(robot, ("a",))
    deg, _ = m.apply(np.array([[20.0], [25.0], [30.0], [40.0]]))
    np.testing.assert_allclose(deg[:, 0], [0.0, 45.0, 90.0, 180.0])
    np.testing.assert_allclose(deg[:, 1], [150.0, 120.0, 90.0, 30.0])
    assert m.robot is robot


def test_the_pipeline_speaks_the_robot_files_dynamixel_model() -> None:
    pytest.importorskip("dynamixel_sdk", reason="the dynamixel extra is not installed")
    servo = {"id": 41, "angle": "right.alpha", "limits": [0, 360], "rest": 180}
    robot = parse_robot({"robot": {"protocol": "dynamixel1", "model": "MX-28"}, "servo": [servo]})
    pipe = Pipeline(PaperVectorizer(), make_filter("none"), robot)
    assert pipe.protocol.model.name == "MX-28"  # type: ignore[attr-defined]

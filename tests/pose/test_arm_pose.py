"""Segment directions in the body frame: exact on constructed poses, invariant to the body's heading."""

from __future__ import annotations

import numpy as np
from pose_skeletons import person, rot

from telearm.pose import SEGMENTS, arm_pose, direction_columns
from telearm.skeleton import CANONICAL


def _u(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def test_directions_are_the_constructed_ones_whatever_the_heading() -> None:
    dirs = [(1.0, 0.2, -0.3), (0.0, 1.0, -1.0), (-1.0, -1.0, 0.0), (0.1, -1.0, 0.4)]
    for r in (np.eye(3), rot("y", 120.0) @ rot("x", 20.0)):
        pos, conf = person(*dirs, rotation=r)
        p = arm_pose(pos, conf, CANONICAL)
        np.testing.assert_allclose(p.directions, [_u(d) for d in dirs], atol=1e-12)
        np.testing.assert_allclose(p.lengths, [0.28, 0.25, 0.28, 0.25], atol=1e-12)
        assert (p.confidence == 1.0).all()


def test_vectorised_over_time_and_missing_joints_unconfident() -> None:
    frames = [person(upper_r=(np.sin(a), -np.cos(a), 0.0)) for a in np.linspace(0, 3, 5)]
    pos = np.stack([f[0] for f in frames])
    conf = np.stack([f[1] for f in frames])
    conf[2, CANONICAL.index("WristLeft")] = 0.5
    conf[3, CANONICAL.index("ElbowRight")] = 0.0
    p = arm_pose(pos, conf, CANONICAL)
    assert p.directions.shape == (5, 4, 3)
    assert p.confidence[2].tolist() == [1.0, 1.0, 1.0, 0.5]
    assert p.confidence[3].tolist() == [0.0, 0.0, 1.0, 1.0]
    assert np.isnan(p.directions[3, :2]).all()
    np.testing.assert_allclose(p.directions[4, 0], [np.sin(3.0), -np.cos(3.0), 0.0], atol=1e-12)


def test_column_names() -> None:
    cols = direction_columns("operator")
    assert len(cols) == 12 and cols[0] == "operator.right.upper.x" and cols[-1] == "operator.left.fore.z"
    assert SEGMENTS == ("right.upper", "right.fore", "left.upper", "left.fore")

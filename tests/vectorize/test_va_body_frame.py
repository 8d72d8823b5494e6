"""The body frame the VA removes: a leaning, turned body, and the spine preferred over the hips."""

from __future__ import annotations

from uuid import uuid4

import numpy as np

from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, JointSet
from telearm.vectorize.paper import PaperVectorizer

VA = PaperVectorizer()


def _body() -> np.ndarray:
    pos = np.zeros((len(CANONICAL_JOINTS), 3))
    c = np.array([0.0, 0.0, 2.0])
    for name, p in {"SpineBase": [0, 0, 0], "SpineMid": [0, 0.25, 0], "SpineShoulder": [0, 0.5, 0],
                    "Head": [0, 0.7, 0], "ShoulderRight": [0.18, 0.48, 0], "ShoulderLeft": [-0.18, 0.48, 0],
                    "HipRight": [0.1, 0.0, 0], "HipLeft": [-0.1, 0.0, 0],
                    "ElbowRight": [0.28, 0.2, -0.15], "WristRight": [0.3, 0.0, -0.35],
                    "ElbowLeft": [-0.25, 0.2, 0.05], "WristLeft": [-0.4, 0.3, -0.1]}.items():  # fmt: skip
        pos[CANONICAL.index(name)] = c + p
    return pos


def _rot(axis: int, deg: float) -> np.ndarray:
    a = np.radians(deg)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i] = r[j, j] = np.cos(a)
    r[i, j], r[j, i] = -np.sin(a), np.sin(a)
    return r


def test_angles_do_not_change_when_the_whole_body_leans_and_turns() -> None:
    pos = _body()
    conf = np.ones(len(CANONICAL_JOINTS))
    ref, _ = VA.compute(pos, conf, CANONICAL)
    centre = pos[CANONICAL.index("SpineBase")]
    for r in (_rot(2, 25.0), _rot(2, -15.0) @ _rot(1, 30.0), _rot(0, 10.0) @ _rot(2, 20.0) @ _rot(1, -40.0)):
        v, _ = VA.compute((pos - centre) @ r.T + centre, conf, CANONICAL)
        np.testing.assert_allclose(v, ref, atol=1e-9)


def test_the_spine_gives_the_up_axis_when_there_is_one() -> None:
    pos = _body()
    conf = np.ones(len(CANONICAL_JOINTS))
    ref, _ = VA.compute(pos, conf, CANONICAL)
    # Hips swung sideways under a straight spine: a set with the spine must not look at them.
    moved = pos.copy()
    for hip in ("HipLeft", "HipRight"):
        moved[CANONICAL.index(hip)] += [0.15, 0.05, 0.1]
    names = tuple(reversed(CANONICAL_JOINTS))
    fresh = JointSet(f"with-spine-{uuid4()}", names, {n: n for n in names})
    v, _ = VA.compute(moved[[CANONICAL.index(n) for n in names]], conf, fresh)
    np.testing.assert_allclose(v, ref, atol=1e-9)


def test_a_geometric_floor_of_one_is_allowed() -> None:
    assert PaperVectorizer(geometric_confidence=True, geometric_floor=1.0).geometric_floor == 1.0

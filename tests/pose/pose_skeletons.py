"""Constructed skeletons for the pose tests: a person facing the sensor 2 m away, arms set by direction."""

from __future__ import annotations

import numpy as np

from telearm.skeleton import CANONICAL, CANONICAL_JOINTS

UPPER, FORE = 0.28, 0.25


def person(
    upper_r=(0.0, -1.0, 0.0),
    fore_r=(0.0, -1.0, 0.0),
    upper_l=(0.0, -1.0, 0.0),
    fore_l=(0.0, -1.0, 0.0),
    rotation: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Canonical positions (25, 3) and confidences: segments along the given body-frame directions, the whole
    body then turned by ``rotation`` (sensor frame, about the spine base)."""
    pos = np.zeros((len(CANONICAL_JOINTS), 3))

    def put(name: str, p) -> None:
        pos[CANONICAL.index(name)] = p

    def at(name: str) -> np.ndarray:
        return pos[CANONICAL.index(name)]

    put("SpineBase", [0.0, 0.0, 0.0])
    put("SpineMid", [0.0, 0.25, 0.0])
    put("SpineShoulder", [0.0, 0.5, 0.0])
    put("Neck", [0.0, 0.6, 0.0])
    put("Head", [0.0, 0.7, 0.0])
    put("ShoulderRight", [0.18, 0.48, 0.0])
    put("ShoulderLeft", [-0.18, 0.48, 0.0])
    put("HipRight", [0.08, 0.0, 0.0])
    put("HipLeft", [-0.08, 0.0, 0.0])
    for side, up, fo in (("Right", upper_r, fore_r), ("Left", upper_l, fore_l)):
        u = np.asarray(up, float) / np.linalg.norm(up)
        f = np.asarray(fo, float) / np.linalg.norm(fo)
        put(f"Elbow{side}", at(f"Shoulder{side}") + UPPER * u)
        put(f"Wrist{side}", at(f"Elbow{side}") + FORE * f)
        put(f"Hand{side}", at(f"Wrist{side}") + 0.08 * f)
    if rotation is not None:
        pos = pos @ np.asarray(rotation).T
    pos = pos + np.array([0.0, 0.0, 2.0])
    return pos, np.ones(len(CANONICAL_JOINTS))


def rot(axis: str, deg: float) -> np.ndarray:
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    return {
        "x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]

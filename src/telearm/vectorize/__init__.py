"""Skeleton -> angles. ``make_vectorizer("paper")`` gives the paper's Vectorization Algorithm.

``"paper-geo"`` is the same VA (same angles) whose confidences also carry each angle's geometric precision
weight (``PaperVectorizer(geometric_confidence=True)``); any ``PaperVectorizer`` field can also be passed as
a keyword to either name.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

from telearm.vectorize.base import Vectorizer
from telearm.vectorize.paper import PaperVectorizer

if TYPE_CHECKING:
    from telearm.servo import Robot

VECTORIZERS: dict[str, Callable[..., Vectorizer]] = {
    "paper": PaperVectorizer,
    "paper-geo": partial(PaperVectorizer, geometric_confidence=True),
}


#: Retargeters by name (``--retarget``): ``kinematic`` needs the robot (its arm chains), ``paper`` does not.
RETARGETERS: tuple[str, ...] = ("kinematic", "paper")


def make_retargeter(name: str, robot: Robot) -> Vectorizer:
    """The skeleton -> channels stage for ``robot``: ``kinematic`` (its joint angles, from its arm chains) or
    ``paper`` (the paper's VA angles, which its servo map turns into servo degrees)."""
    if name == "kinematic":
        from telearm.kinematics import load_robot_model
        from telearm.vectorize.kinematic import KinematicRetargeter

        return KinematicRetargeter(load_robot_model(robot))
    if name == "paper":
        return PaperVectorizer()
    raise ValueError(f"unknown retargeter {name!r}; known: {', '.join(RETARGETERS)}")


def make_vectorizer(name: str = "paper", **params: Any) -> Vectorizer:
    try:
        factory = VECTORIZERS[name]
    except KeyError:
        raise ValueError(f"unknown vectorizer {name!r}; known: {', '.join(sorted(VECTORIZERS))}") from None
    return factory(**params)


__all__ = ["RETARGETERS", "VECTORIZERS", "PaperVectorizer", "Vectorizer", "make_retargeter", "make_vectorizer"]

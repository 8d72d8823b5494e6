"""Skeleton -> angles. ``make_vectorizer("paper")`` gives the paper's Vectorization Algorithm.

``"paper-geo"`` is the same VA (same angles) whose confidences also carry each angle's geometric precision
weight (``PaperVectorizer(geometric_confidence=True)``); any ``PaperVectorizer`` field can also be passed as
a keyword to either name.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from typing import TYPE_CHECKING, Any

from telearm.filters import Filter, make_filter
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


def make_retargeter(
    name: str, robot: Robot, filter_name: str = "none", params: Mapping[str, Any] | None = None
) -> tuple[Vectorizer, Filter]:
    """The skeleton -> channels stage for ``robot`` and the filter the pipeline runs after it.

    ``kinematic``: the robot's joint angles from its arm chains; the filter ``filter_name`` smooths the
    operator's segment directions inside it (before the solve, where filtering is well defined) and the
    pipeline's filter is ``none``. ``paper``: the paper's VA angles, filtered by ``filter_name`` after it, as
    the paper does."""
    p = dict(params or {})
    if name == "kinematic":
        from telearm.kinematics import load_robot_model
        from telearm.vectorize.kinematic import PAPER_ONLY_FILTERS, KinematicRetargeter, continuous_filter_params

        if filter_name in PAPER_ONLY_FILTERS:
            raise ValueError(
                f"filter {filter_name!r} works on the paper's angles only; use it with the paper retargeter"
            )
        smooth = None
        if filter_name != "none":
            smooth = make_filter(filter_name, **continuous_filter_params(filter_name, p))
        return KinematicRetargeter(load_robot_model(robot), direction_filter=smooth), make_filter("none")
    if name == "paper":
        return PaperVectorizer(), make_filter(filter_name, **p)
    raise ValueError(f"unknown retargeter {name!r}; known: {', '.join(RETARGETERS)}")


def make_vectorizer(name: str = "paper", **params: Any) -> Vectorizer:
    try:
        factory = VECTORIZERS[name]
    except KeyError:
        raise ValueError(f"unknown vectorizer {name!r}; known: {', '.join(sorted(VECTORIZERS))}") from None
    return factory(**params)


__all__ = ["RETARGETERS", "VECTORIZERS", "PaperVectorizer", "Vectorizer", "make_retargeter", "make_vectorizer"]

"""What an evaluation runs between the sensor and the score: an optional joint stage, then an angle filter.

The same two stages as the live pipeline (``telearm.pipeline.Pipeline``): the joint smoother (the Kinect SDK's
way, ``--joint-filter holt[:PRESET]``) on the skeleton the VA would see, the VA again on its output, then the
angle filter. Without a joint stage the raw angles go straight to the filter, so the paper's evaluation is
unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from telearm.angles import AngleSequence
from telearm.filters import make_filter, make_joint_smoother
from telearm.skeleton import SkeletonSequence
from telearm.vectorize.base import Vectorizer


def smoothed(
    skeleton: SkeletonSequence,
    raw: AngleSequence,
    vectorizer: Vectorizer,
    filter_name: str,
    params: Mapping[str, Any] | None = None,
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> AngleSequence:
    """The filtered angles of a recording whose raw VA angles are ``raw`` (the VA of ``skeleton``)."""
    extra = dict(joint_params or {})
    if joint_filter != "none":
        extra = {"joints": vectorizer.inputs} | extra  # smooth what the VA reads, as the live pipeline does
    joints = make_joint_smoother(joint_filter, **extra)
    if joints is not None:
        raw = vectorizer.sequence(joints.run(skeleton))
    return make_filter(filter_name, **dict(params or {})).run(raw)

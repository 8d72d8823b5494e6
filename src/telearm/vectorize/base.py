"""The vectorizer interface: joint positions in, named angles with confidences out.

Written once with numpy broadcasting over leading axes, so the same code serves a live frame ``(J, 3)`` and
a whole recording ``(T, J, 3)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from numpy.typing import NDArray

from telearm.angles import Angles, AngleSequence
from telearm.skeleton import JointSet, Skeleton, SkeletonSequence

FloatArray = NDArray[np.float64]


class Vectorizer(ABC):
    """Turns skeletons into the angles that drive a robot's servos."""

    #: Output channel names, e.g. ("right.alpha", ...).
    channels: tuple[str, ...]
    #: The canonical joints it reads (a joint stage before it need smooth no others).
    inputs: tuple[str, ...] = ()
    #: True for vectorizers that keep state from frame to frame (a tracking gate, an IK solver that starts from
    #: its last solution): the pipeline then calls ``frame`` once per frame in order, ``reset`` when it starts
    #: over, and ``sequence`` for a whole recording from a fresh state.
    stateful: bool = False

    def reset(self) -> None:  # noqa: B027 (a hook: stateless vectorizers have nothing to forget)
        """Forget all state (stateless vectorizers have none)."""

    def events(self) -> dict[str, int]:
        """What the last ``frame`` counted (e.g. ``{"rejected": 1, "unreachable": 0}``); none by default."""
        return {}

    def events_per_frame(self) -> dict[str, NDArray[np.int64]]:
        """The same counts, per frame, of the last ``sequence``; none by default."""
        return {}

    @abstractmethod
    def compute(
        self, positions: FloatArray, confidence: FloatArray, joint_set: JointSet
    ) -> tuple[FloatArray, FloatArray]:
        """Angles ``(..., K)`` in degrees and their confidences ``(..., K)`` for positions ``(..., J, 3)``.

        A channel whose joints are missing gets value NaN and confidence 0; it never raises on bad data.
        """

    def frame(self, skeleton: Skeleton) -> Angles:
        values, conf = self.frame_values(skeleton)
        return Angles(skeleton.timestamp, values, conf, self.channels)

    def frame_values(self, skeleton: Skeleton) -> tuple[FloatArray, FloatArray]:
        """``frame``'s values and confidences as arrays, without the ``Angles`` (the live loop's call: it builds
        the frame's ``Angles`` once, for its result)."""
        return self.compute(skeleton.positions, skeleton.confidence, skeleton.joint_set)

    def sequence(self, seq: SkeletonSequence, *, fresh: bool = True) -> AngleSequence:
        """A whole recording; ``fresh`` matters only to stateful vectorizers (False: continue the last call)."""
        values, conf = self.compute(seq.positions, seq.confidence, seq.joint_set)
        return AngleSequence(seq.timestamps, values, conf, self.channels)

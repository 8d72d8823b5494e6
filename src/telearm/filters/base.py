"""The one interface every angle filter implements.

A filter smooths K channels at once (vectorised across channels) and steps through time (recursive filters
cannot be vectorised over time). It is told each sample's timestamp, so it works at any or a varying frame
rate, and each channel's confidence, so it can trust inferred data less and skip missing data:

* ``confidence == 0`` (value NaN): no measurement. The filter must not take it in; it returns its current
  estimate (or its prediction, if it has a motion model), or NaN if it has never seen that channel.
* ``0 < confidence <= 1``: a measurement, to be trusted in proportion if the filter can.

``run`` applies the streaming filter to a whole recording and is what evaluation and ``telearm angles`` use;
it gives exactly the same values as stepping frame by frame.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from telearm.angles import AngleSequence
from telearm.skeleton import Skeleton, SkeletonSequence

FloatArray = NDArray[np.float64]


class Filter(ABC):
    """Causal, streaming, multi-channel filter. Subclasses keep their state lazily sized on first step."""

    #: Registry name, as typed on the command line (``--filter NAME``).
    name: ClassVar[str]
    #: False for offline smoothers, which need the whole recording: live loops must refuse them.
    causal: ClassVar[bool] = True

    @abstractmethod
    def reset(self) -> None:
        """Forget all state: the next step starts afresh."""

    @abstractmethod
    def step(self, t: float, values: FloatArray, confidence: FloatArray) -> FloatArray:
        """Take one sample of K channels at time ``t`` seconds; return the K filtered values."""

    def run(self, seq: AngleSequence, *, fresh: bool = True) -> AngleSequence:
        """Filter a whole sequence from a fresh state (the filter is reset first); ``fresh=False`` continues
        from the state the last call left, so a recording run in consecutive chunks gives the same values."""
        if fresh:
            self.reset()
        out = np.empty_like(seq.values)
        for i in range(len(seq)):
            out[i] = self.step(float(seq.timestamps[i]), seq.values[i], seq.confidence[i])
        return AngleSequence(seq.timestamps, out, seq.confidence.copy(), seq.channels)


@runtime_checkable
class JointSmoother(Protocol):
    """Smooths joint positions (metres) before vectorization, as the Kinect SDK does; ``step`` returns a new
    skeleton with the same joints and confidences, ``run`` a whole recording from a fresh state (``fresh=False``:
    continuing from the last call's state, for a recording taken in chunks)."""

    def reset(self) -> None: ...

    def step(self, skeleton: Skeleton) -> Skeleton: ...

    def run(self, seq: SkeletonSequence, *, fresh: bool = True) -> SkeletonSequence: ...


class Passthrough(Filter):
    """No filtering: the raw vectorizer output, holding the last value over missing samples."""

    name = "none"

    def __init__(self) -> None:
        self._last: FloatArray | None = None

    def reset(self) -> None:
        self._last = None

    def step(self, t: float, values: FloatArray, confidence: FloatArray) -> FloatArray:
        x = np.asarray(values, dtype=np.float64)
        valid = (confidence > 0) & np.isfinite(x)
        if self._last is None:
            self._last = np.full(x.shape, np.nan)
        self._last = np.where(valid, x, self._last)
        return self._last.copy()

    def run(self, seq: AngleSequence, *, fresh: bool = True) -> AngleSequence:
        """``step`` over every frame at once: each channel's last valid value carried forward (a selection, no
        arithmetic, so the same values as stepping)."""
        if fresh:
            self.reset()
        x = np.asarray(seq.values, dtype=np.float64)
        if len(x) == 0:
            return AngleSequence(seq.timestamps, x.copy(), seq.confidence.copy(), seq.channels)
        valid = (seq.confidence > 0) & np.isfinite(x)
        last = np.maximum.accumulate(np.where(valid, np.arange(len(x))[:, None], -1), axis=0)
        carry = np.full(x.shape[1], np.nan) if self._last is None else self._last
        out = np.where(last >= 0, x[np.maximum(last, 0), np.arange(x.shape[1])], carry)
        self._last = out[-1].copy()
        return AngleSequence(seq.timestamps, out, seq.confidence.copy(), seq.channels)

"""The paper's Linearization Kalman Filter (LKF), as published (Waddell et al., III.B and IV.B, Sections 4-7).

Per channel and per frame, with the paper's names:

Section 4, the bias step around the Kinect's minimum detectable angle::

    if (M > minDetect) M = M + ExpM;
    if (M < minDetect) M = M - ExpM;

Section 5, the weighted blend of expectation and measurement::

    W = Err / (Err + ExpM);
    R = (1 - W) * Exp + W * M;      Exp = R

Section 6, direction and velocity: when Exp changed since the previous frame, the change's direction and a
moving average of its magnitude predict the next expectation::

    DiffAlpha = Exp - prev;  prev = Exp
    DEAlpha = sign(DiffAlpha) * mean(|DiffAlpha| over the last `window` changes)
    Exp = Exp + DEAlpha

Section 7 maps ``Exp`` (after Section 6) onto the servo, so that is this filter's output; ``output="blend"``
returns ``R`` from Section 5 instead. The paper's filter counts iterations, not seconds: timestamps are ignored.
The readings chosen where the paper is silent (the moving average's length, the first frame, ``M == minDetect``,
missing measurements) are in docs/paper.md.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from telearm.filters.base import Filter

FloatArray = NDArray[np.float64]

#: "the minimum detectable threshold of the Kinect (min detect, which is around 25-30 degrees)" (IV.B).
PAPER_MIN_DETECT = 27.5


class PaperLKF(Filter):
    """The paper's LKF on K channels at once.

    Parameters (the paper's names): ``minDetect`` degrees; ``ExpM`` the expected measurement error (degrees,
    also the bias step); ``Err`` the expected error of the expectation; ``window`` the number of past changes
    in the velocity's moving average. The paper gives only minDetect; the defaults of ``ExpM``, ``Err`` and
    ``window`` are the `paper` calibration documented in docs/paper.md.
    """

    name = "paper-lkf"

    def __init__(
        self,
        minDetect: float = PAPER_MIN_DETECT,
        # ExpM, Err, window: calibrated on Fig. 6 Alpha, `paper` noise, train seeds 0-4, maximising the paper
        # accuracy (l1 reading); docs/paper.md "Evaluation readings". Command that calibrates them:
        # telearm eval calibrate lkf
        ExpM: float = 4.0,
        Err: float = 0.25,
        window: int = 80,
        output: str = "predicted",
    ) -> None:
        if ExpM < 0 or Err <= 0:
            raise ValueError("ExpM must be >= 0 and Err > 0")
        if window < 1:
            raise ValueError("window must be at least 1")
        if output not in ("predicted", "blend"):
            raise ValueError("output must be 'predicted' (Section 7) or 'blend' (Section 5's R)")
        self.minDetect = float(minDetect)
        self.ExpM = float(ExpM)
        self.Err = float(Err)
        self.window = int(window)
        self.output = output
        self.W = self.Err / (self.Err + self.ExpM)  # Section 5
        self.reset()

    def reset(self) -> None:
        self._exp: FloatArray | None = None  # Exp: the expectation carried to the next frame
        self._prev: FloatArray | None = None  # prev: Exp after the previous Section 5
        self._changes: FloatArray | None = None  # ring of the last `window` |DiffAlpha| per channel
        self._count: NDArray[np.int64] | None = None
        self._slot: NDArray[np.int64] | None = None

    def _init(self, k: int) -> None:
        self._exp = np.full(k, np.nan)
        self._prev = np.full(k, np.nan)
        self._changes = np.zeros((self.window, k))
        self._count = np.zeros(k, dtype=np.int64)
        self._slot = np.zeros(k, dtype=np.int64)

    def step(self, t: float, values: FloatArray, confidence: FloatArray) -> FloatArray:
        m = np.asarray(values, dtype=np.float64)
        if self._exp is None:
            self._init(m.shape[0])
        assert self._exp is not None and self._prev is not None
        assert self._changes is not None and self._count is not None and self._slot is not None
        measured = (np.asarray(confidence) > 0) & np.isfinite(m)
        first = measured & np.isnan(self._exp)
        # First measurement of a channel: the expectation starts at the measurement.
        self._exp[first] = m[first]
        self._prev[first] = m[first]
        update = measured & ~first

        # Section 4: the bias step.
        biased = np.where(m > self.minDetect, m + self.ExpM, np.where(m < self.minDetect, m - self.ExpM, m))
        # Section 5: the blend.
        blend = (1.0 - self.W) * self._exp + self.W * biased
        exp = np.where(update, blend, self._exp)
        r = exp.copy()

        # Section 6: direction and velocity, where Exp changed.
        diff = exp - self._prev
        changed = update & (diff != 0.0)
        if np.any(changed):
            cols = np.flatnonzero(changed)
            self._changes[self._slot[cols], cols] = np.abs(diff[cols])
            self._slot[cols] = (self._slot[cols] + 1) % self.window
            self._count[cols] = np.minimum(self._count[cols] + 1, self.window)
            mean = self._changes[:, cols].sum(axis=0) / self._count[cols]
            self._prev[cols] = exp[cols]
            exp[cols] = exp[cols] + np.sign(diff[cols]) * mean
        self._exp = exp
        return (exp if self.output == "predicted" else r).copy()

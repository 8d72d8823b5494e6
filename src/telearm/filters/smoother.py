"""Offline smoothers: the yardstick for "how good could a causal filter possibly be" on the same data.

Both see the whole recording, past and future, so they have no lag; they are never used live, and their
``step`` raises. ``run`` takes an :class:`~telearm.angles.AngleSequence` and returns one like it.

* ``rts``: the fixed-interval Rauch-Tung-Striebel smoother (Rauch, Tung & Striebel, AIAA J. 3(8), 1965) over
  exactly the model of :class:`~telearm.filters.kalman.KalmanFilter` (same ``model``, ``q``, ``r``,
  confidence scaling, variable ``dt``). A forward Kalman pass stores the predicted and filtered moments; the
  backward pass is, per channel (all channels at once),

      C_k   = P_k|k F_{k+1}' (P_{k+1|k})^-1
      x_k|N = x_k|k + C_k (x_{k+1|N} - x_{k+1|k})
      P_k|N = P_k|k + C_k (P_{k+1|N} - P_{k+1|k}) C_k'

  Missing samples are predicted through in the forward pass and smoothed like any other. Samples before a
  channel's first measurement stay NaN.
* ``zero-phase``: a Butterworth low-pass run forwards and backwards (``scipy.signal.sosfiltfilt``), so its
  phase is zero and its magnitude response is the square of the filter's. It needs a uniform sample rate:
  each channel's valid samples are linearly interpolated onto a uniform grid at the recording's median step
  (gaps, i.e. missing samples, are bridged by the same straight line), filtered, and interpolated back onto
  the original timestamps. Before a channel's first and after its last valid sample nothing is invented
  beyond holding those values; before the first the output is NaN, as for the causal filters.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from telearm.angles import AngleSequence
from telearm.filters.base import Filter, FloatArray
from telearm.filters.kalman import KalmanFilter


class _Offline(Filter):
    causal = False

    def reset(self) -> None:  # stateless between runs
        return None

    def step(self, t: float, values: FloatArray, confidence: FloatArray) -> FloatArray:
        raise TypeError(
            f"filter {self.name!r} is an offline smoother: it needs the whole recording, so it has no "
            f"step(); call run(sequence) instead"
        )


class RTSSmoother(_Offline):
    """Fixed-interval RTS smoother over the CV/CA Kalman model (parameters as :class:`KalmanFilter`)."""

    name = "rts"

    def __init__(self, model: str = "cv", q: float = 5000.0, r: float = 4.0) -> None:
        """Defaults are :class:`KalmanFilter`'s, so "rts" and "kalman" with no arguments are comparable."""
        if q <= 0:
            raise ValueError("rts: q must be > 0 (the backward pass inverts the predicted covariance)")
        self._kf = KalmanFilter(model=model, q=q, r=r)

    def run(self, seq: AngleSequence, *, fresh: bool = True) -> AngleSequence:
        if not fresh:
            raise ValueError(f"{self.name} is an offline smoother: it takes a whole recording, not chunks")
        kf = self._kf
        kf.reset()
        t_len, k = seq.values.shape
        n = kf.x.shape[1]
        xp = np.zeros((t_len, k, n))
        pp = np.zeros((t_len, k, n, n))
        xf = np.zeros((t_len, k, n))
        pf = np.zeros((t_len, k, n, n))
        fs = np.zeros((t_len, n, n))
        seen = np.zeros((t_len, k), dtype=bool)
        for i in range(t_len):
            if i == 0:
                kf.step(float(seq.timestamps[0]), seq.values[0], seq.confidence[0])
                xp[0], pp[0] = kf.x, kf.P
                fs[0] = np.eye(n)
            else:
                dt = float(seq.timestamps[i] - seq.timestamps[i - 1])
                kf.predict_to(float(seq.timestamps[i]))
                xp[i], pp[i] = kf.x, kf.P
                fs[i] = kf._F if dt > 0 else np.eye(n)
                kf.update(np.asarray(seq.values[i], dtype=np.float64), seq.confidence[i])
            xf[i], pf[i] = kf.x, kf.P
            seen[i] = kf.seen
        xs = xf.copy()
        ps = pf.copy()
        for i in range(t_len - 2, -1, -1):
            # Only channels already initialised at i have a prior to smooth; later-starting ones keep NaN.
            live = seen[i]
            if not live.any():
                continue
            pn = np.where(live[:, None, None], pp[i + 1], np.eye(n))  # unseen channels: any invertible
            c = pf[i] @ np.swapaxes(_broadcast(fs[i + 1], k), -1, -2) @ np.linalg.inv(pn)
            xs_i = xf[i] + (c @ (xs[i + 1] - xp[i + 1])[..., None])[..., 0]
            ps_i = pf[i] + c @ (ps[i + 1] - pp[i + 1]) @ np.swapaxes(c, -1, -2)
            xs[i] = np.where(live[:, None], xs_i, xf[i])
            ps[i] = np.where(live[:, None, None], ps_i, pf[i])
        out = np.where(seen, xs[:, :, 0], np.nan)
        self.states, self.covariances = xs, ps  # kept for inspection and tests
        return AngleSequence(seq.timestamps, out, seq.confidence.copy(), seq.channels)


def _broadcast(f: FloatArray, k: int) -> FloatArray:
    return np.broadcast_to(f, (k, *f.shape))


class ZeroPhaseButterworth(_Offline):
    """Zero-phase Butterworth low-pass (forward-backward), on a uniform resampling of each channel."""

    name = "zero-phase"

    def __init__(self, cutoff: float = 3.0, order: int = 2) -> None:
        """``cutoff`` in Hz at -3 dB of the one-way filter (the two-way response is -6 dB there).

        Default 3 Hz: voluntary arm motion has little power above a few hertz (Winter, *Biomechanics and
        Motor Control of Human Movement*, 4th ed. 2009, section 3.4.4, uses 6 Hz for gait markers; arm
        gestures are slower). Order 2 is the usual biomechanics choice (Winter, same section), run twice.
        """
        if cutoff <= 0 or order < 1:
            raise ValueError("cutoff must be > 0 Hz and order >= 1")
        self.cutoff = float(cutoff)
        self.order = int(order)

    def run(self, seq: AngleSequence, *, fresh: bool = True) -> AngleSequence:
        if not fresh:
            raise ValueError(f"{self.name} is an offline smoother: it takes a whole recording, not chunks")
        t = np.asarray(seq.timestamps, dtype=np.float64)
        out = np.full(seq.values.shape, np.nan)
        if len(t) < 2:
            return AngleSequence(seq.timestamps, seq.values.copy(), seq.confidence.copy(), seq.channels)
        step = float(np.median(np.diff(t)))
        if step <= 0:
            raise ValueError("zero-phase: timestamps must increase")
        nyquist = 0.5 / step
        if self.cutoff >= nyquist:
            raise ValueError(f"zero-phase: cutoff {self.cutoff} Hz is not below the Nyquist rate {nyquist} Hz")
        sos = signal.butter(self.order, self.cutoff / nyquist, output="sos")
        grid = np.arange(t[0], t[-1] + 0.5 * step, step)
        for j in range(seq.values.shape[1]):
            ok = (seq.confidence[:, j] > 0) & np.isfinite(seq.values[:, j])
            if ok.sum() < 2:
                out[ok, j] = seq.values[ok, j]
                continue
            u = np.interp(grid, t[ok], seq.values[ok, j])
            pad = min(3 * (2 * len(sos) + 1), len(u) - 1)
            smooth = signal.sosfiltfilt(sos, u, padlen=pad)
            col = np.interp(t, grid, smooth)
            col[t < t[ok][0]] = np.nan
            out[:, j] = col
        return AngleSequence(seq.timestamps, out, seq.confidence.copy(), seq.channels)

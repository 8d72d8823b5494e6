"""Every quality metric, defined once (docs/metrics.md is the exact written definition of each).

All functions take a measured series ``x`` and the reference ``r`` (degrees, same length, one sample a frame)
and exclude samples where either is NaN; ``valid_mask`` says which, and ``metrics`` reports how many were
dropped. Integrals are sums over frames (the paper counts iterations, so dt = 1 frame).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import maximum_filter1d, minimum_filter1d

FloatArray = NDArray[np.float64]

#: The paper's readings of "an integral function" (V): name -> one-line definition (docs/metrics.md).
PAPER_READINGS: dict[str, str] = {
    "l1": "1 - sum|x - r| / sum|r|  (integral of the absolute error over the integral of the reference)",
    "area": "1 - |sum x - sum r| / sum r  (compare the areas under the two curves)",
    "area_ratio": "sum x / sum r  (ratio of the areas; can exceed 1)",
    "overlap": "sum min(x, r) / sum max(x, r)  (shared area over joint area)",
}
#: The reading ``paper_accuracy`` uses by default, and the one the ``paper`` noise preset is calibrated on.
DEFAULT_READING = "l1"


def _pair(x: ArrayLike, r: ArrayLike) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    xa = np.asarray(x, dtype=np.float64)
    ra = np.asarray(r, dtype=np.float64)
    if xa.shape != ra.shape or xa.ndim != 1:
        raise ValueError(f"x and r must be 1-D of equal length, got {xa.shape} and {ra.shape}")
    return xa, ra, np.isfinite(xa) & np.isfinite(ra)


def valid_mask(x: ArrayLike, r: ArrayLike) -> NDArray[np.bool_]:
    """Samples where both series are finite."""
    return _pair(x, r)[2]


def paper_accuracy(x: ArrayLike, r: ArrayLike, reading: str = DEFAULT_READING) -> float:
    """The paper's "accuracy from an integral function" under ``reading`` (one of PAPER_READINGS)."""
    xa, ra, ok = _pair(x, r)
    xa, ra = xa[ok], ra[ok]
    if xa.size == 0:
        return float("nan")
    if reading == "l1":
        return float(1.0 - np.sum(np.abs(xa - ra)) / np.sum(np.abs(ra)))
    if reading == "area":
        return float(1.0 - abs(np.sum(xa) - np.sum(ra)) / np.sum(ra))
    if reading == "area_ratio":
        return float(np.sum(xa) / np.sum(ra))
    if reading == "overlap":
        return float(np.sum(np.minimum(xa, ra)) / np.sum(np.maximum(xa, ra)))
    raise ValueError(f"unknown reading {reading!r}; known: {', '.join(PAPER_READINGS)}")


def strict_accuracy(x: ArrayLike, r: ArrayLike) -> float:
    """``1 - sum|x - r| / sum|r|`` over valid samples (the issue's strict accuracy)."""
    xa, ra, ok = _pair(x, r)
    if not ok.any():
        return float("nan")
    return float(1.0 - np.sum(np.abs(xa[ok] - ra[ok])) / np.sum(np.abs(ra[ok])))


def mae(x: ArrayLike, r: ArrayLike) -> float:
    xa, ra, ok = _pair(x, r)
    return float(np.mean(np.abs(xa[ok] - ra[ok]))) if ok.any() else float("nan")


def rmse(x: ArrayLike, r: ArrayLike) -> float:
    xa, ra, ok = _pair(x, r)
    return float(np.sqrt(np.mean((xa[ok] - ra[ok]) ** 2))) if ok.any() else float("nan")


def lag_xcorr(x: ArrayLike, r: ArrayLike, max_lag: int = 60) -> tuple[float, float]:
    """Delay of ``x`` behind ``r`` in frames (peak of the normalised cross-correlation) and the peak value.

    For each integer d in [-max_lag, max_lag] the Pearson correlation of x[t] with r[t - d] over the samples
    valid in both; the peak is refined by a parabola through its neighbours. Positive = x lags r.
    """
    xa, ra, _ = _pair(x, r)
    n = xa.size
    best = (float("nan"), -np.inf)
    scores = np.full(2 * max_lag + 1, np.nan)
    for k, d in enumerate(range(-max_lag, max_lag + 1)):
        if d >= 0:
            a, b = xa[d:], ra[: n - d]
        else:
            a, b = xa[: n + d], ra[-d:]
        ok = np.isfinite(a) & np.isfinite(b)
        if ok.sum() < 3:
            continue
        a, b = a[ok] - a[ok].mean(), b[ok] - b[ok].mean()
        den = np.sqrt(np.sum(a * a) * np.sum(b * b))
        if den > 0:
            scores[k] = np.sum(a * b) / den
    if not np.isfinite(scores).any():
        return best
    k = int(np.nanargmax(scores))
    peak = float(scores[k])
    shift = 0.0
    if 0 < k < len(scores) - 1 and np.isfinite(scores[k - 1]) and np.isfinite(scores[k + 1]):
        y0, y1, y2 = scores[k - 1], scores[k], scores[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            shift = 0.5 * (y0 - y2) / den
    return float(k - max_lag + shift), peak


def ramp_mask(r: ArrayLike, min_speed: float = 1e-3, margin: int = 3) -> NDArray[np.bool_]:
    """Frames where the reference moves one way: |dr/dt| > ``min_speed`` with the same sign for ``margin``
    frames either side (so reversals and holds, and the frames next to them, are excluded)."""
    ra = np.asarray(r, dtype=np.float64)
    v = np.gradient(ra)
    s = np.where(np.abs(v) > min_speed, np.sign(v), 0.0)
    s = np.where(np.isfinite(s), s, 0.0)
    k = np.ones(2 * margin + 1)
    up = np.convolve((s > 0).astype(float), k, mode="same") == len(k)
    down = np.convolve((s < 0).astype(float), k, mode="same") == len(k)
    steady: NDArray[np.bool_] = (up | down) & np.isfinite(ra)
    return steady


def lag_ramp(x: ArrayLike, r: ArrayLike) -> float:
    """Lag in frames from error over velocity on ramps: the median over ramp frames of ``(r - x) / (dr/dt)``.

    The median, not a least-squares fit, because for a lag of d frames the first d frames after each reversal
    are still on the previous ramp and would bias a fit."""
    xa, ra, ok = _pair(x, r)
    v = np.gradient(ra)
    m = ramp_mask(ra) & ok
    if m.sum() < 3:
        return float("nan")
    return float(np.median((ra[m] - xa[m]) / v[m]))


def still_mask(r: ArrayLike, tol: float = 1e-6) -> NDArray[np.bool_]:
    """Frames t where the reference holds still over t-1, t, t+1 (|change| <= tol degrees)."""
    ra = np.asarray(r, dtype=np.float64)
    d = np.abs(np.diff(ra))
    m = np.zeros(ra.shape, dtype=bool)
    m[1:-1] = (d[:-1] <= tol) & (d[1:] <= tol)
    return m


def jitter(x: ArrayLike, r: ArrayLike) -> float:
    """RMS (degrees) of the second difference of x over frames where the reference holds still.

    White noise of std s gives sqrt(6) s. NaN when the reference never holds still (use jitter_residual).
    """
    xa, ra, _ = _pair(x, r)
    d2 = np.full(xa.shape, np.nan)
    d2[1:-1] = xa[2:] - 2 * xa[1:-1] + xa[:-2]
    m = still_mask(ra) & np.isfinite(d2)
    return float(np.sqrt(np.mean(d2[m] ** 2))) if m.any() else float("nan")


def jitter_residual(x: ArrayLike, r: ArrayLike) -> float:
    """RMS (degrees) of the second difference of the error x - r, over every valid triple of frames."""
    xa, ra, _ = _pair(x, r)
    e = xa - ra
    d2 = e[2:] - 2 * e[1:-1] + e[:-2]
    d2 = d2[np.isfinite(d2)]
    return float(np.sqrt(np.mean(d2**2))) if d2.size else float("nan")


def reversals(r: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Frames where the reference reverses direction, and +1 at a peak, -1 at a trough."""
    ra = np.asarray(r, dtype=np.float64)
    s = np.sign(np.diff(ra))
    idx, kind = [], []
    last, last_i = 0.0, 0
    for i, v in enumerate(s):
        if v == 0 or not np.isfinite(v):
            continue
        if last != 0 and v != last:
            idx.append(last_i + 1)
            kind.append(last)
        last, last_i = v, i
    return np.asarray(idx, dtype=np.int64), np.asarray(kind, dtype=np.float64)


def overshoot(x: ArrayLike, r: ArrayLike, window: int = 30) -> tuple[float, float]:
    """Mean and max excursion (degrees) of x beyond the reference's value at each reversal.

    For a peak of r at frame i: max(x[i : i + window]) - r[i]; for a trough: r[i] - min(x[i : i + window]).
    Negative means x fell short of the reversal. NaN when r never reverses.
    """
    xa, ra, _ = _pair(x, r)
    idx, kind = reversals(ra)
    out = []
    for i, k in zip(idx, kind, strict=True):
        seg = xa[i : i + window]
        seg = seg[np.isfinite(seg)]
        if seg.size == 0:
            continue
        out.append(seg.max() - ra[i] if k > 0 else ra[i] - seg.min())
    if not out:
        return float("nan"), float("nan")
    return float(np.mean(out)), float(np.max(out))


def excursion(x: ArrayLike, r: ArrayLike, window: int = 5) -> tuple[float, float]:
    """Mean (over valid frames) and max of how far x leaves the range the reference spans within ``window``
    frames either side: ``max(0, x[t] - max r[t-w : t+w+1], min r[t-w : t+w+1] - x[t])``, degrees.

    Unlike ``overshoot`` it needs no clean reversals, so it applies to real references: a filter that lags by
    up to ``window`` frames shows none, one that overshoots a stop (or passes on noise) shows by how much.
    """
    xa, ra, ok = _pair(x, r)
    if not ok.any():
        return float("nan"), float("nan")
    size = 2 * window + 1
    hi = maximum_filter1d(np.where(np.isfinite(ra), ra, -np.inf), size, mode="nearest")
    lo = minimum_filter1d(np.where(np.isfinite(ra), ra, np.inf), size, mode="nearest")
    e = np.maximum(0.0, np.maximum(xa[ok] - hi[ok], lo[ok] - xa[ok]))
    return float(np.mean(e)), float(np.max(e))


def metrics(x: ArrayLike, r: ArrayLike, fps: float = 30.0, max_lag: int = 60) -> dict[str, float]:
    """Every metric of ``x`` against ``r``, as one flat dict (the table the CLI, bench and report show)."""
    xa, ra, ok = _pair(x, r)
    lag, peak = lag_xcorr(xa, ra, max_lag)
    ramp = lag_ramp(xa, ra)
    over_mean, over_max = overshoot(xa, ra)
    exc_mean, exc_max = excursion(xa, ra)
    out: dict[str, float] = {f"paper_{k}": paper_accuracy(xa, ra, k) for k in PAPER_READINGS}
    out.update(
        strict_accuracy=strict_accuracy(xa, ra),
        mae_deg=mae(xa, ra),
        rmse_deg=rmse(xa, ra),
        lag_xcorr_frames=lag,
        lag_xcorr_ms=1000.0 * lag / fps,
        xcorr_peak=peak,
        lag_ramp_frames=ramp,
        lag_ramp_ms=1000.0 * ramp / fps,
        jitter_deg=jitter(xa, ra),
        jitter_residual_deg=jitter_residual(xa, ra),
        overshoot_mean_deg=over_mean,
        overshoot_max_deg=over_max,
        excursion_mean_deg=exc_mean,
        excursion_max_deg=exc_max,
        n_valid=float(ok.sum()),
        n_nan=float((~ok).sum()),
    )
    return out

"""How far apart two filters' RMSEs on one short recording really are."""

from __future__ import annotations

import warnings

import numpy as np

from .context import FloatArray


def channel_rmse(err: FloatArray) -> float:
    """The bench's RMSE of an error table (frames x channels): per-channel RMSE, then the mean (a resample may
    leave a sparsely scored channel, KERAAL's Gamma, without frames: it is left out of that mean)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # "mean of empty slice" for such a channel
        return float(np.nanmean(np.sqrt(np.nanmean(err**2, axis=0))))


def rmse_difference_ci(
    err_a: FloatArray, err_b: FloatArray, block: int = 15, n: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """RMSE(a) - RMSE(b) on the frames and channels where both are scored, and its 95 % interval from a
    circular block bootstrap over frames (blocks of ``block`` frames, half a second at 30/s, keep the errors'
    autocorrelation; circular, so that the first and last frames weigh as much as the others). A resample that
    misses a channel the recording scores (KERAAL's Gamma is scored on a few dozen frames) is not the same
    quantity and is drawn again."""
    both = np.isfinite(err_a) & np.isfinite(err_b)
    scored = both.any(axis=0)
    a = np.where(both, err_a, np.nan)[:, scored]
    b = np.where(both, err_b, np.nan)[:, scored]
    t = a.shape[0]
    block = max(1, min(block, t))
    rng = np.random.default_rng(seed)
    diffs: list[float] = []
    while len(diffs) < n:
        starts = rng.integers(0, t, size=-(-t // block))
        i = ((starts[:, None] + np.arange(block)) % t).reshape(-1)[:t]
        if np.isfinite(a[i]).any(axis=0).all():
            diffs.append(channel_rmse(a[i]) - channel_rmse(b[i]))
    lo, hi = np.percentile(diffs, [2.5, 97.5])
    return channel_rmse(a) - channel_rmse(b), float(lo), float(hi)

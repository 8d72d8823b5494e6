"""Offline smoothers: RTS beats the causal Kalman on the same model and agrees with filterpy; zero-phase."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.angles import AngleSequence
from telearm.filters import make_filter
from telearm.filters.kalman import transition
from telearm.filters.smoother import RTSSmoother, ZeroPhaseButterworth


def _noisy(seed: int, n_t: int = 400, k: int = 3, gap: bool = True) -> tuple[AngleSequence, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.025, 0.045, n_t))
    true = 30 * np.sin(2 * t) + 20 * t
    z = true[:, None] + rng.normal(0, 2, (n_t, k))
    c = np.ones((n_t, k))
    if gap:
        z[50:60, 1] = np.nan
        c[50:60, 1] = 0.0
    return AngleSequence(t, z, c, tuple(f"c{j}" for j in range(k))), true


def _rmse(a: np.ndarray, true: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean((a - true[:, None]) ** 2, axis=0))


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_rts_rmse_below_causal_kalman_with_same_model(model: str) -> None:
    seq, true = _noisy(0)
    causal = make_filter("kalman", model=model, q=2000.0, r=4.0).run(seq).values
    smooth = make_filter("rts", model=model, q=2000.0, r=4.0).run(seq).values
    assert np.all(_rmse(smooth, true) < 0.8 * _rmse(causal, true))
    assert np.isfinite(smooth).all()


def test_rts_agrees_with_filterpy_rts_smoother() -> None:
    fp = pytest.importorskip("filterpy.kalman")
    seq, _ = _noisy(1, k=1, gap=False)
    q, r = 2000.0, 4.0
    ours = RTSSmoother(q=q, r=r)
    out = ours.run(seq).values[:, 0]
    kf = make_filter("kalman", q=q, r=r)
    xs, ps = [], []
    for i in range(len(seq)):
        kf.step(float(seq.timestamps[i]), seq.values[i], seq.confidence[i])
        xs.append(kf.x[0].copy())  # type: ignore[attr-defined]
        ps.append(kf.P[0].copy())  # type: ignore[attr-defined]
    fs, qs = [], []
    for i in range(len(seq)):  # filterpy's Fs[k] takes step k to k+1
        if i + 1 < len(seq):
            f, qm = transition("cv", float(seq.timestamps[i + 1] - seq.timestamps[i]), q)
        else:
            f, qm = np.eye(2), np.zeros((2, 2))
        fs.append(f)
        qs.append(qm)
    x_s, _, _, _ = fp.rts_smoother(np.array(xs), np.array(ps), fs, qs)
    assert np.abs(x_s[:, 0] - out).max() < 1e-9


def test_rts_leading_missing_stays_nan_and_gap_is_filled() -> None:
    seq, _ = _noisy(2)
    v = seq.values.copy()
    c = seq.confidence.copy()
    v[:5, 2] = np.nan
    c[:5, 2] = 0.0
    out = RTSSmoother().run(AngleSequence(seq.timestamps, v, c, seq.channels)).values
    assert np.isnan(out[:5, 2]).all() and np.isfinite(out[5:, 2]).all()
    assert np.isfinite(out[50:60, 1]).all()


def test_offline_step_raises_clearly() -> None:
    for f in (RTSSmoother(), ZeroPhaseButterworth()):
        with pytest.raises(TypeError, match="offline"):
            f.step(0.0, np.zeros(2), np.ones(2))


def test_zero_phase_has_no_lag_and_reduces_noise() -> None:
    """A 0.5 Hz sine through a 3 Hz two-way Butterworth: no phase shift, noise well reduced."""
    rng = np.random.default_rng(4)
    t = np.arange(900) / 30.0
    true = 20 * np.sin(2 * np.pi * 0.5 * t)
    seq = AngleSequence(t, (true + rng.normal(0, 2, 900))[:, None], np.ones((900, 1)), ("a",))
    out = ZeroPhaseButterworth(cutoff=3.0).run(seq).values[:, 0]
    core = slice(60, -60)
    assert np.sqrt(np.mean((out - true)[core] ** 2)) < 0.6 * 2.0
    lags = np.arange(-5, 6)
    xc = [np.dot(np.roll(out, s)[core], true[core]) for s in lags]
    assert lags[int(np.argmax(xc))] == 0


def test_zero_phase_variable_dt_and_gaps() -> None:
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.uniform(0.03, 0.05, 500))
    true = 10 * np.sin(t)
    v = true + rng.normal(0, 1, 500)
    c = np.ones(500)
    v[100:120] = np.nan
    c[100:120] = 0.0
    v[:3] = np.nan
    c[:3] = 0.0
    seq = AngleSequence(t, v[:, None], c[:, None], ("a",))
    out = ZeroPhaseButterworth(cutoff=2.0).run(seq).values[:, 0]
    assert np.isnan(out[:3]).all() and np.isfinite(out[3:]).all()
    assert np.sqrt(np.mean((out - true)[20:-20] ** 2)) < 0.6

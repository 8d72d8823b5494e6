"""Offline smoothers: RTS beats the causal Kalman on the same model and agrees with filterpy; zero-phase."""

from __future__ import annotations

from typing import Any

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


@pytest.mark.parametrize(
    "params", [{"q": 2000.0, "r": 9.0}, {"model": "ca", "q": 800.0, "r": 2.5}, {}], ids=["cv", "ca", "defaults"]
)
def test_rts_agrees_with_filterpy_rts_smoother(params: dict[str, Any]) -> None:
    """Means and covariances both, over the forward pass of the plain Kalman filter with the same parameters
    (no parameters: both take their defaults). The stream has a repeated timestamp (no motion between the two
    samples, so F = I and Q = 0 there) and confidences below 1, the first frame's too."""
    fp = pytest.importorskip("filterpy.kalman")
    seq, _ = _noisy(1, n_t=120, k=1, gap=False)
    t = seq.timestamps.copy()
    t[40] = t[39]
    conf = np.where(np.arange(len(t)) % 3 == 0, 0.4, 1.0)[:, None]
    seq = AngleSequence(t, seq.values, conf, seq.channels)
    ours = RTSSmoother(**params)
    out = ours.run(seq).values[:, 0]
    kf = make_filter("kalman", **params)
    model, q = kf.model, kf.q  # type: ignore[attr-defined]
    xs, ps = [], []
    for i in range(len(seq)):
        kf.step(float(seq.timestamps[i]), seq.values[i], seq.confidence[i])
        xs.append(kf.x[0].copy())  # type: ignore[attr-defined]
        ps.append(kf.P[0].copy())  # type: ignore[attr-defined]
    n = xs[0].shape[0]
    fs, qs = [], []
    for i in range(len(seq)):  # filterpy's Fs[k] takes step k to k+1
        dt = float(seq.timestamps[i + 1] - seq.timestamps[i]) if i + 1 < len(seq) else 0.0
        f, qm = transition(model, dt, q) if dt > 0 else (np.eye(n), np.zeros((n, n)))
        fs.append(f)
        qs.append(qm)
    x_s, p_s, _, _ = fp.rts_smoother(np.array(xs), np.array(ps), fs, qs)
    assert np.abs(x_s[:, 0] - out).max() < 1e-9
    assert np.allclose(ours.states[:, 0], x_s, rtol=1e-9, atol=1e-9)
    assert np.allclose(ours.covariances[:, 0], p_s, rtol=1e-9, atol=1e-9)


def test_rts_defaults_are_the_kalman_filters() -> None:
    seq, _ = _noisy(3, n_t=60, k=1, gap=False)
    kf = make_filter("kalman")
    assert (kf.model, kf.q, kf.r) == ("cv", 5000.0, 4.0)  # type: ignore[attr-defined]
    assert np.array_equal(RTSSmoother().run(seq).values, RTSSmoother("cv", 5000.0, 4.0).run(seq).values)


def test_rts_refuses_a_process_noise_that_is_not_positive() -> None:
    for q in (0.0, -1.0):
        with pytest.raises(
            ValueError, match=r"^rts: q must be > 0 \(the backward pass inverts the predicted covariance\)$"
        ):
            RTSSmoother(q=q)
    assert RTSSmoother(q=0.5)._kf.q == 0.5  # small but positive is fine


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


def _uniform(values: np.ndarray, rate: float = 30.0) -> AngleSequence:
    t = 2.0 + np.arange(values.shape[0]) / rate
    return AngleSequence(t, values, np.ones_like(values), tuple(f"c{j}" for j in range(values.shape[1])))


@pytest.mark.parametrize(("cutoff", "order"), [(3.0, 2), (5.0, 4), (1.5, 6)])
def test_zero_phase_on_a_uniform_gap_free_recording_is_scipys_filtfilt(cutoff: float, order: int) -> None:
    """Nothing to resample: the output is scipy's forward-backward Butterworth at the recording's rate, end to
    end (first and last frames included). For even orders (second-order sections only) the padding is scipy's
    own default."""
    signal = pytest.importorskip("scipy.signal")
    rng = np.random.default_rng(7)
    v = np.cumsum(rng.normal(0, 1, (200, 2)), axis=0)
    out = ZeroPhaseButterworth(cutoff=cutoff, order=order).run(_uniform(v)).values
    want = signal.sosfiltfilt(signal.butter(order, cutoff, fs=30.0, output="sos"), v, axis=0)
    assert np.allclose(out, want, rtol=0, atol=1e-9)


def test_zero_phase_defaults_are_3_hz_order_2() -> None:
    f = ZeroPhaseButterworth()
    assert (f.cutoff, f.order) == (3.0, 2)


def test_zero_phase_parameters_and_rates_are_checked_with_clear_messages() -> None:
    for bad in ({"cutoff": 0.0}, {"order": 0}, {"cutoff": -1.0, "order": 2}):
        with pytest.raises(ValueError, match=r"^cutoff must be > 0 Hz and order >= 1$"):
            ZeroPhaseButterworth(**bad)
    f = ZeroPhaseButterworth(cutoff=0.5, order=1)  # the bounds are "> 0" and ">= 1"
    assert (f.cutoff, f.order) == (0.5, 1)
    with pytest.raises(ValueError, match=r"^zero-phase: cutoff 16.0 Hz is not below the Nyquist rate 16.0 Hz$"):
        ZeroPhaseButterworth(cutoff=16.0).run(_uniform(np.zeros((50, 1)), rate=32.0))
    assert np.isfinite(ZeroPhaseButterworth(cutoff=15.9).run(_uniform(np.zeros((50, 1)), rate=32.0)).values).all()
    t = np.array([0.0, 0.0, 0.0, 0.1])
    still = AngleSequence(t, np.zeros((4, 1)), np.ones((4, 1)), ("a",))
    with pytest.raises(ValueError, match=r"^zero-phase: timestamps must increase$"):
        ZeroPhaseButterworth().run(still)


def test_zero_phase_short_recordings_and_sparse_channels() -> None:
    """One frame comes back as it is; a six-frame constant (shorter than scipy's default padding) stays that
    constant; a channel with a single valid sample keeps just that sample, and the channels after it are still
    filtered."""
    one = AngleSequence(np.array([3.0]), np.array([[12.5, np.nan]]), np.array([[1.0, 0.0]]), ("a", "b"))
    back = ZeroPhaseButterworth().run(one)
    assert np.array_equal(back.values, one.values, equal_nan=True) and back.channels == ("a", "b")
    assert np.array_equal(back.timestamps, one.timestamps) and np.array_equal(back.confidence, one.confidence)
    short = ZeroPhaseButterworth().run(_uniform(np.full((6, 1), 40.0))).values
    assert np.allclose(short, 40.0, rtol=0, atol=1e-9)
    v = np.column_stack([np.full(100, np.nan), np.linspace(0.0, 10.0, 100)])
    v[30, 0] = 7.0
    seq = _uniform(v)
    seq = AngleSequence(seq.timestamps, v, np.isfinite(v).astype(float), seq.channels)
    out = ZeroPhaseButterworth().run(seq).values
    assert out[30, 0] == 7.0 and np.isnan(np.delete(out[:, 0], 30)).all()
    assert np.isfinite(out[:, 1]).all()


def test_zero_phase_filters_a_channel_with_two_samples_as_the_line_between_them() -> None:
    """Two valid samples (0 then 10, two frames apart): the held-then-ramped line is low-passed, so the sharp
    corners at both samples are rounded towards each other (strictly between 0 and 10), not kept raw."""
    v = np.full((100, 1), np.nan)
    v[20, 0], v[22, 0] = 0.0, 10.0
    seq = _uniform(v, rate=32.0)
    out = ZeroPhaseButterworth().run(AngleSequence(seq.timestamps, v, np.isfinite(v).astype(float), ("a",))).values
    assert 0.0 < out[20, 0] < out[21, 0] < out[22, 0] < 10.0
    assert np.isnan(out[:20, 0]).all() and np.isfinite(out[20:, 0]).all()

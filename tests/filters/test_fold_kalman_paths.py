"""The default filter's cheap paths are taken where the module says they are, and a lead of exactly one second."""

from __future__ import annotations

import numpy as np
import pytest
from reference_fold_kalman import reference_run

from telearm.filters.fold_kalman import FoldKalman, fold


def _steady_stream(n: int = 400, k: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every channel measured at a fixed 30 Hz with confidence 1, small noise: nothing ever gated."""
    rng = np.random.default_rng(3)
    t = np.arange(n) / 30.0
    z = 90.0 + 20.0 * np.sin(t[:, None] + np.arange(k)) + rng.normal(0.0, 1.0, (n, k))
    return t, z, np.ones((n, k))


def _count_calls(monkeypatch: pytest.MonkeyPatch, f: FoldKalman, name: str) -> list[int]:
    calls = [0]
    original = getattr(f, name)

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return original(*args, **kwargs)

    monkeypatch.setattr(f, name, counted)
    return calls


@pytest.mark.parametrize("model", ["cp", "cv"])
def test_once_the_gain_is_frozen_a_steady_frame_skips_the_covariance_update(
    monkeypatch: pytest.MonkeyPatch, model: str
) -> None:
    """Module docstring, *Steady state*: with a fixed interval and confidences, P converges, the gain is frozen,
    and from then on no frame runs the full (covariance) update until something changes."""
    t, z, c = _steady_stream()
    params = {"model": model} if model == "cp" else {"model": "cv", "q": 40000.0, "r": 140.0}
    f = FoldKalman(**params)  # type: ignore[arg-type]
    full = _count_calls(monkeypatch, f, "_full_step")
    frozen_at = None
    for i in range(len(t)):
        f.step(float(t[i]), z[i], c[i])
        if f.steady and frozen_at is None:
            frozen_at, calls_then = i, full[0]
    assert frozen_at is not None and frozen_at < len(t) // 2
    assert full[0] == calls_then  # not one full update after the freeze
    # a late frame leaves the frozen gain: that frame takes the full path
    f.step(float(t[-1]) + 0.05, z[-1], c[-1])
    assert full[0] == calls_then + 1 and not f.steady


def test_a_frame_with_every_channel_confident_takes_the_unmasked_path(monkeypatch: pytest.MonkeyPatch) -> None:
    """Module docstring, *Cost*: a frame with every channel measured and confident is the short fixed sequence;
    only frames with a channel missing or new take the masked update."""
    t, z, c = _steady_stream(60)
    f = FoldKalman(steady_state=False)
    masked = _count_calls(monkeypatch, f, "_update_masked")
    for i in range(len(t)):
        f.step(float(t[i]), z[i], c[i])
    assert masked[0] == 1  # the first frame only: every channel starts there
    z2 = z[-1].copy()
    z2[2] = np.nan
    f.step(float(t[-1]) + 1 / 30, z2, c[-1])
    assert masked[0] == 2


def test_a_lead_of_exactly_one_second() -> None:
    """The output is fold(theta + lead * rate) for any lead, one second included (the plain reference)."""
    rng = np.random.default_rng(9)
    n = 300
    t = np.arange(n) / 30.0
    z = fold(60.0 + 25.0 * t + rng.normal(0.0, 2.0, n))[:, None]  # a ramp of 25 deg/s through 180
    c = np.ones((n, 1))
    params = {"model": "cv", "q": 40000.0, "r": 140.0, "lead": 1.0}
    f = FoldKalman(**params)  # type: ignore[arg-type]
    out = np.array([f.step(float(t[i]), z[i], c[i]) for i in range(n)])
    ref, _ = reference_run(t, z, c, **params)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-6)
    # and a second ahead on the ramp: 25 degrees beyond the estimate without a lead (at t = 2 s, far from 180)
    lag = FoldKalman(model="cv", q=40000.0, r=140.0)
    plain = np.array([lag.step(float(t[i]), z[i], c[i]) for i in range(n)])
    assert out[60, 0] == pytest.approx(plain[60, 0] + 25.0, abs=3.0)


def test_the_parameter_edges_and_what_the_errors_say() -> None:
    FoldKalman(q=0.0)  # no process noise: a constant, allowed
    FoldKalman(q=0.5, gate=0.5)  # small values are values
    with pytest.raises(ValueError, match=r"^q must be >= 0 and r > 0$"):
        FoldKalman(q=-1.0)
    with pytest.raises(ValueError, match=r"^gate must be > 0 \(standard deviations\) or None$"):
        FoldKalman(gate=0.0)


def test_a_fresh_or_reset_filter_has_no_channels_and_no_frozen_gain() -> None:
    t, z, c = _steady_stream(200)
    f = FoldKalman()
    for state in ("fresh", "reset"):
        assert f.x.shape == (2, 0) and f.P.shape == (3, 0), state
        assert f.seen.shape == (0,) and f.seen.dtype == bool, state
        assert not f.steady and f.r_estimate.shape == (0,), state
        for i in range(len(t)):
            f.step(float(t[i]), z[i], c[i])
        assert f.steady and f.x.shape == (2, 6)
        f.reset()


def test_a_channel_never_seen_does_not_stop_another_from_holding() -> None:
    """Channel 1 is never measured, so no frame has every channel; channel 0 is lost after 2 s: after max_gap it
    holds (the plain reference)."""
    n = 120
    t = np.arange(n) / 30.0
    z = np.stack([20.0 + 30.0 * t, np.full(n, np.nan)], axis=1)
    c = np.stack([(np.arange(n) < 60).astype(float), np.zeros(n)], axis=1)
    z[c == 0] = np.nan
    params = {"model": "cv", "q": 100.0, "r": 4.0, "max_gap": 0.5}
    f = FoldKalman(**params)  # type: ignore[arg-type]
    out = np.array([f.step(float(t[i]), z[i], c[i]) for i in range(n)])
    ref, counts = reference_run(t, z, c, **params)
    assert counts["hold"] > 0
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-9, equal_nan=True)
    assert np.allclose(out[-20:, 0], out[-1, 0]) and np.isnan(out[:, 1]).all()


def test_the_constant_position_model_keeps_no_rate_through_starts_and_restarts() -> None:
    """CP: the rate and its covariance (P01, P11) are 0 and stay 0, also after a channel restarts at a jump."""
    n = 200
    t = np.arange(n) / 30.0
    z = np.where(np.arange(n) < 100, 40.0, 150.0)[:, None] + np.zeros((n, 2))
    c = np.ones((n, 2))
    c[:30, 1] = 0.0  # channel 1 starts late
    z[c == 0] = np.nan
    f = FoldKalman(model="cp", q=300.0, r=30.0, gate=2.0, gate_reset=2)
    for i in range(n):
        f.step(float(t[i]), z[i], c[i])
        assert (f.x[1] == 0).all() and (f.P[1:] == 0).all(), i
    assert f.x[0] == pytest.approx([150.0, 150.0], abs=1.0)  # restarted at the jump

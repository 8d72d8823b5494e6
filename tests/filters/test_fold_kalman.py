"""telearm's default filter: ramp tracking, smoothing, missing data, the 0/180 fold, channel independence."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.filters import make_filter
from telearm.filters.fold_kalman import FoldKalman, fold


def _run(f: FoldKalman, t: np.ndarray, z: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
    z2 = z.reshape(len(t), -1)
    c2 = np.ones_like(z2) if c is None else c.reshape(z2.shape)
    return np.array([f.step(float(t[i]), z2[i], c2[i]) for i in range(len(t))])


def test_registered_and_causal() -> None:
    f = make_filter("telearm", q=100.0)
    assert isinstance(f, FoldKalman) and f.causal


def test_tracks_a_ramp_with_at_most_one_frame_of_lag() -> None:
    """CV model: once the rate is learned a ramp is followed with no steady-state lag (< 1 frame)."""
    t = np.arange(300) / 30.0
    z = 15.0 + 15.0 * t  # 0.5 degree a frame, inside (0, 180) all along
    out = _run(FoldKalman(q=100.0, r=4.0, model="cv"), t, z)[:, 0]
    err = z[100:] - out[100:]
    lag_frames = np.abs(err).max() / 0.5  # degrees of error / degrees per frame
    assert lag_frames <= 1.0
    assert np.abs(err).max() < 0.05


def test_smooths_white_noise_by_a_factor_of_four() -> None:
    """A still channel with sigma = 3 degree noise: output std at most a quarter of the input's."""
    rng = np.random.default_rng(0)
    t = np.arange(2000) / 30.0
    z = 90.0 + rng.normal(0.0, 3.0, t.size)
    out = _run(FoldKalman(q=1.0, r=9.0), t, z)[:, 0]
    assert np.std(out[200:] - 90.0) < np.std(z[200:] - 90.0) / 4.0


def test_no_nan_after_the_first_sample_even_with_gaps() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(400) / 30.0
    z = 90.0 + 40.0 * np.sin(t)[:, None] + rng.normal(0, 2, (400, 3))
    c = np.where(rng.random((400, 3)) < 0.3, 0.0, 1.0)
    c[0] = 1.0
    z = np.where(c > 0, z, np.nan)
    out = _run(FoldKalman(), t, z, c)
    assert np.isfinite(out).all()


def test_nan_before_a_channel_is_first_seen() -> None:
    f = FoldKalman()
    o = f.step(0.0, np.array([10.0, np.nan]), np.array([1.0, 0.0]))
    assert o[0] == 10.0 and np.isnan(o[1])
    o = f.step(1 / 30, np.array([10.0, 50.0]), np.array([1.0, 1.0]))
    assert o[1] == 50.0


def test_confidence_zero_is_not_ingested() -> None:
    """A wild value with confidence 0 changes nothing: same output as a NaN there."""
    t = np.arange(60) / 30.0
    z = np.full(60, 90.0)
    c = np.ones(60)
    c[30] = 0.0
    a = z.copy()
    a[30] = 0.0
    b = z.copy()
    b[30] = np.nan
    oa = _run(FoldKalman(), t, a, c)
    ob = _run(FoldKalman(), t, b, c)
    assert np.array_equal(oa, ob)
    assert abs(oa[30, 0] - 90.0) < 1e-9


def test_inferred_samples_count_less() -> None:
    """Confidence 0.5 doubles R: a step is followed more slowly than at confidence 1."""
    t = np.arange(40) / 30.0
    z = np.where(np.arange(40) < 20, 90.0, 100.0)
    full = _run(FoldKalman(q=100.0, r=25.0, gate=None), t, z)[:, 0]
    half = _run(FoldKalman(q=100.0, r=25.0, gate=None), t, z, np.where(np.arange(40) < 20, 1.0, 0.5))[:, 0]
    assert 90.0 < half[21] < full[21] < 100.0


def test_long_gap_holds_instead_of_extrapolating() -> None:
    """After max_gap seconds without data the CV rate is zeroed: the output stops moving."""
    t = np.arange(120) / 30.0
    z = 20.0 + 30.0 * t
    c = np.where(np.arange(120) < 60, 1.0, 0.0)
    out = _run(FoldKalman(q=100.0, r=4.0, max_gap=0.5, model="cv"), t, np.where(c > 0, z, np.nan), c)[:, 0]
    assert np.allclose(out[-20:], out[-1])
    assert out[-1] < z[59] + 30.0 * 0.5 + 1.0  # moved on for at most max_gap at the learned rate


def test_outlier_is_bounded_by_the_gate() -> None:
    t = np.arange(100) / 30.0
    z = np.full(100, 90.0)
    z[60] = 170.0
    gated = _run(FoldKalman(q=10.0, r=4.0, gate=3.0), t, z)[:, 0]
    plain = _run(FoldKalman(q=10.0, r=4.0, gate=None), t, z)[:, 0]
    assert abs(gated[60] - 90.0) < 0.25 * abs(plain[60] - 90.0)


def test_gate_reset_follows_a_real_jump() -> None:
    t = np.arange(100) / 30.0
    z = np.where(np.arange(100) < 50, 60.0, 120.0)
    out = _run(FoldKalman(q=10.0, r=4.0, gate=3.0, gate_reset=5), t, z)[:, 0]
    assert abs(out[60] - 120.0) < 2.0


def test_fold_function() -> None:
    x = np.array([-10.0, 0.0, 90.0, 180.0, 190.0, 370.0, 540.0])
    assert np.allclose(fold(x), [10.0, 0.0, 90.0, 180.0, 170.0, 10.0, 180.0])


@pytest.mark.parametrize("p", [3.0, 100.0, 177.0, 183.0, 300.0, -5.0, 725.0])
def test_fold_innovation_picks_the_nearest_unfolding(p: float) -> None:
    """y = (the unfolding of m nearest to the prediction) - prediction, for every m in [0, 180]."""
    f = FoldKalman()
    f._allocate(1)
    f.x[0, 0] = p
    for m in np.linspace(0.0, 180.0, 37):
        cands = np.array([s * m + 360.0 * k for s in (1.0, -1.0) for k in range(-3, 4)])
        nearest = cands[np.argmin(np.abs(cands - p))]
        assert f._innovation(np.array([m]))[0] == pytest.approx(nearest - p, abs=1e-9)


def test_sweep_through_180_and_back_down_to_0_stays_on_track() -> None:
    """A triangle 0 -> 180 -> 0 at 0.9 deg/frame (the paper's Fig. 6 command), noisy and folded as the VA
    folds it. The fold-aware CV filter keeps its error near the folds small; the same filter without the fold
    (fold_angles=False) cuts the corners. (The CP model never predicts beyond a fold, so there both agree.)"""
    rng = np.random.default_rng(4)
    n = 800
    t = np.arange(n) / 30.0
    truth = 180.0 * (1.0 - np.abs(2.0 * np.mod(np.arange(n) / 400.0, 1.0) - 1.0))
    z = fold(truth + rng.normal(0.0, 4.0, n))
    aware = _run(FoldKalman(q=10.0, r=16.0, model="cv"), t, z)[:, 0]
    naive = _run(FoldKalman(q=10.0, r=16.0, model="cv", fold_angles=False), t, z)[:, 0]
    assert np.all((aware >= 0.0) & (aware <= 180.0))
    near = (truth < 15.0) | (truth > 165.0)
    near[:50] = False
    err_aware = np.mean(np.abs(aware - truth)[near])
    err_naive = np.mean(np.abs(naive - truth)[near])
    assert err_aware < 0.5 * err_naive  # measured: 1.4 vs 3.7 degrees
    cp_aware = _run(FoldKalman(q=10.0, r=16.0, model="cp"), t, z)[:, 0]
    cp_naive = _run(FoldKalman(q=10.0, r=16.0, model="cp", fold_angles=False), t, z)[:, 0]
    np.testing.assert_allclose(cp_aware, cp_naive, atol=1e-9)  # a CP prediction never leaves [0, 180]


def test_output_always_in_range_with_fold() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(500) / 30.0
    z = fold(rng.normal(0.0, 30.0, 500))
    out = _run(FoldKalman(), t, z)[:, 0]
    assert np.all((out >= 0.0) & (out <= 180.0))


def test_multichannel_equals_per_channel() -> None:
    rng = np.random.default_rng(6)
    n, k = 300, 5
    t = np.cumsum(rng.uniform(0.02, 0.05, n))
    z = fold(90.0 + 100.0 * np.sin(t[:, None] + np.arange(k)) + rng.normal(0, 5, (n, k)))
    c = rng.choice([1.0, 0.5, 0.0], (n, k), p=[0.7, 0.2, 0.1])
    c[0] = 1.0
    z = np.where(c > 0, z, np.nan)
    z[100, 2] = 5.0  # an outlier on one channel only
    params = {"q": 500.0, "r": 9.0, "gate": 3.0, "lead": 0.05, "model": "cv"}
    together = _run(FoldKalman(**params), t, z, c)
    for j in range(k):
        alone = _run(FoldKalman(**params), t, z[:, j], c[:, j])[:, 0]
        assert np.allclose(together[:, j], alone, atol=1e-9, equal_nan=True)


def test_run_equals_stepping_and_reset() -> None:
    from telearm.angles import AngleSequence

    rng = np.random.default_rng(7)
    t = np.arange(100) / 30.0
    v = 90.0 + rng.normal(0, 3, (100, 2))
    seq = AngleSequence(t, v, np.ones_like(v), ("a", "b"))
    f = FoldKalman()
    first = f.run(seq).values
    again = f.run(seq).values
    assert np.array_equal(first, again)
    assert np.allclose(first, _run(FoldKalman(), t, v))


def test_bad_parameters() -> None:
    with pytest.raises(ValueError):
        FoldKalman(r=0.0)
    with pytest.raises(ValueError):
        FoldKalman(gate=-1.0)
    with pytest.raises(ValueError):
        FoldKalman(gate_reset=0)


@pytest.mark.parametrize("model", ["cv", "cp"])
@pytest.mark.parametrize("gate", [3.0, None])
def test_steady_state_gain_matches_the_full_filter(gate: float | None, model: str) -> None:
    """The frozen gain is entered on a steady stream, left on every kind of disturbance, and changes nothing."""
    rng = np.random.default_rng(8)
    n, k = 3000, 8
    t = np.arange(n) / 30.0
    t[1500:] += 0.01 * np.arange(n - 1500) / 30.0  # the frame rate changes once
    t[2000] += 0.004  # and one frame is late
    z = fold(90.0 + 120.0 * np.sin(t[:, None] / 2.0 + np.arange(k)) + rng.normal(0, 4, (n, k)))
    c = np.ones((n, k))
    c[600:640, 3] = 0.5  # inferred for a while
    c[900:905, 1] = 0.0  # lost for a moment
    z = np.where(c > 0, z, np.nan)
    z[1200, 5] += 60.0  # an outlier
    params = {"q": 3000.0, "r": 30.0, "gate": gate, "model": model}
    fast, full = FoldKalman(**params), FoldKalman(**params, steady_state=False)
    steady = np.zeros(n, dtype=bool)
    worst = 0.0
    for i in range(n):
        a, b = fast.step(float(t[i]), z[i], c[i]), full.step(float(t[i]), z[i], c[i])
        steady[i] = fast.steady
        worst = max(worst, float(np.max(np.abs(a - b))))
        assert not full.steady
    assert worst < 1e-6
    assert steady.mean() > 0.5  # most frames take the cheap path
    assert not steady[600] and not steady[900] and not steady[2000]  # left at each disturbance
    assert steady[590] and steady[1490]


def test_constant_position_model_smooths_without_overshoot_and_lags_ramps() -> None:
    t = np.arange(300) / 30.0
    step = np.where(t < 5.0, 40.0, 120.0)
    cv = _run(FoldKalman(q=9000.0, r=18.0, model="cv", gate=None), t, step)[:, 0]
    cp = _run(FoldKalman(model="cp", q=100.0, r=18.0), t, step)[:, 0]
    assert cv.max() > 121.0  # the CV model overshoots a step
    assert cp.max() <= 120.0 + 1e-9 and cp[-1] == pytest.approx(120.0, abs=1e-6)  # cp never does
    ramp = 10.0 + 15.0 * t  # inside (0, 180): no fold
    lag_cv = ramp[200:] - _run(FoldKalman(q=9000.0, r=18.0, model="cv"), t, ramp)[200:, 0]
    lag_cp = ramp[200:] - _run(FoldKalman(model="cp", q=100.0, r=18.0), t, ramp)[200:, 0]
    assert np.max(np.abs(lag_cv)) < 1e-6 and np.min(lag_cp) > 0.5  # cv follows a ramp exactly, cp trails
    with pytest.raises(ValueError, match="model must be"):
        FoldKalman(model="ca")
    with pytest.raises(ValueError, match="lead needs model='cv'"):
        FoldKalman(model="cp", lead=0.05)


def _disturbed_stream() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """8 channels, jittered frame times, every kind of sample: outliers, a jump (gate reset), inferred, lost
    for a moment and for long, NaN with confidence 1, a wild value with confidence 0, a channel seen late."""
    rng = np.random.default_rng(11)
    n, k = 300, 8
    t = np.cumsum(rng.uniform(0.025, 0.042, n))
    z = fold(90.0 + 100.0 * np.sin(t[:, None] * 1.5 + np.arange(k)) + rng.normal(0.0, 6.0, (n, k)))
    c = np.where(rng.random((n, k)) < 0.1, 0.5, 1.0)
    wild = rng.random((n, k)) < 0.04
    z[wild] = rng.uniform(0.0, 180.0, wild.sum())
    z[150:170, 3] = 20.0
    lost = rng.random((n, k)) < 0.03
    c[lost], z[lost] = 0.0, np.nan
    c[60:90, 5], z[60:90, 5] = 0.0, np.nan
    z[200, 1] = np.nan
    c[210, 2], z[210, 2] = 0.0, 170.0
    c[:12, 7], z[:12, 7] = 0.0, np.nan
    return t, z, c


@pytest.mark.parametrize(
    ("params", "sums", "weighted"),
    [
        ({}, [30014.715509358, 29730.266158641, 26653.631148841, 24888.738779944, 23976.484989625,
              27064.45947439, 29350.645256039, 28170.074032729],
         [4406889.050736, 4541770.960697, 4093250.316789, 3820431.566341, 3524884.027008, 3901482.01439,
          4270546.218972, 4548437.786975]),
        ({"lead": 0.05, "gate": 2.5, "gate_reset": 4},
         [29999.350971736, 29507.354901965, 26509.385305913, 24591.715877408, 24070.970068663,
          27290.489025714, 29478.633406099, 28157.921110217],
         [4421804.135331, 4524039.959892, 4081372.643815, 3761371.708136, 3516452.238348, 3932871.844528,
          4297736.579579, 4568711.090937]),
        ({"model": "cp", "q": 300.0, "steady_state": False},
         [29785.339222142, 30026.667904189, 27247.933713199, 25163.692441866, 23819.607518863,
          26792.512515858, 28988.382545511, 28342.652339964],
         [4341749.793666, 4548014.470047, 4201986.422776, 3903876.528343, 3538565.360287, 3839995.933913,
          4186452.435192, 4528821.701518]),
    ],
)  # fmt: skip
def test_outputs_equal_the_unoptimised_implementation(
    params: dict[str, object], sums: list[float], weighted: list[float]
) -> None:
    """The hot path's buffers and scalar gate bookkeeping change no output: per-channel sums (plain and
    frame-weighted, NaN counted as -1) recorded from the implementation before they were introduced."""
    t, z, c = _disturbed_stream()
    # recorded with the defaults of that time, given explicitly so that new defaults leave the check intact
    old_defaults: dict[str, object] = {"q": 40000.0, "r": 140.0, "model": "cv", "gate": 3.6, "gate_reset": 8}
    out = np.nan_to_num(_run(FoldKalman(**{**old_defaults, **params}), t, z, c), nan=-1.0)  # type: ignore[arg-type]
    assert np.allclose(out.sum(0), sums, rtol=0.0, atol=1e-6)
    assert np.allclose((out * np.arange(len(t))[:, None]).sum(0), weighted, rtol=0.0, atol=1e-4)

"""The default filter (``telearm``, FoldKalman): values by hand, filterpy and the plain ``kalman`` filter on its
CV and CP models, the plain reference (reference_fold_kalman.py) on streams that take every path, and the
behaviours one by one: ramp tracking, smoothing, confidence, missing data, the gate and its reset, the fold."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from reference_fold_kalman import reference_run

from telearm.filters.fold_kalman import FoldKalman, fold
from telearm.filters.kalman import KalmanFilter


def _run(f: FoldKalman, t: np.ndarray, z: np.ndarray, c: np.ndarray | None = None) -> np.ndarray:
    z2 = z.reshape(len(t), -1)
    c2 = np.ones_like(z2) if c is None else c.reshape(z2.shape)
    return np.array([f.step(float(t[i]), z2[i], c2[i]) for i in range(len(t))])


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


def test_nan_before_a_channel_is_first_seen() -> None:
    f = FoldKalman()
    o = f.step(0.0, np.array([10.0, np.nan]), np.array([1.0, 0.0]))
    assert o[0] == 10.0 and np.isnan(o[1])
    o = f.step(1 / 30, np.array([10.0, 50.0]), np.array([1.0, 1.0]))
    assert o[1] == 50.0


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


def test_fold_function() -> None:
    x = np.array([-10.0, 0.0, 90.0, 180.0, 190.0, 370.0, 540.0])
    assert np.allclose(fold(x), [10.0, 0.0, 90.0, 180.0, 170.0, 10.0, 180.0])
    grid = np.linspace(-1000.0, 1000.0, 20001)
    folded = fold(grid)
    assert folded.min() >= 0.0 and folded.max() <= 180.0
    np.testing.assert_allclose(folded, fold(-grid), atol=1e-9)  # even
    np.testing.assert_allclose(folded, fold(grid + 360.0), atol=1e-9)  # period 360
    inside = (grid >= 0.0) & (grid <= 180.0)
    np.testing.assert_array_equal(folded[inside], grid[inside])  # the identity on the VA's range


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
    assert err_aware < 0.5 * err_naive
    cp_aware = _run(FoldKalman(q=10.0, r=16.0, model="cp"), t, z)[:, 0]
    cp_naive = _run(FoldKalman(q=10.0, r=16.0, model="cp", fold_angles=False), t, z)[:, 0]
    np.testing.assert_allclose(cp_aware, cp_naive, atol=1e-9)  # a CP prediction never leaves [0, 180]


def test_output_is_the_folded_state_ahead_by_lead() -> None:
    """Every frame's output is fold(theta + lead * rate) of the unfolded state, on a stream that crosses both
    folds (so theta leaves [0, 180]); the output is therefore in [0, 180] (fold's range: test_fold_function)."""
    rng = np.random.default_rng(5)
    t = np.arange(500) / 30.0
    truth = 90.0 + 150.0 * np.sin(t)
    z = fold(truth + rng.normal(0.0, 3.0, 500))
    f = FoldKalman(q=40000.0, r=140.0, model="cv", lead=0.1)
    unfolded = []
    for i in range(len(t)):
        out = f.step(float(t[i]), z[i : i + 1], np.ones(1))
        unfolded.append(float(f.x[0, 0]))
        assert out[0] == fold(f.x[0] + 0.1 * f.x[1])[0]
    assert min(unfolded) < 0.0 and max(unfolded) > 180.0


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


# -- values derived by hand, and the CV and CP models against independent Kalman filters ----------------------


def test_constant_position_three_steps_by_hand() -> None:
    """q = 8, r = 4, dt = 0.5 (q dt = 4), no gate, angles inside (0, 180) so the fold is the identity:
    t=0:   m=10, start: theta=10, P=r=4.
    t=0.5: P=4+4=8, S=8+4=12, K=2/3, m=16: theta=10+6*2/3=14, P=8/3.
    t=1:   P=8/3+4=20/3, confidence 0.5 so R=8, S=44/3, K=5/11, m=25: theta=14+11*5/11=19, P=40/11."""
    f = FoldKalman(q=8.0, r=4.0, model="cp", gate=None)
    out = [f.step(0.0, np.array([10.0]), np.ones(1))[0], f.step(0.5, np.array([16.0]), np.ones(1))[0],
           f.step(1.0, np.array([25.0]), np.array([0.5]))[0]]  # fmt: skip
    assert out == pytest.approx([10.0, 14.0, 19.0], abs=1e-12)
    assert f.P[0, 0] == pytest.approx(40.0 / 11.0, abs=1e-12)


@pytest.mark.parametrize(("lead", "expected"), [(0.0, 12.25), (0.5, 12.25 + 0.5 * 1.875)])
def test_constant_velocity_two_steps_by_hand(lead: float, expected: float) -> None:
    """q = 3, r = 1, p0_rate = 1, dt = 1, no gate:
    t=0: m=10, start: theta=10, rate=0, P=[[1, 0], [0, 1]].
    t=1: F P F' + Q with Q = 3 [[1/3, 1/2], [1/2, 1]]: P=[[1+1+1, 1+1.5], [2.5, 1+3]] = [[3, 2.5], [2.5, 4]];
         m=13: y=3, S=4, K=(3/4, 5/8): theta=10+9/4=12.25, rate=15/8=1.875;
         P00=3-3/4*3=3/4, P01=2.5-3/4*2.5=5/8, P11=4-5/8*2.5=39/16. Output theta + lead * rate."""
    f = FoldKalman(q=3.0, r=1.0, model="cv", gate=None, p0_rate=1.0, lead=lead)
    assert f.step(0.0, np.array([10.0]), np.ones(1))[0] == 10.0
    assert f.step(1.0, np.array([13.0]), np.ones(1))[0] == pytest.approx(expected, abs=1e-12)
    assert f.x[:, 0] == pytest.approx([12.25, 1.875], abs=1e-12)
    assert f.P[:, 0] == pytest.approx([0.75, 0.625, 39.0 / 16.0], abs=1e-12)


def _inside_the_fold(seed: int, k: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Angles well inside (0, 180) (so the fold is the identity), jittered frame times, inferred and missing
    samples, no gap near max_gap."""
    rng = np.random.default_rng(seed)
    n = 400
    t = np.cumsum(rng.uniform(0.02, 0.05, n))
    z = 90.0 + 35.0 * np.sin(t[:, None] * rng.uniform(0.5, 2.0, k)) + rng.normal(0.0, 3.0, (n, k))
    c = rng.choice([1.0, 0.5, 0.0], (n, k), p=[0.75, 0.2, 0.05])
    c[0] = 1.0
    return t, np.where(c > 0, z, np.nan), c


def _filterpy_run(model: str, t: np.ndarray, z: np.ndarray, c: np.ndarray, q: float, r: float, p0_rate: float):  # type: ignore[no-untyped-def]
    """One channel through filterpy's KalmanFilter with the textbook F and Q written out here: CV
    F = [[1, dt], [0, 1]], Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]; CP F = [[1]], Q = [[q dt]]; R = r / c."""
    kf = pytest.importorskip("filterpy.kalman").KalmanFilter(dim_x=2 if model == "cv" else 1, dim_z=1)
    kf.H = np.array([[1.0, 0.0]]) if model == "cv" else np.array([[1.0]])
    xs, ps = [], []
    started = False
    for i in range(len(t)):
        if started:
            dt = float(t[i] - t[i - 1])
            if model == "cv":
                f = np.array([[1.0, dt], [0.0, 1.0]])
                qm = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
            else:
                f, qm = np.array([[1.0]]), np.array([[q * dt]])
            kf.predict(F=f, Q=qm)
        if c[i] > 0:
            if not started:
                kf.x = np.array([[z[i]], [0.0]]) if model == "cv" else np.array([[z[i]]])
                kf.P = np.diag([r / c[i], p0_rate]) if model == "cv" else np.array([[r / c[i]]])
                started = True
            else:
                kf.update(z[i], R=r / c[i])
        xs.append(kf.x[:, 0].copy())
        ps.append(kf.P.copy())
    return np.array(xs), np.array(ps)


@pytest.mark.parametrize("model", ["cv", "cp"])
def test_agrees_with_filterpy(model: str) -> None:
    """Gate off, no fold crossing, max_gap longer than any gap: the textbook Kalman filter, state and covariance
    to 1e-9 (the full filter), and outputs to 1e-6 with the frozen steady-state gain."""
    t, z, c = _inside_the_fold(21)
    q, r, p0 = (3000.0, 30.0, 1.0e4) if model == "cv" else (300.0, 30.0, 1.0e4)
    params = {"q": q, "r": r, "model": model, "gate": None, "max_gap": 10.0, "p0_rate": p0}
    full, fast = FoldKalman(**params, steady_state=False), FoldKalman(**params)
    xs = np.zeros((len(t), 3, 2))
    ps = np.zeros((len(t), 3, 3))
    outs = np.zeros((len(t), 3))
    for i in range(len(t)):
        full.step(float(t[i]), z[i], c[i])
        xs[i], ps[i] = full.x.T, full.P.T
        outs[i] = fast.step(float(t[i]), z[i], c[i])
    for j in range(3):
        x_ref, p_ref = _filterpy_run(model, t, z[:, j], c[:, j], q, r, p0)
        n = x_ref.shape[1]
        np.testing.assert_allclose(xs[:, j, :n], x_ref, rtol=0, atol=1e-9)
        p_flat = p_ref[:, 0, 0:n] if n == 1 else np.stack([p_ref[:, 0, 0], p_ref[:, 0, 1], p_ref[:, 1, 1]], 1)
        np.testing.assert_allclose(ps[:, j, : p_flat.shape[1]], p_flat, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(outs[:, j], x_ref[:, 0], rtol=0, atol=1e-6)


def test_constant_velocity_equals_the_plain_kalman_filter() -> None:
    """The project's ``kalman`` filter (CV, gate off) is the same textbook filter with the same start."""
    t, z, c = _inside_the_fold(22, k=4)
    ours = _run(FoldKalman(q=3000.0, r=30.0, model="cv", gate=None, max_gap=10.0, steady_state=False), t, z, c)
    plain = _run(KalmanFilter(model="cv", q=3000.0, r=30.0, p0_rate=1.0e4), t, z, c)  # type: ignore[arg-type]
    np.testing.assert_allclose(ours, plain, rtol=0, atol=1e-9)


# -- the gate's reset and the confidence at a start and at a restart -----------------------------------------


def _jump(n_gated: int, interrupt: int | None = None) -> np.ndarray:
    """60 degrees for 20 frames, then 120 for ``n_gated`` frames (frame ``interrupt`` back at 60), then 60."""
    z = np.full(40, 60.0)
    z[20 : 20 + n_gated] = 120.0
    if interrupt is not None:
        z[interrupt] = 60.0
    return z


@pytest.mark.parametrize("gate_reset", [1, 2, 4, 7])
def test_the_restart_comes_on_the_gate_reset_th_gated_sample_at_the_measurement(gate_reset: int) -> None:
    """CP, q = 10, r = 4, gate 3 at 30 Hz: a jump of 60 degrees is far outside the gate. Frames 20 ..
    20 + gate_reset - 2 are gated (the output moves by a few degrees at most), frame 20 + gate_reset - 1 is
    the gate_reset-th gated sample in a row: the channel restarts there, exactly at the measurement, 120."""
    t = np.arange(40) / 30.0
    out = _run(FoldKalman(q=10.0, r=4.0, gate=3.0, gate_reset=gate_reset), t, _jump(20))[:, 0]
    restart = 20 + gate_reset - 1
    assert np.all(out[:20] == 60.0)
    assert np.all((out[20:restart] > 60.0) & (out[20:restart] < 65.0))
    assert np.all(out[restart:] == 120.0)


def test_an_in_gate_sample_starts_the_count_of_gated_samples_again() -> None:
    """gate_reset 4: three gated samples, one within the gate, three gated again: no restart; a fourth gated
    sample in a row restarts."""
    t = np.arange(40) / 30.0
    f = FoldKalman(q=10.0, r=4.0, gate=3.0, gate_reset=4)
    three_one_three = _run(f, t, _jump(7, interrupt=23))[:, 0]
    assert np.all(three_one_three < 65.0)
    out = _run(FoldKalman(q=10.0, r=4.0, gate=3.0, gate_reset=4), t, _jump(8, interrupt=23))[:, 0]
    assert np.all(out[:27] < 65.0) and out[27] == 120.0


@pytest.mark.parametrize("other", ["seen late", "lost", "none"])
def test_isolated_outliers_never_restart_a_channel_whatever_the_others_do(other: str) -> None:
    """Channel 0 has an outlier every third frame (never two in a row) and gate_reset 4: it never restarts,
    alone or beside a channel not yet seen or lost on those frames (the frames in between then take the
    masked path, which must end a run of gated samples just as the every-channel path does)."""
    n = 40
    t = np.arange(n) / 30.0
    z = np.full((n, 2), 90.0)
    z[:, 1] = 2.0
    c = np.ones((n, 2))
    outliers = [5, 8, 11, 14, 17]
    z[outliers, 0] = 170.0
    if other == "seen late":
        c[:30, 1], z[:30, 1] = 0.0, np.nan
    elif other == "lost":
        c[4:20, 1], z[4:20, 1] = 0.0, np.nan
    together = _run(FoldKalman(q=10.0, r=4.0, gate=3.0, gate_reset=4), t, z, c)[:, 0]
    alone = _run(FoldKalman(q=10.0, r=4.0, gate=3.0, gate_reset=4), t, z[:, 0])[:, 0]
    assert np.all(np.abs(alone - 90.0) < 1.0)
    np.testing.assert_array_equal(together, alone)


def test_the_start_takes_the_measurement_confidence() -> None:
    """q = 30, r = 4, dt = 0.1 (q dt = 3), no gate. Started at confidence 0.5: P = r / 0.5 = 8; next frame P = 11,
    K = 11 / (11 + 4) on m = 56: 50 + 6 * 11/15 = 54.4. Started at confidence 1: P = 4 -> 7, K = 7/11."""
    for c0, expected in ((0.5, 50.0 + 6.0 * 11.0 / 15.0), (1.0, 50.0 + 6.0 * 7.0 / 11.0)):
        f = FoldKalman(q=30.0, r=4.0, gate=None)
        assert f.step(0.0, np.array([50.0]), np.array([c0]))[0] == 50.0
        assert f.step(0.1, np.array([56.0]), np.ones(1))[0] == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(("c_restart", "p_after"), [(0.5, 4.0), (1.0, 2.0)])
def test_the_restart_takes_the_measurement_confidence(c_restart: float, p_after: float) -> None:
    """q = 30, r = 4, dt = 0.1, gate 3, gate_reset 2. Frames 2 and 3 jump from 50 to 150 (gated twice): frame 3
    restarts at 150 with R = r / c, and takes that sample in (innovation 0), so P = R / 2: 4 at confidence
    0.5, 2 at 1. Frame 4 (m = 156, confidence 1): P = P + 3, K = P / (P + 4), output 150 + 6 K."""
    f = FoldKalman(q=30.0, r=4.0, gate=3.0, gate_reset=2)
    for i, (m, c) in enumerate([(50.0, 1.0), (50.0, 1.0), (150.0, 1.0)]):
        f.step(0.1 * i, np.array([m]), np.array([c]))
    assert f.step(0.3, np.array([150.0]), np.array([c_restart]))[0] == 150.0
    assert f.P[0, 0] == pytest.approx(p_after, abs=1e-12)
    k = (p_after + 3.0) / (p_after + 3.0 + 4.0)
    assert f.step(0.4, np.array([156.0]), np.ones(1))[0] == pytest.approx(150.0 + 6.0 * k, abs=1e-12)


# -- the plain reference, on streams that take every path ----------------------------------------------------


def _every_path_stream() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """8 channels at 30 Hz (so the steady-state gain is frozen for long runs), angles crossing 0 and 180, and
    every kind of sample: a channel seen late; isolated outliers; real jumps (gate resets) with every channel
    measured and with another channel missing; a start and restarts on inferred samples; an inferred run; a
    short loss and one longer than max_gap; NaN with confidence 1; a wild value with confidence 0; a repeated
    timestamp, one from the past, a late frame, a change of frame rate."""
    rng = np.random.default_rng(12)
    n, k = 1200, 8
    t = np.arange(n) / 30.0
    t[800:] += 0.01 * np.arange(n - 800) / 30.0
    t[650] = t[649]
    t[660] = t[658]  # a frame stamped in the past: taken in, nothing predicted
    t[700] += 0.004
    z = fold(90.0 + 130.0 * np.sin(t[:, None] / 3.0 + np.arange(k)) + rng.normal(0.0, 3.0, (n, k)))
    c = np.ones((n, k))
    c[:40, 7] = 0.0
    c[300:340, 3] = 0.5
    c[400:405, 1] = 0.0
    c[450:480, 6] = 0.0
    for i, j in ((100, 0), (101, 5), (230, 2), (560, 1), (561, 1), (1000, 4)):  # outliers, alone or in pairs
        z[i, j] = 5.0 if z[i, j] > 90.0 else 175.0
    z[170:182, 2] = 180.0  # a real jump (from near 0) with every channel measured
    z[455:467, 4] = 0.0  # and one (from near 140) while channel 6 is lost
    c[40:50, 7] = c[170:182, 2] = c[455:467, 4] = 0.5  # starts and restarts on inferred samples
    z[520, 5] = np.nan
    z[c == 0] = np.nan
    c[530, 0], z[530, 0] = 0.0, 170.0
    return t, z, c


#: parameter sets, and the paths each must take on _every_path_stream (all take starts, holds after max_gap and,
#: unless steady_state is off, the frozen gain; the defaults' loose gate follows these jumps before 4 frames)
REFERENCE_CASES: list[tuple[dict[str, object], set[str]]] = [
    ({}, {"gated"}),
    ({"steady_state": False}, {"gated"}),
    ({"model": "cv", "q": 40000.0, "r": 140.0, "gate": 3.6, "gate_reset": 8}, {"gated"}),
    ({"model": "cv", "q": 40000.0, "r": 140.0, "lead": 0.05, "gate": 2.5, "gate_reset": 4}, {"gated", "restart"}),
    ({"model": "cp", "q": 300.0, "r": 30.0, "gate": 2.0, "gate_reset": 2, "steady_state": False},
     {"gated", "restart"}),
    ({"model": "cv", "q": 3000.0, "r": 30.0, "gate": None, "max_gap": 0.2}, set()),
    ({"model": "cv", "q": 3000.0, "r": 30.0, "fold_angles": False, "gate": 3.0}, {"gated", "restart"}),
    ({"adapt_frames": 30}, {"gated"}),
    ({"model": "cp", "q": 300.0, "r": 30.0, "gate": 2.0, "gate_reset": 2, "adapt_frames": 10,
      "adapt_bounds": (0.05, 20.0)}, {"gated", "restart"}),
    ({"model": "cv", "q": 3000.0, "r": 30.0, "gate": None, "adapt_frames": 50}, set()),
]


@pytest.mark.parametrize(
    ("params", "paths"), REFERENCE_CASES, ids=[",".join(f"{k}={v}" for k, v in p.items()) or "defaults"
                                               for p, _ in REFERENCE_CASES]
)  # fmt: skip
def test_outputs_equal_the_plain_reference(params: dict[str, object], paths: set[str]) -> None:
    """The buffers, the fast path, the scalar gate bookkeeping and the frozen gain change no output: to 1e-9 of
    the plain reference with the full filter, to 1e-6 with the frozen gain, on a stream that takes the paths
    (counted by the reference) and freezes the gain for a quarter of the frames at least."""
    t, z, c = _every_path_stream()
    f = FoldKalman(**params)  # type: ignore[arg-type]
    out = np.zeros_like(z)
    steady = 0
    for i in range(len(t)):
        out[i] = f.step(float(t[i]), z[i], c[i])
        steady += f.steady
    ref, counts = reference_run(t, z, c, **{k: v for k, v in params.items() if k != "steady_state"})
    np.testing.assert_array_equal(np.isnan(out), np.isnan(ref))
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-6 if f.steady_state else 1e-9, equal_nan=True)
    assert counts["start"] >= 8 and counts["hold"] > 0
    assert all(counts[p] > 0 for p in paths), counts
    assert steady > len(t) // 4 if f.steady_state else steady == 0


def _walk_plus_noise(q: float, r: float, n: int, k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A random walk of ``q`` deg^2/s at 30 Hz plus white measurement noise of variance ``r``: exactly the CP
    model, so the right ``r`` is known."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / 30.0
    walk = np.cumsum(rng.normal(0.0, np.sqrt(q / 30.0), (n, k)), axis=0)
    return t, 90.0 + walk + rng.normal(0.0, np.sqrt(r), (n, k))


@pytest.mark.parametrize("r_true", [0.5, 9.0, 200.0])
@pytest.mark.parametrize("gate", [2.2, None])
def test_the_noise_estimate_converges_to_the_true_variance(r_true: float, gate: float | None) -> None:
    """From a start 20 times too low or too high, the estimate's mean over the last 4000 of 5000 frames is
    within 5 % of the noise variance (the gate's clipping corrected) over 4 channels, 15 % on each (the
    noise is 0.5 to 200 times the walk's step variance: the smaller, the less the innovations tell)."""
    t, z = _walk_plus_noise(q=30.0, r=r_true, n=5000, k=4, seed=3)
    for start in (r_true / 20.0, r_true * 20.0):
        f = FoldKalman(q=30.0, r=start, gate=gate, fold_angles=False, adapt_frames=100, adapt_bounds=(1e-3, 1e3))
        est = np.array([(f.step(float(t[i]), z[i], np.ones(4)), f.r_estimate)[1] for i in range(len(t))])
        np.testing.assert_allclose(est[1000:].mean(), r_true, rtol=0.05)
        np.testing.assert_allclose(est[1000:].mean(axis=0), r_true, rtol=0.15)


def test_without_the_gate_correction_the_clipped_estimate_would_be_low() -> None:
    """kappa: clipping a unit normal's square at 2.2^2 leaves 0.951 of its mean (numerically, 1e6 draws)."""
    from telearm.filters.fold_kalman import clipped_unit_variance

    z = np.random.default_rng(0).standard_normal(1_000_000)
    assert clipped_unit_variance(2.2) == pytest.approx(np.minimum(z * z, 2.2**2).mean(), rel=3e-3)
    assert clipped_unit_variance(2.2) == pytest.approx(0.9507, abs=1e-4)
    assert clipped_unit_variance(None) == 1.0


def test_the_noise_estimate_stays_within_its_bounds() -> None:
    """Noise far above ``hi r`` puts the estimate on ``hi r``; a noiseless channel on ``lo r``; never beyond."""
    t, z = _walk_plus_noise(q=30.0, r=400.0, n=1500, k=1, seed=4)
    quiet = 90.0 + 0.0 * z
    f = FoldKalman(q=30.0, r=4.0, fold_angles=False, adapt_frames=20, adapt_bounds=(0.5, 10.0))
    g = FoldKalman(q=30.0, r=4.0, fold_angles=False, adapt_frames=20, adapt_bounds=(0.5, 10.0))
    seen_f, seen_g = [], []
    for i in range(len(t)):
        f.step(float(t[i]), z[i], np.ones(1))
        g.step(float(t[i]), quiet[i], np.ones(1))
        seen_f.append(f.r_estimate[0])
        seen_g.append(g.r_estimate[0])
    assert min(seen_f) >= 2.0 and max(seen_f) <= 40.0 and seen_f[-1] == 40.0
    assert min(seen_g) >= 2.0 and max(seen_g) <= 40.0 and seen_g[-1] == 2.0


def test_a_gross_error_moves_the_estimate_by_a_bounded_step() -> None:
    """One sample 10^4 standard deviations off moves r by at most c (gate^2 S / kappa - S) / N."""
    t, z = _walk_plus_noise(q=30.0, r=9.0, n=400, k=1, seed=5)
    f = FoldKalman(q=30.0, r=9.0, fold_angles=False, adapt_frames=50)
    for i in range(399):
        f.step(float(t[i]), z[i], np.ones(1))
    before, s = f.r_estimate[0], f.P[0, 0] + 30.0 / 30.0 + f.r_estimate[0]  # prior P00 (after predict) + r
    f.step(float(t[399]), z[399] + 3.0e4, np.ones(1))
    from telearm.filters.fold_kalman import clipped_unit_variance

    step = (2.2**2 * s / clipped_unit_variance(2.2) - s) / 50
    assert 0.0 < f.r_estimate[0] - before == pytest.approx(step, rel=1e-9)


def test_a_restart_keeps_the_noise_estimate_and_reset_forgets_it() -> None:
    """The noise is the sensor's: a channel restarted by a real jump keeps its estimate (and starts with
    P00 = r_estimate / 2); ``reset`` starts again at ``r``; with ``adapt_frames`` 0 it is ``r`` throughout."""
    t, z = _walk_plus_noise(q=30.0, r=1.0, n=900, k=1, seed=6)
    z[600:] += 500.0  # a real jump: gate_reset gated samples, then a restart
    f = FoldKalman(q=30.0, r=25.0, fold_angles=False, adapt_frames=30, gate_reset=4)
    est = np.array([(f.step(float(t[i]), z[i], np.ones(1)), f.r_estimate[0])[1] for i in range(len(t))])
    assert est[599] < 2.0  # learned: far below the 25 it started at
    # the restart frame (603, the 4th gated sample) starts at the frame's estimate: P00 = R / 2 after its update
    assert f.P[0, 0] != 0.0
    assert est[603] < 5.0 and est[620] < 3.0  # the three gated steps before it are bounded; not back to 25
    f.reset()
    f.step(0.0, np.array([90.0]), np.ones(1))
    assert f.r_estimate[0] == 25.0
    fixed = FoldKalman(q=30.0, r=25.0, fold_angles=False)
    for i in range(100):
        fixed.step(float(t[i]), z[i], np.ones(1))
    assert fixed.r_estimate[0] == 25.0


def test_adapting_turns_the_frozen_gain_off_and_checks_its_parameters() -> None:
    assert not FoldKalman(adapt_frames=10).steady_state
    assert FoldKalman().steady_state
    for bad in ({"adapt_frames": -1}, {"adapt_bounds": (0.0, 10.0)}, {"adapt_bounds": (2.0, 10.0)},
                {"adapt_bounds": (0.1, 0.5)}, {"adapt_bounds": (0.1, float("inf"))}):  # fmt: skip
        with pytest.raises(ValueError, match="adapt"):
            FoldKalman(**bad)


@pytest.mark.parametrize(
    "params",
    [p for p, _ in REFERENCE_CASES]
    + [{"fold_angles": False}, {"gate": None}, {"q": 300.0, "r": 30.0, "gate": 2.0}],
    ids=lambda p: ",".join(f"{k}={v}" for k, v in p.items()) or "defaults",
)
@pytest.mark.parametrize("jitter", [False, True], ids=["steady-clock", "jittered-clock"])
def test_run_is_step_frame_by_frame_to_the_bit(
    params: dict[str, object], jitter: bool, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``run`` (the batch: the CP model's common frames on floats) gives ``step``'s values bit for bit on the
    stream that takes every path, taken in chunks with borders anywhere (in a gated run, in a loss), and the
    float path takes most CP frames (else this would test nothing)."""
    from telearm.angles import AngleSequence

    t, z, c = _every_path_stream()
    if jitter:  # timestamps rounded to the microsecond, as recordings write them: a new interval every frame
        t = np.round(t + np.random.default_rng(8).uniform(-2e-3, 2e-3, len(t)), 6)
        t[650] = t[649]
    f = FoldKalman(**params)  # type: ignore[arg-type]
    want = np.array([f.step(float(t[i]), z[i], c[i]) for i in range(len(t))])
    taken = [0]
    fast = FoldKalman._run_floats

    def counted(self: FoldKalman, start: int, *args: object) -> int:
        end = fast(self, start, *args)  # type: ignore[arg-type]
        taken[0] += end - start
        return end

    monkeypatch.setattr(FoldKalman, "_run_floats", counted)
    g = FoldKalman(**params)  # type: ignore[arg-type]
    cuts = np.random.default_rng(7).integers(1, len(t), 9).tolist()
    borders = sorted({0, 101, 175, 456, 651, 700, len(t), *cuts})
    seqs = [AngleSequence(t[a:b], z[a:b], c[a:b], tuple("abcdefgh")) for a, b in itertools.pairwise(borders)]
    got = np.concatenate([g.run(s, fresh=k == 0).values for k, s in enumerate(seqs)])
    np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))
    cp_fixed = params.get("model", "cp") == "cp" and not params.get("adapt_frames")
    assert taken[0] > len(t) // 2 if cp_fixed else taken[0] == 0

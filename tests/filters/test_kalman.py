"""Kalman filter: agreement with filterpy, tracking, gating, adaptive r, lead, missing samples."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from reference_kalman import reference_run

from telearm.filters.kalman import KalmanFilter, transition


def _filterpy_run(model: str, t, z, c, q: float, r: float):  # type: ignore[no-untyped-def]
    fkf = pytest.importorskip("filterpy.kalman").KalmanFilter
    n = 2 if model == "cv" else 3
    kf = fkf(dim_x=n, dim_z=1)
    kf.H = np.zeros((1, n))
    kf.H[0, 0] = 1.0
    xs, ps = [], []
    for i in range(len(t)):
        if i == 0:
            kf.x = np.zeros((n, 1))
            kf.x[0, 0] = z[0]
            kf.P = np.diag([r / c[0], 1.0e4, 1.0e6][:n])
        else:
            f, qm = transition(model, t[i] - t[i - 1], q)
            kf.predict(F=f, Q=qm)
            kf.update(z[i], R=r / c[i])
        xs.append(kf.x[:, 0].copy())
        ps.append(kf.P.copy())
    return np.array(xs), np.array(ps)


@pytest.mark.parametrize("model", ["cv", "ca"])
def test_agrees_with_filterpy(model: str) -> None:
    """Same F, Q(dt), H, R = r / confidence, same prior: same states to 1e-9 (variable dt, mixed
    confidence, four channels stepped together against four separate filterpy filters)."""
    rng = np.random.default_rng(11)
    n_t, k, q, r = 400, 4, 800.0, 3.0
    t = np.cumsum(rng.uniform(0.02, 0.06, n_t))
    z = 20 * np.sin(t)[:, None] + 5 * t[:, None] + rng.normal(0, 2, (n_t, k))
    c = rng.choice([1.0, 0.5], (n_t, k))
    f = KalmanFilter(model=model, q=q, r=r)
    ours_x = np.zeros((n_t, k, 2 if model == "cv" else 3))
    ours_p = []
    for i in range(n_t):
        f.step(float(t[i]), z[i], c[i])
        ours_x[i] = f.x
        ours_p.append(f.P.copy())
    ours_p_arr = np.array(ours_p)
    for j in range(k):
        xs, ps = _filterpy_run(model, t, z[:, j], c[:, j], q, r)
        assert np.abs(ours_x[:, j] - xs).max() < 1e-9
        scale = np.maximum(np.abs(ps), 1.0)
        assert (np.abs(ours_p_arr[:, j] - ps) / scale).max() < 1e-9


def test_cv_tracks_a_ramp_with_zero_steady_state_error() -> None:
    f = KalmanFilter(model="cv", q=100.0, r=4.0)
    t = np.arange(300) / 30.0
    z = 5.0 + 40.0 * t
    out = np.array([f.step(float(ti), np.array([zi]), np.ones(1))[0] for ti, zi in zip(t, z, strict=True)])
    assert abs(out[-1] - z[-1]) < 1e-6
    assert np.abs(out[200:] - z[200:]).max() < 1e-6
    # whereas a plain exponential smoother of similar bandwidth lags a ramp by a constant
    assert abs(f.x[0, 1] - 40.0) < 1e-6


def test_ca_tracks_a_parabola_with_zero_steady_state_error() -> None:
    f = KalmanFilter(model="ca", q=100.0, r=4.0)
    t = np.arange(400) / 30.0
    z = 2.0 + 3.0 * t + 4.0 * t * t
    out = np.array([f.step(float(ti), np.array([zi]), np.ones(1))[0] for ti, zi in zip(t, z, strict=True)])
    assert np.abs(out[300:] - z[300:]).max() < 1e-6


def _noisy_constant(n: int, seed: int) -> np.ndarray:
    return 30.0 + np.random.default_rng(seed).normal(0, 1.0, n)


def test_gate_rejects_a_single_large_outlier() -> None:
    z = _noisy_constant(120, 5)
    z[80] += 60.0
    t = np.arange(120) / 30.0
    gated = KalmanFilter(q=50.0, r=1.0, gate=3.0)
    plain = KalmanFilter(q=50.0, r=1.0)
    g_out, p_out, flags = [], [], []
    for ti, zi in zip(t, z, strict=True):
        g_out.append(gated.step(float(ti), np.array([zi]), np.ones(1))[0])
        flags.append(bool(gated.rejected[0]))
        p_out.append(plain.step(float(ti), np.array([zi]), np.ones(1))[0])
    assert flags[80] and sum(flags) == 1
    assert abs(g_out[80] - 30.0) < 1.5  # the gated filter did not move
    assert abs(p_out[80] - 30.0) > 5.0  # the ungated one jumped


def test_gate_inflate_limits_the_outlier_effect() -> None:
    z = _noisy_constant(120, 5)
    z[80] += 60.0
    t = np.arange(120) / 30.0
    f = KalmanFilter(q=50.0, r=1.0, gate=3.0, gate_mode="inflate")
    plain = KalmanFilter(q=50.0, r=1.0)
    for ti, zi in zip(t[:81], z[:81], strict=True):
        out = f.step(float(ti), np.array([zi]), np.ones(1))[0]
        ref = plain.step(float(ti), np.array([zi]), np.ones(1))[0]
    assert abs(out - 30.0) < abs(ref - 30.0) / 3


def test_gate_restarts_after_a_real_jump() -> None:
    """A jump that persists (tracking re-acquired elsewhere) is accepted after gate_reset rejections."""
    z = _noisy_constant(200, 6)
    z[100:] += 40.0
    t = np.arange(200) / 30.0
    f = KalmanFilter(q=50.0, r=1.0, gate=3.0, gate_reset=4)
    out = np.array([f.step(float(ti), np.array([zi]), np.ones(1))[0] for ti, zi in zip(t, z, strict=True)])
    assert abs(out[101] - 30.0) < 2.0  # rejected at first
    assert np.abs(out[110:] - 70.0).max() < 3.0  # then followed


def test_adaptive_r_converges_to_the_true_noise_variance() -> None:
    """White noise of sigma 2 (variance 4) on a slow sine, r started 8x too small: the windowed
    covariance-matching estimate, averaged over the last 2000 of 4000 steps, is within 15 % of 4."""
    rng = np.random.default_rng(0)
    n_t, k, sigma = 4000, 4, 2.0
    t = np.arange(n_t) / 30.0
    z = (10 + 5 * np.sin(0.5 * t))[:, None] + rng.normal(0, sigma, (n_t, k))
    f = KalmanFilter(q=50.0, r=0.5, adapt_window=500)
    hist = np.zeros((n_t, k))
    for i in range(n_t):
        f.step(float(t[i]), z[i], np.ones(k))
        hist[i] = f.r_est
    mean = hist[2000:].mean(axis=0)
    assert np.all(np.abs(mean / sigma**2 - 1.0) < 0.15), mean
    assert np.all(hist[20] < 2.0 * sigma**2)  # (sanity: it started from the low value's side)


def test_lead_cancels_sensor_latency_on_a_ramp() -> None:
    """Measurements arrive 0.1 s late; lead=0.1 brings the output onto the true present value."""
    latency, rate = 0.1, 40.0
    t = np.arange(300) / 30.0
    true = rate * t
    z = rate * (t - latency)
    plain = KalmanFilter(q=100.0, r=1.0)
    led = KalmanFilter(q=100.0, r=1.0, lead=latency)
    e_plain = e_led = 0.0
    for i, ti in enumerate(t):
        a = plain.step(float(ti), z[i : i + 1], np.ones(1))[0]
        b = led.step(float(ti), z[i : i + 1], np.ones(1))[0]
        if i >= 200:
            e_plain = max(e_plain, abs(a - true[i]))
            e_led = max(e_led, abs(b - true[i]))
    assert e_plain == pytest.approx(rate * latency, rel=1e-6)
    assert e_led < 1e-6


def test_confidence_zero_is_not_ingested() -> None:
    """A wild value flagged confidence 0 changes nothing: the state equals skipping the sample entirely
    (the CV model's exact discretisation composes: F(a)F(b) = F(a+b), FQ(a)F' + Q(b) = Q(a+b))."""
    rng = np.random.default_rng(2)
    t = np.arange(50) / 30.0
    z = rng.normal(0, 1, 50) + 10 * t
    a = KalmanFilter(q=300.0, r=1.0)
    b = KalmanFilter(q=300.0, r=1.0)
    for i in range(50):
        if i == 30:
            out = a.step(float(t[i]), np.array([1e6]), np.zeros(1))
            assert np.isfinite(out).all()
            continue
        a.step(float(t[i]), z[i : i + 1], np.ones(1))
        b.step(float(t[i]), z[i : i + 1], np.ones(1))
    assert np.allclose(a.x, b.x, rtol=0, atol=1e-9)
    assert np.allclose(a.P, b.P, rtol=1e-9, atol=1e-9)


def test_missing_samples_output_the_prediction() -> None:
    f = KalmanFilter(q=1.0, r=0.01)
    t = np.arange(100) / 30.0
    for ti in t:
        f.step(float(ti), np.array([20.0 * ti]), np.ones(1))
    pred = f.step(float(t[-1] + 0.1), np.array([np.nan]), np.zeros(1))[0]
    assert pred == pytest.approx(20.0 * (t[-1] + 0.1), abs=1e-3)


def test_confidence_scales_measurement_noise() -> None:
    """An inferred (0.5) sample moves the estimate less than a tracked one."""
    moves = []
    for conf in (1.0, 0.5):
        f = KalmanFilter(q=10.0, r=1.0)
        for i in range(30):
            f.step(i / 30.0, np.array([0.0]), np.ones(1))
        moves.append(f.step(1.0, np.array([5.0]), np.array([conf]))[0])
    assert 0 < moves[1] < moves[0]


def test_bad_parameters() -> None:
    with pytest.raises(ValueError):
        KalmanFilter(model="cj")
    with pytest.raises(ValueError):
        KalmanFilter(gate_mode="clip")


def _hard_stream(seed: int = 11) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three channels over 160 frames: variable dt with a repeated and a backward timestamp, confidences of 1
    and 0.5, missing samples, single spikes, a lasting 45-degree jump on channel 0 (frames 90-119) that a gate
    first rejects and then must accept, and channel 2 starting only after that (so a restart happens while a
    channel is still unseen)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.02, 0.05, 160))
    t[70] = t[69]
    t[71] = t[69] - 0.01
    v = 20.0 * np.sin(t[:, None] * np.array([1.0, 1.7, 0.6])) + rng.normal(0.0, 1.0, (160, 3))
    v[90:120, 0] += 45.0
    v[[40, 41, 130], 1] += 30.0
    c = rng.choice([1.0, 0.5], (160, 3), p=[0.75, 0.25])
    lost = rng.random((160, 3)) < 0.08
    lost[:105, 2] = True
    lost[100, 0] = True
    v[lost] = np.nan
    c[lost] = 0.0
    return t, v, c


KALMAN_CASES: list[tuple[dict[str, Any], set[str]]] = [
    ({}, set()),
    ({"model": "ca", "q": 800.0, "r": 2.0, "lead": 0.05, "p0_rate": 50.0, "p0_accel": 400.0}, set()),
    ({"q": 300.0, "r": 1.5, "gate": 2.5, "gate_reset": 3}, {"rejected", "restart"}),
    ({"q": 300.0, "r": 1.5, "gate": 2.0, "gate_mode": "inflate", "lead": -0.02}, {"inflated"}),
    ({"model": "ca", "q": 900.0, "r": 0.3, "adapt_window": 12, "r_min": 0.8, "gate": 3.0, "gate_reset": 2},
     {"adapted", "rejected", "restart"}),
    ({"q": 200.0, "r": 0.05, "adapt_window": 25}, {"adapted"}),
    ({"q": 50.0, "lead": 1.0}, set()),
]  # fmt: skip


@pytest.mark.parametrize(("params", "paths"), KALMAN_CASES, ids=[str(i) for i in range(len(KALMAN_CASES))])
def test_every_frame_equals_the_plain_reference(params: dict[str, Any], paths: set[str]) -> None:
    """The whole output, and the adapted r, against tests/filters/reference_kalman.py (the docstring's
    equations, one channel at a time), on a stream that takes every path the parameters switch on."""
    t, v, c = _hard_stream()
    want, counts = reference_run(t, v, c, **params)
    assert paths <= {p for p, n in counts.items() if n > 0}, counts
    f = KalmanFilter(**params)
    got = np.array([f.step(float(t[i]), v[i], c[i]) for i in range(len(t))])
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9, equal_nan=True)


def test_defaults_are_the_documented_starting_points() -> None:
    f = KalmanFilter()
    got = (f.model, f.q, f.r, f.gate, f.gate_mode, f.gate_reset, f.adapt_window, f.r_min, f.lead, f.p0_rate,
           f.p0_accel)  # fmt: skip
    assert got == ("cv", 5000.0, 4.0, None, "reject", 5, 0, 1e-3, 0.0, 1.0e4, 1.0e6)


def test_each_bad_parameter_is_refused_with_its_bound() -> None:
    cases: list[tuple[dict[str, Any], str]] = [
        ({"model": "cj"}, r"^model must be one of \('cv', 'ca'\), got 'cj'$"),
        ({"q": -1.0}, r"^q must be >= 0 and r > 0$"),
        ({"r": 0.0}, r"^q must be >= 0 and r > 0$"),
        ({"gate": 0.0}, r"^gate must be > 0 \(standard deviations\) or None$"),
        ({"gate_mode": "clip"}, r"^gate_mode must be 'reject' or 'inflate'$"),
        ({"adapt_window": -1}, r"^adapt_window must be >= 0 and gate_reset >= 1$"),
        ({"gate_reset": 0}, r"^adapt_window must be >= 0 and gate_reset >= 1$"),
    ]
    for params, message in cases:
        with pytest.raises(ValueError, match=message):
            KalmanFilter(**params)
    with pytest.raises(ValueError, match=r"^model must be one of \('cv', 'ca'\), got 'cj'$"):
        transition("cj", 0.1, 1.0)
    f = KalmanFilter(q=0.0, r=0.1, gate=0.5, gate_reset=1)  # the bounds themselves are legal
    assert (f.q, f.gate, f.gate_reset) == (0.0, 0.5, 1)


def test_a_first_step_of_exactly_one_second_is_predicted() -> None:
    """The transition is cached by step length: the first step, whatever its length, must fill it."""
    t = np.array([0.0, 1.0, 2.0, 2.5])
    v = np.array([[0.0], [10.0], [20.0], [25.0]])
    c = np.ones((4, 1))
    want, _ = reference_run(t, v, c, q=10.0, r=1.0)
    f = KalmanFilter(q=10.0, r=1.0)
    got = np.array([f.step(float(t[i]), v[i], c[i]) for i in range(4)])
    assert np.allclose(got, want, rtol=1e-12, atol=1e-12)

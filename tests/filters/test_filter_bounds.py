"""Edges of the Holt and Kalman filters the main suites leave out: the bounds themselves, the default preset
by name or by None, a window of one, and the deviation clamp on a 3-D move off the first axis."""

from __future__ import annotations

import numpy as np
from reference_kalman import reference_run

from telearm.filters.holt import PRESETS, HoltJointSmoother, HoltParams, resolve_params
from telearm.filters.kalman import KalmanFilter
from telearm.skeleton import KINECT_V1, SkeletonSequence


def test_holt_bounds_are_inclusive_at_both_ends() -> None:
    for s, c in ((0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)):
        p = HoltParams(s, c, 0.0, 0.0, 0.0)
        assert (p.smoothing, p.correction) == (s, c)


def test_no_preset_means_the_default_one() -> None:
    assert resolve_params(None) == PRESETS["default"]
    assert resolve_params(None, smoothing=0.1) == HoltParams(0.1, 0.5, 0.5, 0.05, 0.04)


def test_the_deviation_clamp_measures_the_whole_3d_deviation() -> None:
    """A joint stepping along y only, with a strong prediction and a small deviation radius: the output is
    pulled back onto the sphere of radius m around the raw position, so on the clamped frames it lies at
    exactly m from it (a clamp that looked at x alone would never fire here)."""
    n_t = 30
    t = np.arange(n_t) / 30.0
    pos = np.zeros((n_t, len(KINECT_V1), 3)) + np.array([0.1, 0.0, 2.0])
    pos[:, 0, 1] = np.where(np.arange(n_t) % 6 < 3, 0.0, 0.3)
    seq = SkeletonSequence(t, pos, np.ones((n_t, len(KINECT_V1))), KINECT_V1)
    out = HoltJointSmoother("default", prediction=1.0, jitter_radius=0.01, max_deviation_radius=0.02).run(seq)
    dev = np.linalg.norm(out.positions[:, 0] - pos[:, 0], axis=1)
    assert np.all(dev <= 0.02 + 1e-12)
    assert np.sum(np.isclose(dev, 0.02, rtol=0, atol=1e-12)) >= 5


def test_an_adaptive_window_of_one_takes_each_innovation_as_the_new_r() -> None:
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.02, 0.05, 60))
    v = 10.0 * np.sin(t)[:, None] + rng.normal(0.0, 1.0, (60, 2))
    c = np.ones((60, 2))
    want, counts = reference_run(t, v, c, q=100.0, r=2.0, adapt_window=1, r_min=0.05)
    assert counts["adapted"] > 50
    f = KalmanFilter(q=100.0, r=2.0, adapt_window=1, r_min=0.05)
    got = np.array([f.step(float(t[i]), v[i], c[i]) for i in range(60)])
    assert np.allclose(got, want, rtol=1e-9, atol=1e-9)

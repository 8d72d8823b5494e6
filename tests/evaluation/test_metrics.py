"""Metric functions on signals whose answers are known."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.evaluation import metrics as mt
from telearm.evaluation.scenarios import triangle

R = triangle(np.arange(800) / 400.0)  # the Fig. 6 command


def _delay(x, d):
    return np.concatenate([np.full(d, x[0]), x[:-d]]) if d else x.copy()


def test_perfect_signal_scores_one_and_zero_error():
    m = mt.metrics(R, R)
    for k in mt.PAPER_READINGS:
        assert m[f"paper_{k}"] == pytest.approx(1.0)
    assert m["strict_accuracy"] == 1.0 and m["mae_deg"] == 0.0 and m["rmse_deg"] == 0.0
    assert m["lag_xcorr_frames"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("d", [1, 5, 15])
def test_pure_delay_gives_that_lag(d):
    x = _delay(R, d)
    assert mt.lag_xcorr(x, R)[0] == pytest.approx(d, abs=0.05)
    assert mt.lag_ramp(x, R) == pytest.approx(d, abs=1e-9)
    t = np.arange(2000) / 30.0
    s = np.sin(2 * np.pi * 0.3 * t) * 50
    assert mt.lag_xcorr(_delay(s, d), s)[0] == pytest.approx(d, abs=0.1)


def test_constant_offset():
    m = mt.metrics(R + 4.0, R)
    assert m["mae_deg"] == pytest.approx(4.0) and m["rmse_deg"] == pytest.approx(4.0)
    assert m["strict_accuracy"] == pytest.approx(1 - 4.0 / np.mean(R))
    assert m["paper_area"] == pytest.approx(1 - 4.0 / np.mean(R))
    assert m["paper_area_ratio"] == pytest.approx(1 + 4.0 / np.mean(R))
    assert m["paper_overlap"] == pytest.approx(np.mean(R) / (np.mean(R) + 4.0))


def test_white_noise_jitter_is_sqrt6_sigma():
    rng = np.random.default_rng(0)
    r = np.full(20000, 90.0)
    x = r + rng.normal(0, 2.0, r.size)
    assert mt.jitter(x, r) == pytest.approx(np.sqrt(6) * 2.0, rel=0.02)
    assert mt.jitter_residual(x, r) == pytest.approx(np.sqrt(6) * 2.0, rel=0.02)
    assert np.isnan(mt.jitter(R, R))  # the sweep never holds still
    assert mt.jitter_residual(R + 1.0, R) == pytest.approx(0.0)


def test_lag_does_not_change_the_area_readings_but_costs_l1():
    x = _delay(R, 15)
    assert mt.paper_accuracy(x, R, "area") > 0.99
    # 15 frames at 0.9 degree/frame is 13.5 degrees on the ramps: about 15 % of the mean |r|.
    assert mt.paper_accuracy(x, R, "l1") == pytest.approx(0.85, abs=0.01)


def test_overshoot_at_reversals():
    x = R.copy()
    idx, kind = mt.reversals(R)
    assert list(idx) == [200, 400, 600] and list(kind) == [1, -1, 1]
    x[idx[0] + 2] += 5.0
    x[idx[1] + 3] -= 3.0
    mean, mx = mt.overshoot(x, R)
    # 2 and 3 frames after the reversal the reference is 1.8 and 2.7 degrees back from it.
    assert mx == pytest.approx(5.0 - 1.8)
    assert mean == pytest.approx((3.2 + 0.3 + 0.0) / 3)


def test_nan_samples_are_excluded_and_counted():
    x = R + 2.0
    x[::10] = np.nan
    m = mt.metrics(x, R)
    assert m["n_nan"] == 80 and m["n_valid"] == 720
    assert m["mae_deg"] == pytest.approx(2.0)
    assert m["lag_xcorr_frames"] == pytest.approx(0.0, abs=0.05)
    assert np.isnan(mt.mae(np.full(3, np.nan), np.ones(3)))
    with pytest.raises(ValueError):
        mt.paper_accuracy(R, R, "nonsense")


def test_ramp_frames_survive_timing_jitter():
    from telearm.evaluation.scenarios import make_scenario

    r = make_scenario("fig6", seed=1, timing_jitter=0.003).truth.channel("right.alpha")
    assert mt.ramp_mask(r).sum() > 700  # 800 frames less the neighbourhoods of 3 reversals and the ends
    assert mt.lag_ramp(_delay(r, 6), r) == pytest.approx(6, abs=0.6)


def test_excursion_counts_only_leaving_the_local_range():
    r = np.concatenate([np.linspace(0, 90, 31), np.full(40, 90.0)])  # a ramp, then a stop
    lagged = np.concatenate([np.zeros(3), r[:-3]])  # 3 frames late: always inside the local range
    assert mt.excursion(lagged, r) == (0.0, 0.0)
    over = r.copy()
    over[33:36] += [6.0, 10.0, 4.0]  # overshoots the stop
    mean, mx = mt.excursion(over, r)
    assert mx == pytest.approx(10.0)
    assert mean == pytest.approx(20.0 / len(r))
    under = r.copy()
    under[50] -= 2.0  # a dip below a still reference
    assert mt.excursion(under, r)[1] == pytest.approx(2.0)
    r_gap = r.copy()
    r_gap[30:40] = np.nan  # no reference there: those frames are not scored, the rest still are
    assert mt.excursion(over, r_gap)[1] == pytest.approx(0.0)
    assert "excursion_max_deg" in mt.metrics(over, r)

"""bench/filterbench's statistics, search and scoring helpers (the full bench needs ../shared/data and minutes)."""

from __future__ import annotations

import numpy as np
import pytest

from filterbench import scoring
from filterbench.comparisons import keraal_channels
from filterbench.context import BenchContext, Case
from filterbench.data import dhp19_cases, keraal_cases
from filterbench.entries import BOUNDS, DEFAULT, PEERS
from filterbench.scoring import raw_lags, score
from filterbench.search import meaningful
from filterbench.statistics import channel_rmse, rmse_difference_ci


def test_rmse_difference_ci_is_zero_for_identical_errors_and_sees_a_real_difference():
    rng = np.random.default_rng(0)
    a = rng.normal(0.0, 5.0, (99, 8))
    assert rmse_difference_ci(a, a.copy(), n=200) == (0.0, 0.0, 0.0)
    d, lo, hi = rmse_difference_ci(1.2 * a, a, n=400)
    assert d == pytest.approx(0.2 * channel_rmse(a))
    assert 0.0 < lo < d < hi  # 20 % larger errors everywhere: the interval excludes 0
    noise = a + rng.normal(0.0, 0.5, a.shape)
    d, lo, hi = rmse_difference_ci(noise, a, n=400)
    assert lo < 0.3 and hi > -0.3 and lo < hi


def test_rmse_difference_ci_keeps_sparse_channels_and_the_same_frames():
    rng = np.random.default_rng(1)
    a = rng.normal(0.0, 5.0, (99, 3))
    b = a + 1.0
    a[:80, 2] = np.nan  # a channel scored on its last 19 frames only (KERAAL's Gamma)
    b[10:20, 0] = np.nan  # a frame missing in one series is left out of both
    d, lo, hi = rmse_difference_ci(a, b, block=15, n=300)
    both = np.isfinite(a) & np.isfinite(b)
    expected = channel_rmse(np.where(both, a, np.nan)) - channel_rmse(np.where(both, b, np.nan))
    assert d == pytest.approx(expected)
    assert np.isfinite([lo, hi]).all()
    short = rmse_difference_ci(a[:5], b[:5], block=15, n=50)  # shorter than a block: still defined
    assert np.isfinite(short).all()


def test_meaningful_drops_only_parameters_that_do_nothing():
    m = meaningful
    assert m("telearm", {"model": "cp", "lead": 0.05, "q": 1.0}) == {"model": "cp", "q": 1.0}
    assert m("telearm", {"lead": 0.05}) == {}  # the default model is constant position
    assert m("telearm", {"model": "cv", "lead": 0.05}) == {"model": "cv", "lead": 0.05}
    assert m("telearm", {"gate": None, "gate_reset": 3}) == {"gate": None}
    assert m("telearm", {"gate_reset": 3}) == {"gate_reset": 3}  # the default gate is on
    assert m("kalman", {"gate_reset": 3, "gate_mode": "reject"}) == {}  # kalman's default gate is off
    inflate = {"gate": 3.0, "gate_mode": "inflate"}
    assert m("kalman", {**inflate, "gate_reset": 3}) == inflate  # inflated samples are never rejected
    assert m("kalman", {"gate": 3.0, "gate_reset": 3}) == {"gate": 3.0, "gate_reset": 3}
    assert m("one-euro", {"beta": 0.1}) == {"beta": 0.1}


@pytest.fixture
def bench_ctx(shared_data):
    """A context with the bench's KERAAL and DHP19 TEST cases (the other data sets are not needed here)."""
    ctx = BenchContext(data_dir=shared_data)
    _, test, _ = keraal_cases(ctx)
    ctx.cases = {"keraal": {"test": test}, "dhp19": {"test": dhp19_cases(ctx, ("S1_1_3.mat",), 100)}}
    return ctx


def test_keraal_channels_breaks_the_scored_rmse_down_per_channel(bench_ctx):
    results = {("keraal", f): {"params": {}} for f in (*PEERS, *BOUNDS)}
    per = keraal_channels(bench_ctx, results)
    assert {"raw", "default", *PEERS, *BOUNDS} <= set(per)
    case = bench_ctx.cases["keraal"]["test"][0]
    for label, (name, params) in {"raw": ("none", {}), "default": DEFAULT, "holt": ("holt", {})}.items():
        whole = score(bench_ctx, [case], name, params)["rmse_deg"]
        assert np.mean(list(per[label].values())) == pytest.approx(whole, rel=1e-12)
    assert per["default"] != per["raw"]


def test_dhp19_cases_score_only_defined_angles(bench_ctx):
    case = bench_ctx.cases["dhp19"]["test"][0]
    gamma = case.raw.channels.index("right.gamma")  # the right forearm hangs down throughout S1_1_3
    assert gamma not in case.channels
    assert np.isnan(case.truth[:, gamma]).all()
    beta = case.raw.channels.index("right.beta")
    assert beta in case.channels and np.isfinite(case.truth[:, beta]).mean() > 0.9
    left_gamma = case.raw.channels.index("left.gamma")  # defined on 49 % of this take: scored (>= 10 %)
    assert left_gamma in case.channels and 0.4 < np.isfinite(case.truth[:, left_gamma]).mean() < 0.6


def test_lags_count_only_where_the_raw_correlates_with_the_reference():
    """A channel whose reference barely moves under the noise has no measurable lag: it is left out of the lag
    columns and the penalty, and a case set with no measurable channel has no penalty at all."""
    from telearm.angles import AngleSequence

    t = np.arange(300) / 30.0
    rng = np.random.default_rng(3)
    moving = 60.0 + 40.0 * np.sin(2 * np.pi * 0.4 * t)
    still = np.full_like(t, 90.0) + 0.05 * np.sin(2 * np.pi * 0.3 * t)
    truth = np.stack([moving, still], axis=1)
    raw = truth + rng.normal(0.0, 3.0, truth.shape)
    seq = AngleSequence(t, raw, np.ones_like(raw), ("right.alpha", "right.beta"))
    ctx = BenchContext()
    both = Case("two", seq, truth, (0, 1), np.ones(len(t), bool), 30.0)
    still_only = Case("still", seq, truth, (1,), np.ones(len(t), bool), 30.0)
    lags = raw_lags(ctx, both)
    assert np.isfinite(lags[0]) and abs(lags[0]) < 1.0
    assert np.isnan(lags[1])
    res = score(ctx, [both], "one-euro", {})
    alone = score(ctx, [Case("one", seq, truth, (0,), np.ones(len(t), bool), 30.0)], "one-euro", {})
    assert res["added_lag_frames"] == pytest.approx(alone["added_lag_frames"])  # the still channel is left out
    assert res["rmse_deg"] != pytest.approx(alone["rmse_deg"])  # but it is scored for RMSE
    quiet = score(ctx, [still_only], "one-euro", {})
    assert np.isnan(quiet["lag_frames"]) and quiet["abs_added_lag_frames"] == 0.0
    assert quiet["objective"] == pytest.approx(quiet["rmse_deg"])

    # An id reused by a later case does not hand it the earlier case's lags.
    ctx.raw_lag_cache[id(both)] = (still_only, np.array([np.nan, np.nan]))
    assert np.isfinite(raw_lags(ctx, both)[0])


def test_an_output_without_a_lag_where_the_raw_has_one_scores_worst(monkeypatch):
    from telearm.angles import AngleSequence

    t = np.arange(300) / 30.0
    truth = (60.0 + 40.0 * np.sin(2 * np.pi * 0.4 * t))[:, None]
    seq = AngleSequence(t, truth + 1.0, np.ones_like(truth), ("right.alpha",))
    case = Case("flat", seq, truth, (0,), np.ones(len(t), bool), 30.0)
    monkeypatch.setattr(scoring, "filtered", lambda ctx, c, name, params: np.full_like(truth, 90.0))
    res = score(BenchContext(), [case], "none", {})
    assert res["abs_added_lag_frames"] == np.inf and res["objective"] == np.inf

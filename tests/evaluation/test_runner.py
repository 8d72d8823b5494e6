"""The runner and the calibrated `paper` preset: raw VA accuracy 73.6 % on Fig. 6, on seeds never calibrated on."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.evaluation.calibrate import PAPER_RAW_ACCURACY, TRAIN_SEEDS, raw_accuracy
from telearm.evaluation.noise import preset
from telearm.evaluation.runner import SPLITS, evaluate, run_scenario

#: Tolerance on the raw accuracy for one 800-frame run (seed-to-seed spread is about 1 point).
TOLERANCE = 0.025


@pytest.mark.parametrize("seed", SPLITS["test"][:3])
def test_paper_preset_reproduces_raw_accuracy_on_test_seeds(seed):
    acc = raw_accuracy(preset("paper"), seeds=[seed])
    assert acc == pytest.approx(PAPER_RAW_ACCURACY, abs=TOLERANCE)


def test_train_and_test_seeds_are_disjoint_and_calibrated_on_train():
    assert not set(SPLITS["train"]) & set(SPLITS["test"])
    assert tuple(SPLITS["train"]) == TRAIN_SEEDS
    assert raw_accuracy(preset("paper"), TRAIN_SEEDS) == pytest.approx(PAPER_RAW_ACCURACY, abs=0.002)


def test_evaluate_returns_per_channel_and_overall():
    res = evaluate("none", {}, "fig6", noise="none", seeds=[0])
    assert res.primary == ("right.alpha", "left.alpha")
    assert set(res.raw.channels) == {
        f"{a}.{b}" for a in ("right", "left") for b in ("alpha", "beta", "gamma", "delta")
    }
    over = res.raw.overall
    # No Gaussian noise, but the preset 'none' has no latency either: the VA is exact.
    assert over["mae_deg"] < 1e-6 and over["paper_l1"] == pytest.approx(1.0)
    noisy = evaluate("paper-lkf", {}, "fig6", noise="paper", seeds=[100])
    assert noisy.filtered.overall["jitter_residual_deg"] < noisy.raw.overall["jitter_residual_deg"]


def test_run_is_reproducible_from_its_seed():
    a = run_scenario("fig6-gamma", "paper-lkf", {}, "paper", 3)
    b = run_scenario("fig6-gamma", "paper-lkf", {}, "paper", 3)
    np.testing.assert_array_equal(a.raw.values, b.raw.values)
    np.testing.assert_array_equal(a.filtered.values, b.filtered.values)

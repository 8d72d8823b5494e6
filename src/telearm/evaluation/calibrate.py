"""Calibrations against the paper's numbers, on the train seeds only (telearm.evaluation.runner.SPLITS).

* ``calibrate_noise``: the noise level at which the paper's VA, unfiltered, scores the paper's raw accuracy
  73.6 % (Waddell et al., V) on Fig. 6 Alpha under ``paper_accuracy`` (default reading). Bisection: the
  accuracy falls monotonically with the level over the range searched.
* ``calibrate_lkf``: the paper LKF's ExpM, Err and window (the paper gives none of them) that maximise the
  same accuracy on the same data, by grid search. The paper reports 96.3 % for its LKF; we report what the
  best parameters reach and their lag, and compare in docs/results.md.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from typing import Any

import numpy as np

from telearm.angles import AngleSequence
from telearm.evaluation.metrics import DEFAULT_READING, lag_xcorr, paper_accuracy
from telearm.evaluation.noise import KinectNoise, preset
from telearm.evaluation.results import LkfGridPoint
from telearm.evaluation.scenarios import make_scenario
from telearm.filters.paper_lkf import PaperLKF
from telearm.vectorize import make_vectorizer

PAPER_RAW_ACCURACY = 0.736  # Waddell et al., V: "the Raw measured VA values had a 73.6 percent accuracy"
PAPER_LKF_ACCURACY = 0.963  # Waddell et al., V: "the LKF values had a 96.3 percent accuracy"
PAPER_LKF_LAG_FRAMES = 15.0  # Waddell et al., VI: "a lag of about 15 iterations"
TRAIN_SEEDS = (0, 1, 2, 3, 4)  # telearm.evaluation.runner.SPLITS["train"]


def _raw_alpha(noise: KinectNoise, seed: int, scenario: str = "fig6") -> tuple[AngleSequence, AngleSequence]:
    sc = make_scenario(scenario, seed=seed)
    noisy = noise.apply(sc.skeleton, np.random.default_rng([seed, 7]))  # same stream as runner.run_scenario
    raw = make_vectorizer("paper").sequence(noisy)
    return raw.select(sc.primary), sc.truth.select(sc.primary)


def raw_accuracy(noise: KinectNoise, seeds: Iterable[int] = TRAIN_SEEDS, reading: str = DEFAULT_READING) -> float:
    """Mean paper accuracy of the unfiltered VA on Fig. 6's primary channels over ``seeds``."""
    accs = []
    for s in seeds:
        raw, truth = _raw_alpha(noise, s)
        accs += [paper_accuracy(raw.values[:, k], truth.values[:, k], reading) for k in range(2)]
    return float(np.mean(accs))


def calibrate_noise(
    base: KinectNoise | None = None,
    target: float = PAPER_RAW_ACCURACY,
    seeds: Sequence[int] = TRAIN_SEEDS,
    lo: float = 0.0,
    hi: float = 20.0,
    iterations: int = 18,
    progress: Callable[[str], None] | None = None,
) -> tuple[float, float]:
    """Level of ``base`` (default the ``kinect-v1`` preset) whose raw accuracy is ``target``; and that accuracy."""
    model = base or preset("kinect-v1")
    acc_hi = raw_accuracy(model.with_level(hi), seeds)
    if acc_hi > target:
        raise ValueError(f"even level {hi} scores {acc_hi:.3f} > {target}: widen the search")
    for i in range(iterations):
        mid = 0.5 * (lo + hi)
        acc = raw_accuracy(model.with_level(mid), seeds)
        if progress:
            progress(f"[{i + 1}/{iterations}] level {mid:.4f}: raw accuracy {acc:.4f}")
        if acc > target:
            lo = mid
        else:
            hi = mid
    level = 0.5 * (lo + hi)
    return level, raw_accuracy(model.with_level(level), seeds)


#: The grid searched for the LKF (ExpM and Err in degrees, window in changes).
LKF_GRID: dict[str, tuple[float, ...]] = {
    "ExpM": (0.5, 1.0, 2.0, 4.0, 8.0),
    "Err": (0.05, 0.1, 0.25, 0.5, 1.0, 2.0),
    "window": (1, 3, 10, 20, 40, 80),
}


def calibrate_lkf(
    noise: KinectNoise | None = None,
    seeds: Sequence[int] = TRAIN_SEEDS,
    grid: dict[str, tuple[float, ...]] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[LkfGridPoint]:
    """Every grid point's mean accuracy and lag on Fig. 6 (train seeds), best first."""
    model = noise or preset("paper")
    g = grid or LKF_GRID
    data = [_raw_alpha(model, s) for s in seeds]
    rows = []
    combos = list(itertools.product(g["ExpM"], g["Err"], g["window"]))
    for i, (expm, err, window) in enumerate(combos):
        f = PaperLKF(ExpM=expm, Err=err, window=int(window))
        accs, lags = [], []
        for raw, truth in data:
            out = f.run(raw)
            for k in range(out.values.shape[1]):
                accs.append(paper_accuracy(out.values[:, k], truth.values[:, k]))
                lags.append(lag_xcorr(out.values[:, k], truth.values[:, k])[0])
        rows.append(LkfGridPoint(expm, err, int(window), float(np.mean(accs)), float(np.mean(lags))))
        if progress and (i + 1) % 20 == 0:
            progress(f"[{i + 1}/{len(combos)}] best so far {max(r.accuracy for r in rows):.4f}")
    rows.sort(key=lambda r: -r.accuracy)
    return rows


def readings_table(
    lkf_params: dict[str, Any] | None = None, seeds: Sequence[int] = (100, 101, 102, 103, 104), lag: int = 15
) -> dict[str, dict[str, float]]:
    """For every reading of the paper's integral function: what raw, the LKF, and an ideal 15-frame lag score.

    * ``raw``: the unfiltered VA at the ``paper`` preset (calibrated on the l1 reading);
    * ``lkf``: the paper LKF with ``lkf_params`` on the same data;
    * ``ideal_lagged``: the noise-free command delayed by ``lag`` frames: the best any filter with that lag
      can score (the paper's 96.3 % with "about 15 iterations" of lag must not exceed it);
    * ``raw_max_noise``: raw at 4x the paper level, to show whether more noise can lower the reading at all.
    """
    from telearm.evaluation.metrics import PAPER_READINGS

    model = preset("paper")
    loud = model.with_level(4 * model.level)
    out: dict[str, dict[str, list[float]]] = {k: {} for k in PAPER_READINGS}
    for s in seeds:
        raw, truth = _raw_alpha(model, s)
        raw_loud, _ = _raw_alpha(loud, s)
        filt = PaperLKF(**(lkf_params or {})).run(raw)
        for k in range(2):
            r = truth.values[:, k]
            ideal = np.concatenate([np.full(lag, r[0]), r[:-lag]])
            for name in PAPER_READINGS:
                row = out[name]
                for key, x in (
                    ("raw", raw.values[:, k]),
                    ("lkf", filt.values[:, k]),
                    ("ideal_lagged", ideal),
                    ("raw_max_noise", raw_loud.values[:, k]),
                ):
                    row.setdefault(key, []).append(paper_accuracy(x, r, name))
    return {name: {k: float(np.mean(v)) for k, v in row.items()} for name, row in out.items()}

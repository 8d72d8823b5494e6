"""Evaluate a filter (by name and parameters) on a scenario: the one entry point tests, bench and report share.

``evaluate("paper-lkf", {"ExpM": 2.0}, "fig6", noise="paper", split="test")`` returns metrics per channel and
overall (the mean over the scenario's primary channels and seeds). Train/test splits are explicit: a tuning
bench tunes on ``split="train"`` (seeds 0-4, also the seeds the ``paper`` noise preset and the LKF defaults
were calibrated on) and reports on ``split="test"`` (seeds 100-104, never used for any calibration).
Real data have their own splits: ``groundtruth.DHP19_SPLITS`` (files) and ``groundtruth.KERAAL_SPLITS`` (the
two halves of the one KERAAL pair, ``evaluate_pair(..., split=)``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from telearm.angles import AngleSequence
from telearm.evaluation.metrics import metrics
from telearm.evaluation.noise import KinectNoise, preset
from telearm.evaluation.results import Metrics, ScenarioResult, ScenarioScores
from telearm.evaluation.scenarios import FPS, Scenario, make_scenario
from telearm.evaluation.smoothing import smoothed
from telearm.vectorize import make_vectorizer

#: Seeds per split (train: calibration and tuning; test: reporting only).
SPLITS: dict[str, tuple[int, ...]] = {"train": (0, 1, 2, 3, 4), "test": (100, 101, 102, 103, 104)}


@dataclass(frozen=True)
class Run:
    """One scenario run: the truth, the VA's raw angles and the filter's output."""

    scenario: Scenario
    raw: AngleSequence
    filtered: AngleSequence


def run_scenario(
    name: str,
    filter_name: str = "paper-lkf",
    params: Mapping[str, Any] | None = None,
    noise: str | KinectNoise = "paper",
    seed: int = 0,
    timing_jitter: float = 0.0,
    vectorizer: str = "paper",
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> Run:
    """Scenario ``name`` with noise (seeded by ``seed``), vectorised, then smoothed (``smoothing.smoothed``)."""
    sc = make_scenario(name, seed=seed, timing_jitter=timing_jitter)
    model = preset(noise) if isinstance(noise, str) else noise
    noisy = model.apply(sc.skeleton, np.random.default_rng([seed, 7]))
    va = make_vectorizer(vectorizer)
    raw = va.sequence(noisy)
    filtered = smoothed(noisy, raw, va, filter_name, params, joint_filter, joint_params)
    return Run(sc, raw, filtered)


def score(
    estimate: AngleSequence, truth: AngleSequence, channels: Iterable[str] | None = None, fps: float = FPS
) -> dict[str, Metrics]:
    """Metrics per channel of ``estimate`` against ``truth`` (channels matched by name)."""
    names = tuple(channels) if channels is not None else tuple(c for c in truth.channels if c in estimate.channels)
    return {c: metrics(estimate.channel(c), truth.channel(c), fps=fps) for c in names}


def mean_metrics(rows: Iterable[Mapping[str, float]]) -> Metrics:
    """Key-wise mean, ignoring NaN (counts n_valid / n_nan are summed)."""
    rows = list(rows)
    if not rows:
        return {}
    out: Metrics = {}
    for k in rows[0]:
        vals = np.array([r[k] for r in rows], dtype=float)
        if k.startswith("n_"):
            out[k] = float(np.nansum(vals))
        else:
            out[k] = float(np.nanmean(vals)) if np.isfinite(vals).any() else float("nan")
    return out


def evaluate(
    filter_name: str = "paper-lkf",
    params: Mapping[str, Any] | None = None,
    scenario: str = "fig6",
    noise: str | KinectNoise = "paper",
    seeds: Iterable[int] | None = None,
    split: str = "test",
    timing_jitter: float = 0.0,
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> ScenarioResult:
    """Metrics of ``filter_name`` (after ``joint_filter`` on the joints, if any) and of the raw VA on
    ``scenario``, per channel and overall; ``overall`` averages the scenario's primary channels over all
    seeds."""
    seed_list = tuple(seeds) if seeds is not None else SPLITS[split]
    per: dict[str, dict[str, list[Metrics]]] = {"raw": {}, "filtered": {}}
    primary: tuple[str, ...] = ()
    for s in seed_list:
        run = run_scenario(scenario, filter_name, params, noise, s, timing_jitter,
                           joint_filter=joint_filter, joint_params=joint_params)  # fmt: skip
        primary = run.scenario.primary
        for kind, est in (("raw", run.raw), ("filtered", run.filtered)):
            for ch, m in score(est, run.scenario.truth).items():
                per[kind].setdefault(ch, []).append(m)

    def scores(kind: str) -> ScenarioScores:
        channels = {ch: mean_metrics(rows) for ch, rows in per[kind].items()}
        return ScenarioScores(mean_metrics(m for ch in primary for m in per[kind][ch]), channels)

    return ScenarioResult(
        scenario=scenario,
        filter_name=filter_name,
        params=dict(params or {}),
        joint_filter=joint_filter,
        joint_params=dict(joint_params or {}),
        noise=noise if isinstance(noise, str) else noise.as_dict(),
        seeds=seed_list,
        primary=primary,
        raw=scores("raw"),
        filtered=scores("filtered"),
    )

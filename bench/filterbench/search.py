"""The one search every filter gets: its stated ranges, random points then refinements, on TRAIN only."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from telearm.filters import make_filter

from .context import BenchContext
from .entries import JOINT_SETS
from .scoring import score

#: One search dimension: (kind, low, high); kinds: log, lin, int, choice (of low, high), opt_lin (None or lin).
Dimension = tuple[Any, ...]
#: Filter name -> parameter -> its dimension.
SPACES: dict[str, dict[str, Dimension]] = {
    "paper-lkf": {"ExpM": ("log", 0.25, 8.0), "Err": ("log", 0.05, 4.0), "window": ("int", 1, 30)},
    "one-euro": {"min_cutoff": ("log", 0.05, 5.0), "beta": ("log", 1e-4, 1.0), "d_cutoff": ("log", 0.3, 3.0)},
    "holt": {
        "smoothing": ("lin", 0.0, 0.95),
        "correction": ("log", 0.01, 1.0),
        "prediction": ("lin", 0.0, 1.0),
        "jitter_radius": ("log", 0.5, 40.0),
        "max_deviation_radius": ("log", 1.0, 60.0),
    },
    "kalman": {  # CV (its CA model's q is a jerk density, another scale); every other knob it has
        "q": ("log", 1.0, 1e5),
        "r": ("log", 1.0, 3000.0),
        "gate": ("opt_lin", 2.0, 5.0),
        "gate_mode": ("choice", "reject", "inflate"),
        "gate_reset": ("int", 1, 10),
        "adapt_window": ("choice", 0, 30),  # innovation-based adaptive r over the last 30 updates, or off
        "lead": ("lin", 0.0, 0.1),
    },
    "telearm": {
        "model": ("choice", "cv", "cp"),
        "q": ("log", 1.0, 1e5),  # deg^2/s^3 (cv) or deg^2/s (cp): one range covers both
        "r": ("log", 1.0, 3000.0),
        "gate": ("opt_lin", 2.0, 5.0),
        "gate_reset": ("int", 1, 10),  # gated frames in a row before a restart: how fast a real jump is followed
        "lead": ("lin", 0.0, 0.1),
    },
    "telearm-proj": {  # telearm on the projection vectors (degrees of arc): the same knobs
        "model": ("choice", "cv", "cp"),
        "q": ("log", 1.0, 1e5),
        "r": ("log", 1.0, 3000.0),
        "gate": ("opt_lin", 2.0, 5.0),
        "gate_reset": ("int", 1, 10),
        "lead": ("lin", 0.0, 0.1),
    },
    "holt-joints": {  # the SDK's smoothing on joint positions (radii in metres), then the VA, no angle filter
        "smoothing": ("lin", 0.0, 0.95),
        "correction": ("log", 0.01, 1.0),
        "prediction": ("lin", 0.0, 1.0),
        "jitter_radius": ("log", 0.002, 0.3),
        "max_deviation_radius": ("log", 0.002, 0.5),
    },
    "rts": {"q": ("log", 1.0, 1e5), "r": ("log", 1.0, 3000.0)},
    "zero-phase-joints": {"cutoff": ("log", 0.2, 6.0)},  # offline: forward-backward Butterworth on the joints
    "zero-phase": {"cutoff": ("log", 0.2, 6.0)},
}
#: The search's seeds: one for the per-data-set searches, one for the one-set-for-all-data search.
TUNE_SEED, JOINT_SEED = 20240, 20241

Sample = dict[str, Any]


def sample_space(space: dict[str, Dimension], rng: np.random.Generator) -> dict[str, Any]:
    """A random point of ``space`` (log-uniform for scales)."""
    out: dict[str, Any] = {}
    for k, (kind, lo, hi) in space.items():
        if kind == "log":
            out[k] = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        elif kind == "lin":
            out[k] = float(rng.uniform(lo, hi))
        elif kind == "int":
            out[k] = int(rng.integers(lo, hi + 1))
        elif kind == "opt_lin":  # off (None) or on, with even odds
            out[k] = None if rng.random() < 0.5 else float(rng.uniform(lo, hi))
        else:
            out[k] = (lo, hi)[int(rng.integers(0, 2))]
    return out


def perturb(space: dict[str, Dimension], p: dict[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    """A point near ``p`` (stage 2 of the search): log-scales x exp(N(0, 0.4)), linear ones +- 10 % of range,
    integers +- 2, choices kept; clipped to the stated range."""
    out = dict(p)
    for k, (kind, lo, hi) in space.items():
        v: Any = p.get(k)
        if v is None and kind not in ("choice", "opt_lin"):
            v = sample_space({k: space[k]}, rng)[k]
        if kind == "log":
            out[k] = float(np.clip(v * math.exp(rng.normal(0.0, 0.4)), lo, hi))
        elif kind == "lin" or (kind == "opt_lin" and v is not None):
            out[k] = float(np.clip(v + rng.normal(0.0, 0.1 * (hi - lo)), lo, hi))
        elif kind == "int":
            out[k] = int(np.clip(v + rng.integers(-2, 3), lo, hi))
    return out


def search(
    space: dict[str, Dimension], evaluate: Callable[[dict[str, Any]], Sample], seed: int, budget: int
) -> list[Sample]:
    """The one search every filter gets: its defaults, ``budget`` random points, then ``budget / 2`` around the
    best so far. ``evaluate`` returns a sample with an ``objective``; every sample is returned, best first."""
    rng = np.random.default_rng(seed)
    samples = [evaluate({})]
    samples += [evaluate(sample_space(space, rng)) for _ in range(budget)]
    for _ in range(budget // 2):  # stage 2: around the best so far
        best = min(samples, key=lambda s: s["objective"])
        samples.append(evaluate(perturb(space, best["params"], rng)))
    return sorted(samples, key=lambda s: s["objective"])


def meaningful(name: str, p: dict[str, Any]) -> dict[str, Any]:
    """``p`` without parameters that do nothing at that point of the space (``telearm``'s lead extrapolates a
    rate, which the constant-position model has not, and the filter refuses the combination; gate_reset and
    gate_mode act on gated frames, which there are none of without a gate; ``kalman``'s gate_reset counts
    rejected samples, which its ``inflate`` mode never makes)."""
    if name not in ("telearm", "telearm-proj", "kalman"):
        return p
    base = "telearm" if name == "telearm-proj" else name
    defaults = make_filter(base)
    drop = set()
    if base == "telearm" and p.get("model", getattr(defaults, "model", None)) == "cp":
        drop.add("lead")
    if p.get("gate", getattr(defaults, "gate", None)) is None:
        drop |= {"gate_reset", "gate_mode"}
    elif base == "kalman" and p.get("gate_mode", "reject") == "inflate":
        drop.add("gate_reset")  # an inflated sample is taken in, never rejected: nothing to count
    return {k: v for k, v in p.items() if k not in drop}


def tune(ctx: BenchContext, dataset: str, name: str, budget: int) -> dict[str, Any]:
    """Random search on TRAIN (same budget and seed for every filter), refined around the best, then TEST."""

    def evaluate(p: dict[str, Any]) -> Sample:
        p = meaningful(name, p)
        m: dict[str, Any]
        try:
            m = score(ctx, ctx.cases[dataset]["train"], name, p)
        except ValueError as e:  # a point outside a filter's valid range: count it, report it
            m = {"objective": float("inf"), "error": str(e)}
        return {"params": p, "train": m, "objective": m["objective"]}

    samples = search(SPACES[name], evaluate, TUNE_SEED, budget)
    best = samples[0]
    test = score(ctx, ctx.cases[dataset]["test"], name, best["params"])
    return {"dataset": dataset, "filter": name, "params": best["params"], "train": best["train"],
            "test": test, "samples": samples}  # fmt: skip


def tune_joint(
    ctx: BenchContext, name: str, budget: int, joint_sets: tuple[str, ...] = JOINT_SETS
) -> dict[str, Any]:
    """One parameter set for every data set (how ``telearm``'s defaults are chosen): the same search, on the
    mean over ``joint_sets`` of the TRAIN objective relative to the raw VA's, ``mean_d J_d(p) / J_d(none)``;
    reported on every data set's TEST part."""
    ref = {d: score(ctx, ctx.cases[d]["train"], "none", {})["objective"] for d in joint_sets}

    def evaluate(p: dict[str, Any]) -> Sample:
        p = meaningful(name, p)
        per = {d: score(ctx, ctx.cases[d]["train"], name, p)["objective"] / ref[d] for d in joint_sets}
        return {"params": p, "relative_objective": per, "objective": float(np.mean(list(per.values())))}

    samples = search(SPACES[name], evaluate, JOINT_SEED, budget)
    best = samples[0]
    defaults = next(s for s in samples if not s["params"])
    cases = ctx.cases
    return {"filter": name, "params": best["params"], "train_objective": best["objective"],
            "defaults_train_objective": defaults["objective"],
            "test": {d: score(ctx, cases[d]["test"], name, best["params"]) for d in cases},
            "defaults_test": {d: score(ctx, cases[d]["test"], name, {}) for d in cases}}  # fmt: skip

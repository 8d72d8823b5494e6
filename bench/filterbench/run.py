"""One bench run: every filter tuned on every data set's TRAIN part, then the summaries of its TEST results."""

from __future__ import annotations

import multiprocessing as mp
import sys
import time
from dataclasses import dataclass
from typing import Any

from .comparisons import Results, check_goals, default_results, equal_jitter, keraal_channels
from .context import BenchContext
from .entries import CANDIDATES, PEERS, TUNED
from .peers import default_cost, peers
from .scoring import score
from .search import tune, tune_joint

#: The data sets the equal-jitter comparison is made on.
EQUAL_JITTER_SETS = ("fig6", "keraal")


@dataclass
class BenchResults:
    """Everything one run measured; ``report`` prints it, writes it as JSON and as the generated docs page."""

    budget: int
    results: Results
    equal_jitter: dict[str, dict[str, Any]]
    one_set_for_all: dict[str, dict[str, Any]]
    peers: dict[str, Any]
    default_test: dict[str, dict[str, float]]
    default_cost_us: float
    keraal_channels: dict[str, dict[str, float]]
    goals: dict[str, Any]


#: The worker process's context: set once by the pool's initializer (the pool forks, so it is the parent's
#: context, never pickled), read by the task functions below.
_WORKER_CTX: BenchContext | None = None


def _start_worker(ctx: BenchContext) -> None:
    global _WORKER_CTX
    _WORKER_CTX = ctx


def _worker_ctx() -> BenchContext:
    assert _WORKER_CTX is not None, "a task ran outside the bench's pool"
    return _WORKER_CTX


def _tune_task(task: tuple[str, str, int]) -> dict[str, Any]:
    return tune(_worker_ctx(), *task)


def _tune_joint_task(name: str, budget: int) -> dict[str, Any]:
    return tune_joint(_worker_ctx(), name, budget)


def run(ctx: BenchContext, budget: int, jobs: int, t0: float | None = None) -> BenchResults:
    """Tune every filter on every data set of ``ctx.cases`` (``jobs`` worker processes), then summarise."""
    t0 = time.perf_counter() if t0 is None else t0
    tasks = [(d, f, budget) for d in ctx.cases for f in TUNED]
    with mp.get_context("fork").Pool(jobs, initializer=_start_worker, initargs=(ctx,)) as pool:
        tuned = pool.map(_tune_task, tasks)
        results: Results = {(r["dataset"], r["filter"]): r for r in tuned}
        for d in ctx.cases:
            results[(d, "none")] = {"dataset": d, "filter": "none", "params": {},
                                    "test": score(ctx, ctx.cases[d]["test"], "none", {}),
                                    "train": score(ctx, ctx.cases[d]["train"], "none", {}),
                                    "samples": []}  # fmt: skip
        print(f"search done at {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        eq = {d: equal_jitter(ctx, results, d) for d in EQUAL_JITTER_SETS}
        # one parameter set per filter for all data: what a user gets untuned
        joint = pool.starmap(_tune_joint_task, [(f, budget) for f in (*PEERS, *CANDIDATES)])
    pr = peers(ctx, results)
    dflt = default_results(ctx)
    dcost = default_cost(ctx)
    return BenchResults(
        budget=budget,
        results=results,
        equal_jitter=eq,
        one_set_for_all={r["filter"]: r for r in joint},
        peers=pr,
        default_test=dflt,
        default_cost_us=dcost,
        keraal_channels=keraal_channels(ctx, results),
        goals=check_goals(ctx, results, dflt, dcost),
    )

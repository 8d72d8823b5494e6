"""Our filters against their PyPI counterparts on the same input, and what a step of each costs."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from telearm.angles import AngleSequence
from telearm.filters import make_filter

from .context import BenchContext, FloatArray
from .entries import DEFAULT

#: The causal filters whose step loop is timed.
TIMED = ("none", "paper-lkf", "one-euro", "holt", "kalman", "telearm")
#: ``--cost``'s reference: each filter's time is also given as a ratio to this one's in the same run.
COST_REFERENCE = "kalman"


def best_time(fn: Callable[[], object], repeat: int = 3) -> float:
    """The shortest of ``repeat`` wall-clock runs of ``fn`` (seconds): the least disturbed by a busy machine."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _against_peer(
    params: dict[str, Any], ours_f: Any, seq: AngleSequence, ours: FloatArray, peer: str,
    run_peer: Callable[[], FloatArray],
) -> dict[str, Any]:
    """Largest difference where both give a value, and the cost per sample of each, timed the same way."""
    theirs = run_peer()
    both = np.isfinite(ours) & np.isfinite(theirs)
    n = len(seq)
    return {"params": params, "max_abs_diff_deg": float(np.max(np.abs(ours[both] - theirs[both]))),
            "ours_us_per_sample": 1e6 * best_time(lambda: ours_f.run(seq)) / n,
            f"{peer}_us_per_sample": 1e6 * best_time(run_peer) / n}  # fmt: skip


def peers(ctx: BenchContext, results: dict[tuple[str, str], dict[str, Any]]) -> dict[str, Any]:
    """PyPI OneEuroFilter and filterpy on the fig6 TEST seed 100 input, with fig6-tuned parameters."""
    case = ctx.cases["fig6"]["test"][0]
    t = case.raw.timestamps + 1.0  # PyPI OneEuroFilter treats a timestamp of exactly 0 as "none"
    v, c = case.raw.values, case.raw.confidence
    seq = AngleSequence(t, v, c, case.raw.channels)
    n, k = v.shape
    out: dict[str, Any] = {"input": case.name, "frames": n, "channels": k}
    valid = (c > 0) & np.isfinite(v)
    # One Euro
    p = dict(results[("fig6", "one-euro")]["params"])
    ours_f = make_filter("one-euro", **p)
    ours = ours_f.run(seq).values
    try:
        from OneEuroFilter import OneEuroFilter as PyPIOneEuro  # type: ignore[import-untyped]

        prm = {"mincutoff": p.get("min_cutoff", 1.0), "beta": p.get("beta", 0.0),
               "dcutoff": p.get("d_cutoff", 1.0)}  # fmt: skip

        def run_pypi() -> FloatArray:
            res = np.full((n, k), np.nan)
            fs = [PyPIOneEuro(30.0, **prm) for _ in range(k)]
            for i in range(n):
                for j in range(k):
                    if valid[i, j]:
                        res[i, j] = fs[j](v[i, j], t[i])
            return res

        out["one-euro"] = _against_peer(p, ours_f, seq, ours, "pypi_OneEuroFilter", run_pypi)
    except ImportError as e:
        out["one-euro"] = {"error": str(e)}
    # Kalman vs filterpy (plain CV: same F, Q, H, R = r / confidence, same prior)
    kp = {"q": results[("fig6", "kalman")]["params"].get("q", 5000.0),
          "r": results[("fig6", "kalman")]["params"].get("r", 4.0)}  # fmt: skip
    kf = make_filter("kalman", **kp)
    ours_k = kf.run(seq).values
    try:
        from filterpy.kalman import KalmanFilter as FPKalman  # type: ignore[import-untyped]

        from telearm.filters.kalman import transition

        def run_filterpy() -> FloatArray:
            res = np.full((n, k), np.nan)
            fs = []
            started = np.zeros(k, dtype=bool)
            for _ in range(k):
                f = FPKalman(dim_x=2, dim_z=1)
                f.H = np.array([[1.0, 0.0]])
                fs.append(f)
            for i in range(n):
                fq = transition("cv", t[i] - t[i - 1], kp["q"]) if i else None
                for j in range(k):
                    f = fs[j]
                    if started[j] and fq is not None:
                        f.predict(F=fq[0], Q=fq[1])
                    if valid[i, j]:
                        if not started[j]:
                            f.x = np.array([[v[i, j]], [0.0]])
                            f.P = np.diag([kp["r"] / c[i, j], 1.0e4])
                            started[j] = True
                        else:
                            f.update(v[i, j], R=kp["r"] / c[i, j])
                    if started[j]:
                        res[i, j] = f.x[0, 0]
            return res

        out["kalman"] = _against_peer(kp, kf, seq, ours_k, "filterpy", run_filterpy)
    except ImportError as e:
        out["kalman"] = {"error": str(e)}
    # Our filters' cost per 8-channel sample, same input, same run
    cost = {}
    rows = [(float(t[i]), v[i].copy(), c[i].copy()) for i in range(n)]
    for name in TIMED:
        f = make_filter(name, **(results[("fig6", name)]["params"] if ("fig6", name) in results else {}))

        def loop(f: Any = f) -> None:  # what a live loop does: one step per frame, nothing else
            f.reset()
            for ti, vi, ci in rows:
                f.step(ti, vi, ci)

        cost[name] = 1e6 * best_time(loop) / n
    out["us_per_sample_tuned"] = cost
    return out


def step_cost(raw: AngleSequence, name: str, params: dict[str, Any], repeat: int = 3) -> float:
    """Microseconds per 8-channel step of a filter, stepping ``raw`` (the fig6 TEST seed 100 input: a jittered
    clock) as a live loop does, best of ``repeat`` runs over its frames."""
    rows = [(float(raw.timestamps[i]), raw.values[i].copy(), raw.confidence[i].copy()) for i in range(len(raw))]
    f = make_filter(name, **params)

    def loop() -> None:
        f.reset()
        for ti, vi, ci in rows:
            f.step(ti, vi, ci)

    return 1e6 * best_time(loop, repeat) / len(rows)


def default_cost(ctx: BenchContext) -> float:
    """Microseconds per 8-channel step of the default filter with its shipped parameters (``step_cost``)."""
    return step_cost(ctx.cases["fig6"]["test"][0].raw, *DEFAULT)


def cost_only(raw: AngleSequence, runs: int) -> dict[str, list[float]]:
    """``--cost``: the step loop of every timed filter at its defaults, ``runs`` times in turn (each best of 5);
    their ratios to ``COST_REFERENCE`` in the same run are the comparison that survives a noisy machine."""
    out: dict[str, list[float]] = {n: [] for n in TIMED}
    for _ in range(runs):
        for n in TIMED:
            out[n].append(step_cost(raw, n, {}, repeat=5))
    return out

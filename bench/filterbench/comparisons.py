"""What a run's per-data-set results are summarised into: the default on TEST, equal jitter, KERAAL per
channel and with intervals, and the goals the default is checked against."""

from __future__ import annotations

from typing import Any

import numpy as np

from telearm.evaluation.metrics import rmse

from .context import BenchContext, FloatArray
from .entries import BOUNDS, DEFAULT, FILTERS, PEERS
from .scoring import filtered, score
from .statistics import rmse_difference_ci

#: (data set, filter) -> that filter's search result on that data set (``search.tune``).
Results = dict[tuple[str, str], dict[str, Any]]
#: The filters whose equal-jitter point is looked for (the paper LKF sets the level).
EQUAL_JITTER_FILTERS = ("one-euro", "holt", "holt-joints", "kalman", "telearm")


def default_results(ctx: BenchContext) -> dict[str, dict[str, float]]:
    """The default with its shipped parameters on every data set's TEST part."""
    return {d: score(ctx, ctx.cases[d]["test"], DEFAULT[0], DEFAULT[1]) for d in ctx.cases}


def equal_jitter(ctx: BenchContext, results: Results, dataset: str) -> dict[str, Any]:
    """Each filter's least-|lag| searched point with TRAIN jitter <= the tuned paper LKF's; shown on TEST."""
    level = results[(dataset, "paper-lkf")]["train"]["jitter_deg"]
    out: dict[str, Any] = {"lkf_train_jitter_deg": level, "filters": {}}
    for name in EQUAL_JITTER_FILTERS:
        ok = [s for s in results[(dataset, name)]["samples"]
              if s["train"].get("jitter_deg", np.inf) <= level]  # fmt: skip
        if not ok:
            out["filters"][name] = {"reached": False}
            continue
        pick = min(ok, key=lambda s: s["train"]["abs_added_lag_frames"])
        out["filters"][name] = {"reached": True, "params": pick["params"], "train": pick["train"],
                                "test": score(ctx, ctx.cases[dataset]["test"], name, pick["params"])}  # fmt: skip
    out["filters"]["paper-lkf"] = {"reached": True, "params": results[(dataset, "paper-lkf")]["params"],
                                   "train": results[(dataset, "paper-lkf")]["train"],
                                   "test": results[(dataset, "paper-lkf")]["test"]}  # fmt: skip
    return out


def keraal_intervals(ctx: BenchContext, results: Results) -> dict[str, tuple[float, float, float]]:
    """The default's KERAAL TEST RMSE minus raw's and minus each tuned peer's, with 95 % bootstrap intervals."""
    case = ctx.cases["keraal"]["test"][0]
    ch = list(case.channels)

    def err(name: str, params: dict[str, Any]) -> FloatArray:
        out = filtered(ctx, case, name, params)
        return (out[case.mask][:, ch] - case.truth[case.mask][:, ch]).astype(float)

    mine = err(*DEFAULT)
    out = {"raw": rmse_difference_ci(mine, err("none", {}))}
    for f in PEERS:
        out[f] = rmse_difference_ci(mine, err(f, results[("keraal", f)]["params"]))
    return out


def keraal_channels(ctx: BenchContext, results: Results) -> dict[str, dict[str, float]]:
    """KERAAL TEST RMSE per channel (degrees) of raw, the default and each tuned peer and bound: where the
    default wins or loses against them."""
    case = ctx.cases["keraal"]["test"][0]
    runs = {"raw": ("none", {}), "default": DEFAULT}
    runs.update({f: (f, results[("keraal", f)]["params"]) for f in (*PEERS, *BOUNDS)})
    out = {}
    for label, (name, params) in runs.items():
        x = filtered(ctx, case, name, params)
        out[label] = {case.raw.channels[k]: rmse(x[case.mask, k], case.truth[case.mask, k]) for k in case.channels}
    return out


def check_goals(
    ctx: BenchContext, results: Results, dflt: dict[str, dict[str, float]], cost: float
) -> dict[str, Any]:
    """The default's goals, each with whether it is met and the figures it was decided on."""
    f6 = dflt["fig6"]
    ke = {f: results[("keraal", f)]["test"] for f in FILTERS}
    tel = dflt["keraal"]
    peers_rmse = {f: ke[f]["rmse_deg"] for f in PEERS}
    peers_lag = {f: ke[f]["added_lag_frames"] for f in PEERS}
    bound = min(ke[b]["rmse_deg"] for b in BOUNDS)
    ci = keraal_intervals(ctx, results)
    return {
        "fig6 strict >= 0.98 at lag <= 1 frame": {
            "met": f6["strict_accuracy"] >= 0.98 and abs(f6["lag_frames"]) <= 1.0,
            "detail": f"strict {f6['strict_accuracy']:.3f}, lag {f6['lag_frames']:.2f} frames"},
        "keraal RMSE < raw and < every tuned peer": {
            "met": tel["rmse_deg"] < ke["none"]["rmse_deg"]
            and all(tel["rmse_deg"] < v for v in peers_rmse.values()),
            "detail": f"default {tel['rmse_deg']:.2f}, raw {ke['none']['rmse_deg']:.2f}, tuned: "
                      + ", ".join(f"{k} {v:.2f}" for k, v in peers_rmse.items())
                      + "; default minus each, 95% block-bootstrap interval: "
                      + ", ".join(f"{k} {d:+.2f} [{lo:+.2f}, {hi:+.2f}]" for k, (d, lo, hi) in ci.items())},
        "keraal added lag no worse than the peers'": {
            "met": tel["added_lag_frames"] <= min(peers_lag.values()) + 1e-9,
            "detail": f"frames added to the raw VA's lag: default {tel['added_lag_frames']:.2f}, tuned: "
                      + ", ".join(f"{k} {v:.2f}" for k, v in peers_lag.items())},
        "keraal RMSE within 15% of the offline bound": {
            "met": tel["rmse_deg"] <= 1.15 * bound,
            "detail": f"default {tel['rmse_deg']:.2f} vs the best offline smoother {bound:.2f} "
                      f"(x{tel['rmse_deg'] / bound:.3f})"},
        "cost < 20 us per 8-channel sample": {
            "met": cost < 20.0, "detail": f"{cost:.1f} us (step loop, fig6 test seed 100, shipped defaults)"},
    }  # fmt: skip

"""A filter's output on a case, and the scores every table and the search objective are made of."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from telearm.angles import AngleSequence
from telearm.evaluation.metrics import excursion, jitter_residual, lag_xcorr, rmse, strict_accuracy
from telearm.evaluation.smoothing import smoothed
from telearm.filters import make_filter
from telearm.skeleton import SkeletonSequence, usable
from telearm.vectorize.paper import PAPER_AXIS, PaperVectorizer, angle_between

from .context import BenchContext, Case, FloatArray

LAG_WEIGHT = 2.0  # degrees of objective per frame of lag beyond LAG_FREE
LAG_FREE = 1.0  # frames of lag the objective does not penalise
LAG_MIN_PEAK = 0.5  # raw-vs-reference cross-correlation peak below which a channel's lag is not measurable
#: What ``score`` returns, in its table's column order (then ``excursion_max_deg``, the added-lag penalty's
#: ``abs_added_lag_frames`` and the ``objective``).
MEAN_KEYS = ("strict_accuracy", "rmse_deg", "lag_frames", "lag_ms", "jitter_deg", "added_lag_frames",
             "excursion_mean_deg")  # fmt: skip


def raw_lags(ctx: BenchContext, case: Case) -> FloatArray:
    """Per scored channel, the raw VA's own lag against the reference, NaN where its cross-correlation peak is
    below ``LAG_MIN_PEAK`` (no measurable lag there; cached per case: the entry keeps its case, so that an id
    reused by a later case is not mistaken for it)."""
    hit = ctx.raw_lag_cache.get(id(case))
    if hit is None or hit[0] is not case:
        v = case.raw.values
        pairs = [lag_xcorr(v[case.mask, k], case.truth[case.mask, k], int(case.fps)) for k in case.channels]
        hit = (case, np.array([lag if peak >= LAG_MIN_PEAK else np.nan for lag, peak in pairs]))
        ctx.raw_lag_cache[id(case)] = hit
    return hit[1]


def zero_phase_joints(seq: SkeletonSequence, cutoff: float = 3.0) -> SkeletonSequence:
    """Every joint coordinate through the offline ``zero-phase`` smoother (usable samples only)."""
    t, j = seq.positions.shape[:2]
    ok = usable(seq.positions, seq.confidence)
    flat = np.where(ok[..., None], seq.positions, np.nan).reshape(t, 3 * j)
    conf = np.repeat(ok.astype(float), 3, axis=1)
    names = tuple(f"{n}.{a}" for n in seq.joint_set.names for a in "xyz")
    out = make_filter("zero-phase", cutoff=cutoff).run(AngleSequence(seq.timestamps, flat, conf, names)).values
    pos = np.where(ok[..., None], out.reshape(t, j, 3), seq.positions)
    return SkeletonSequence(seq.timestamps, pos, seq.confidence, seq.joint_set, seq.source)


def projection_filtered(ctx: BenchContext, case: Case, params: dict[str, Any]) -> FloatArray:
    """``telearm-proj``: the ``telearm`` filter (no fold) on the VA's projection vectors, each scaled to its
    segment's length and to degrees of arc (x 180/pi, so that the angle filter's q and r ranges apply), then
    the angles of the smoothed vectors. The vectors are continuous where the angles flip or fold."""
    assert case.skeleton is not None
    sk = case.skeleton
    va = ctx.input_va()
    if not isinstance(va, PaperVectorizer):
        raise TypeError(f"telearm-proj needs the paper VA's projections, not {type(va).__name__}")
    vec, conf = va.projection_vectors(sk.positions, sk.confidence, sk.joint_set)
    comp = np.degrees(np.concatenate([vec[..., 0], vec[..., 1]], axis=1))  # (T, 2K): first parts, then second
    c = np.concatenate([conf, conf], axis=1)
    names = tuple(f"{ch}.{part}" for part in ("u", "v") for ch in va.channels)
    out = make_filter("telearm", fold_angles=False, **params).run(AngleSequence(sk.timestamps, comp, c, names))
    k = vec.shape[-2]
    result: FloatArray = angle_between(np.stack([out.values[:, :k], out.values[:, k:]], axis=-1), PAPER_AXIS)
    return result


def filtered(ctx: BenchContext, case: Case, name: str, params: dict[str, Any]) -> FloatArray:
    """The filter's output angles on one case; the ``-joints`` entries smooth the joints and re-run the VA,
    ``telearm-proj`` smooths the VA's projection vectors."""
    if name == "telearm-proj":
        return projection_filtered(ctx, case, params)
    if not name.endswith("-joints"):
        return make_filter(name, **params).run(case.raw).values
    assert case.skeleton is not None
    va = ctx.input_va()
    if name == "holt-joints":  # the CLI's and the evaluation's joint stage, no angle filter after it
        rest = {k: v for k, v in params.items() if k != "preset"}
        spec = f"holt:{params.get('preset', 'default')}"
        return smoothed(case.skeleton, case.raw, va, "none", {}, spec, rest).values
    return make_filter("none").run(va.sequence(zero_phase_joints(case.skeleton, **params))).values


def score(ctx: BenchContext, cases: list[Case], name: str, params: dict[str, Any]) -> dict[str, float]:
    """Mean over cases and scored channels of strict accuracy, RMSE, lag, added lag, jitter and excursion
    (``metrics.excursion``; its max is the largest over all channels and cases), and the search objective
    ``RMSE + LAG_WEIGHT * max(0, mean |added lag| - LAG_FREE)``."""
    rows, measurable = [], []
    for case in cases:
        out = filtered(ctx, case, name, params)
        raw_lag = raw_lags(ctx, case)
        measurable.append(np.isfinite(raw_lag))
        for j, k in enumerate(case.channels):
            x, r = out[case.mask, k], case.truth[case.mask, k]
            lag = lag_xcorr(x, r, int(case.fps))[0] if np.isfinite(raw_lag[j]) else np.nan
            rows.append((strict_accuracy(x, r), rmse(x, r), lag, 1000.0 * lag / case.fps, jitter_residual(x, r),
                         lag - raw_lag[j], *excursion(x, r)))  # fmt: skip
    a = np.array(rows, dtype=float)
    ok = np.concatenate(measurable)  # lag, lag_ms and added lag are NaN on the other rows
    with warnings.catch_warnings():  # the lag columns are all NaN where no channel has a measurable lag
        warnings.simplefilter("ignore", RuntimeWarning)
        m = np.nanmean(a[:, :7], axis=0)
    res = {k: float(v) for k, v in zip(MEAN_KEYS, m, strict=True)}
    res["excursion_max_deg"] = float(np.nanmax(a[:, 7])) if np.isfinite(a[:, 7]).any() else float("nan")
    added = a[ok, 5]
    if not ok.any():  # no channel where a lag can be measured: no lag, no penalty
        res["abs_added_lag_frames"] = 0.0
    elif np.isfinite(added).all():
        res["abs_added_lag_frames"] = float(np.mean(np.abs(added)))
    else:  # the output has no lag where the raw has one (flat or broken): the worst a point can score
        res["abs_added_lag_frames"] = float("inf")
    res["objective"] = res["rmse_deg"] + LAG_WEIGHT * max(0.0, res["abs_added_lag_frames"] - LAG_FREE)
    return res

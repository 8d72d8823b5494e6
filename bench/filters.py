"""The fair filter comparison: every filter tuned by the same search on TRAIN data, reported on TEST data.

    .venv/bin/python bench/filters.py [--json out.json] [--budget 64] [--jobs 2] [--vectorizer paper]
    .venv/bin/python bench/filters.py --cost 3     # only the per-step cost of each filter, 3 runs

Protocol (the numbers printed are only what this script measured in this run):

* Input: every filter input (``Case.raw``) comes from ``--vectorizer`` (default ``paper``, the published VA;
  ``paper-geo`` gives the same angles with geometric precision weights in their confidences). References
  never depend on it: they come from the truth, the clean skeleton through the plain ``paper`` VA, or (MSR)
  the raw angles' values, which every vectorizer name shares.
* Data, split (nothing in a TEST part is ever seen by the search):

  - ``fig6``: the paper's Fig. 6 sweep (``telearm.evaluation.scenarios``), ``paper`` noise, scored on the
    primary channels (right/left alpha) against the exact truth. TRAIN seeds 0-4, TEST seeds 100-104
    (``telearm.evaluation.runner.SPLITS``).
  - ``fig6-k1``: the same sweep and seeds with the realistic ``kinect-v1`` noise instead (reported, not tuned on
    for the defaults: a triangle sweep rewards a rigid constant-velocity model that real motion does not).
  - ``dhp19``: DHP19 Vicon arm motion with the ``kinect-v1`` noise model (the realistic preset; ``paper`` is
    calibrated to the paper's Fig. 6 and is far noisier), against the clean VA angles where they are defined
    (``groundtruth.defined_angles``, the KERAAL rule; a channel defined on under 10 % of a take's frames is
    not scored there). TRAIN
    S1_1_1, S1_1_2 with noise seed 0; TEST S1_1_3, S1_1_4 with noise seed 100
    (``groundtruth.DHP19_SPLITS``).
  - ``keraal``: the one KERAAL pair, real Kinect v2 against Vicon (``groundtruth.keraal_truth``: functional
    joint centres from the targets' poses, aligned on hand height, only the frames where an angle is defined).
    Split in time: TRAIN = the first half of the frames, TEST = the second half. Causal filters run over the
    whole recording (the first half is their warm-up), only the second half is scored.
  - ``keraal-bp``: the same KERAAL take seen by BlazePose (MediaPipe, a webcam pose estimator) against the
    same Vicon truth, the same split. Its z is not metric (docs/formats.md): Alpha, Gamma and Delta carry
    that error, which no filter removes; what differs between filters is still measured on identical input.
  - ``msr``: real Kinect v1 (MSR Action3D, 15 frames/s, ``confidence="tracked"``) against a zero-phase
    Butterworth reference of the raw angles themselves (2 Hz, ``groundtruth.zero_phase_reference``): no truth,
    so this measures smoothing and lag only. TRAIN a01_s01_e01, a05_s01_e01; TEST a01_s03_e01, a05_s03_e01,
    a09_s03_e01.

* ``holt-joints`` is the Kinect SDK's smoothing where the SDK applies it, on the joint positions before the VA
  (``HoltJointSmoother``, radii in metres; ``Case.skeleton`` is what the VA saw), with no angle filter after.
* Search: the same for every filter. Objective (lower is better), on the TRAIN part:
  ``J = RMSE + 2 * max(0, mean |added lag| - 1)`` (degrees): RMSE, with a penalty of 2 degrees per frame of
  lag beyond one frame, so that a filter cannot buy RMSE with latency. The added lag is, per channel, the
  filter's cross-correlation lag against the reference minus the raw VA's (KERAAL's alignment leaves the raw
  angles several frames off zero, differently per channel; what a filter controls is the delay it adds).
  Lags (both columns and the penalty) are taken only on channels where the raw VA's cross-correlation peak
  against the reference is at least ``LAG_MIN_PEAK`` (0.5): where the reference barely moves under the noise
  the peak is noise, and its lag anything up to the search window (DHP19 had raw "lags" of -7 to +30 frames
  for a noise model whose latency is exactly 2). No such channel in a case set: no lag, no penalty.
  Stage 1: ``budget`` (default 64) random points from the filter's stated ranges (``SPACES``; log-uniform
  for scales) with one fixed seed, plus the filter's defaults; stage 2: ``budget / 2`` points perturbed
  around the best so far (``perturb``). 97 evaluations per filter and data set. Parameters that do nothing
  at a point (``meaningful``: ``lead`` with the CP model, ``gate_reset`` without a gate) are dropped first.
  The offline smoothers (``rts``, ``zero-phase``) are tuned the same way: they are the bound.
* Reported on TEST: strict accuracy (``1 - sum|x - r| / sum|r|``), RMSE, lag (frames and ms), jitter, and
  excursion (``metrics.excursion``: how far the output leaves the reference's range within +-5 frames; it
  shows overshoot on real references, where reversals are not clean). Excursion is reported, not tuned on.
  Jitter is ``metrics.jitter_residual`` (RMS second difference of the error, degrees): the Fig. 6 truth never
  holds still, so ``metrics.jitter`` is undefined there; one jitter for every data set.
* Equal jitter (Casiez et al. 2012's method): among each filter's searched points, the one with the least
  |lag| whose TRAIN jitter is at most the tuned paper LKF's TRAIN jitter; its TEST lag and jitter are shown.
* Peers, same inputs, same run: PyPI ``OneEuroFilter`` against ``one-euro`` and ``filterpy`` against
  ``kalman`` (no gating, lead or adaptation: the algorithm both implement), with the max difference and the
  per-sample cost of each (8 channels; ratios from one run, machines are noisy).
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.angles import AngleSequence
from telearm.evaluation.groundtruth import (
    DHP19_SPLITS,
    defined_angles,
    dhp19_skeleton,
    keraal_truth,
    zero_phase_reference,
)
from telearm.evaluation.metrics import excursion, jitter_residual, lag_xcorr, rmse, strict_accuracy
from telearm.evaluation.noise import preset
from telearm.evaluation.runner import SPLITS
from telearm.evaluation.scenarios import make_scenario
from telearm.evaluation.smoothing import smoothed
from telearm.filters import make_filter
from telearm.filters.fold_kalman import FoldKalman
from telearm.skeleton import SkeletonSequence, usable
from telearm.vectorize import VECTORIZERS, make_vectorizer
from telearm.vectorize.paper import PAPER_AXIS, PaperVectorizer, angle_between

FloatArray = NDArray[np.float64]
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
LAG_WEIGHT = 2.0  # degrees of objective per frame of lag beyond LAG_FREE
LAG_FREE = 1.0  # frames of lag the objective does not penalise
LAG_MIN_PEAK = 0.5  # raw-vs-reference cross-correlation peak below which a channel's lag is not measurable
FILTERS = ("none", "paper-lkf", "one-euro", "holt", "holt-joints", "kalman", "telearm", "telearm-proj", "rts",
           "zero-phase", "zero-phase-joints")  # fmt: skip
BOUNDS = ("rts", "zero-phase", "zero-phase-joints")  # offline: what a causal filter could at best do
TUNED = FILTERS[1:]
PEERS = ("paper-lkf", "one-euro", "holt", "holt-joints", "kalman", "telearm")  # causal: what the default must beat
#: Candidates measured beside the peers, not yet in the product (docs/filters.md, "telearm-proj").
CANDIDATES = ("telearm-proj",)
MSR_TRAIN = ("a01_s01_e01", "a05_s01_e01")
MSR_TEST = ("a01_s03_e01", "a05_s03_e01", "a09_s03_e01")
INPUT: dict[str, Any] = {"vectorizer": "paper", "params": {}}  # --vectorizer: what builds every Case.raw


def input_va() -> Any:
    return make_vectorizer(INPUT["vectorizer"], **INPUT["params"])


def _kv(pair: str) -> tuple[str, Any]:
    k, sep, v = pair.partition("=")
    if not sep:
        raise SystemExit(f"--vectorizer-param expects key=value, got {pair!r}")
    try:
        return k, json.loads(v)
    except json.JSONDecodeError:
        return k, v


@dataclass(frozen=True)
class Case:
    """One filter input (cached VA output) and what to score it against."""

    name: str
    raw: AngleSequence
    truth: FloatArray  # (T, K) reference angles
    channels: tuple[int, ...]  # scored channel indices
    mask: NDArray[np.bool_]  # scored frames
    fps: float
    skeleton: SkeletonSequence | None = None  # what the VA saw: joint smoothers ("holt-joints") start here


# -- search spaces: name -> (kind, low, high); kinds: log, lin, int, choice (of low, high), opt_lin (None or lin)
SPACES: dict[str, dict[str, tuple[Any, ...]]] = {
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


def sample_space(space: dict[str, tuple[Any, ...]], rng: np.random.Generator) -> dict[str, Any]:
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


# -- data -------------------------------------------------------------------------------------------------


def _all(n: int) -> NDArray[np.bool_]:
    return np.ones(n, dtype=bool)


def fig6_cases(seeds: tuple[int, ...], noise: str = "paper") -> list[Case]:
    va = input_va()
    out = []
    for s in seeds:  # the same construction as telearm.evaluation.runner.run_scenario
        sc = make_scenario("fig6", seed=s)
        noisy = preset(noise).apply(sc.skeleton, np.random.default_rng([s, 7]))
        raw = va.sequence(noisy)
        idx = tuple(sc.truth.channels.index(c) for c in sc.primary)
        out.append(Case(f"fig6 {noise} seed {s}", raw, sc.truth.values, idx, _all(len(raw)), 30.0, noisy))
    return out


#: A DHP19 channel is scored if its clean angle is defined on at least this fraction of the frames (its Gamma
#: is undefined throughout some takes: the forearm hangs straight down).
DHP19_MIN_DEFINED = 0.1


def dhp19_cases(files: tuple[str, ...], seed: int) -> list[Case]:
    from telearm.formats import read_dhp19

    va, ref_va = input_va(), PaperVectorizer()
    out = []
    for f in files:  # the same construction as groundtruth.evaluate_mocap_noise, kinect-v1 noise
        clean = dhp19_skeleton(read_dhp19(DATA / "mocap" / "dhp19" / f))
        noisy = preset("kinect-v1").apply(clean, np.random.default_rng([seed, 11]))
        truth = defined_angles(clean, ref_va)
        raw = va.sequence(noisy)
        idx = tuple(k for k in range(truth.shape[1]) if np.isfinite(truth[:, k]).mean() >= DHP19_MIN_DEFINED)
        out.append(Case(f"dhp19 {f} noise seed {seed}", raw, truth, idx, _all(len(raw)), 30.0, noisy))
    return out


#: The KERAAL CTK recordings (``../shared/data/paired/keraal``): the Kinect v2 and BlazePose of one Vicon take.
KERAAL_KINECT = "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
KERAAL_BLAZEPOSE = "G3-BP-CTK-P1T1-Unknown-C-0.json"
KERAAL_VICON_FILE = "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"


def keraal_cases(sensor_file: str = KERAAL_KINECT) -> tuple[list[Case], list[Case], dict[str, Any]]:
    """First half / second half of one KERAAL sensor recording against the Vicon; the truth of
    groundtruth.evaluate_pair (functional joint centres, aligned, defined angles only)."""
    from telearm.formats import read_skeletons

    d = DATA / "paired" / "keraal"
    sensor = read_skeletons(d / sensor_file)
    truth, info = keraal_truth(sensor, d / KERAAL_VICON_FILE)
    raw = input_va().sequence(sensor)
    n = len(raw)
    idx = tuple(range(truth.shape[1]))
    first = np.arange(n) < n // 2
    train = [Case(f"{sensor_file} first half", raw, truth, idx, first, 30.0, sensor)]
    test = [Case(f"{sensor_file} second half", raw, truth, idx, ~first, 30.0, sensor)]
    err = raw.values - truth
    bias = {c: float(np.nanmean(err[~first, k])) for k, c in enumerate(raw.channels)}
    return train, test, {"frames": n, "test_bias_deg": bias, **info}


def msr_cases(names: tuple[str, ...]) -> list[Case]:
    from telearm.formats import read_skeletons

    va = input_va()
    out = []
    for name in names:
        s = read_skeletons(DATA / "kinect_v1" / "msr_action3d" / f"{name}_skeleton3D.txt", confidence="tracked")
        raw = va.sequence(s)
        ref = zero_phase_reference(raw.values, 15.0, 2.0)
        idx = tuple(k for k in range(ref.shape[1]) if np.isfinite(ref[:, k]).mean() > 0.5)
        out.append(Case(f"msr {name}", raw, ref, idx, _all(len(raw)), 15.0, s))
    return out


def build_data() -> dict[str, dict[str, list[Case]]]:
    dhp_seed = {"train": 0, "test": 100}
    kt, ke, info = keraal_cases()
    KERAAL_INFO.update(info)
    bt, be, _ = keraal_cases(KERAAL_BLAZEPOSE)
    return {
        "fig6": {"train": fig6_cases(SPLITS["train"]), "test": fig6_cases(SPLITS["test"])},
        "fig6-k1": {s: fig6_cases(SPLITS[s], "kinect-v1") for s in ("train", "test")},
        "dhp19": {s: dhp19_cases(DHP19_SPLITS[s], dhp_seed[s]) for s in ("train", "test")},
        "keraal": {"train": kt, "test": ke},
        "keraal-bp": {"train": bt, "test": be},
        "msr": {"train": msr_cases(MSR_TRAIN), "test": msr_cases(MSR_TEST)},
    }


KERAAL_INFO: dict[str, Any] = {}
CASES: dict[str, dict[str, list[Case]]] = {}  # filled before the worker pool forks


# -- scoring ------------------------------------------------------------------------------------------------


def _raw_lags(case: Case) -> FloatArray:
    """Per scored channel, the raw VA's own lag against the reference, NaN where its cross-correlation peak is
    below ``LAG_MIN_PEAK`` (no measurable lag there; cached per case: the entry keeps its case, so that an id
    reused by a later case is not mistaken for it)."""
    hit = _RAW_LAG.get(id(case))
    if hit is None or hit[0] is not case:
        v = case.raw.values
        pairs = [lag_xcorr(v[case.mask, k], case.truth[case.mask, k], int(case.fps)) for k in case.channels]
        hit = (case, np.array([lag if peak >= LAG_MIN_PEAK else np.nan for lag, peak in pairs]))
        _RAW_LAG[id(case)] = hit
    return hit[1]


_RAW_LAG: dict[int, tuple[Case, FloatArray]] = {}


def _zero_phase_joints(seq: SkeletonSequence, cutoff: float = 3.0) -> SkeletonSequence:
    """Every joint coordinate through the offline ``zero-phase`` smoother (usable samples only)."""
    t, j = seq.positions.shape[:2]
    ok = usable(seq.positions, seq.confidence)
    flat = np.where(ok[..., None], seq.positions, np.nan).reshape(t, 3 * j)
    conf = np.repeat(ok.astype(float), 3, axis=1)
    names = tuple(f"{n}.{a}" for n in seq.joint_set.names for a in "xyz")
    out = make_filter("zero-phase", cutoff=cutoff).run(AngleSequence(seq.timestamps, flat, conf, names)).values
    pos = np.where(ok[..., None], out.reshape(t, j, 3), seq.positions)
    return SkeletonSequence(seq.timestamps, pos, seq.confidence, seq.joint_set, seq.source)


def _projection_filtered(case: Case, params: dict[str, Any]) -> FloatArray:
    """``telearm-proj``: the ``telearm`` filter (no fold) on the VA's projection vectors, each scaled to its
    segment's length and to degrees of arc (x 180/pi, so that the angle filter's q and r ranges apply), then
    the angles of the smoothed vectors. The vectors are continuous where the angles flip or fold."""
    assert case.skeleton is not None
    sk = case.skeleton
    va = input_va()
    if not isinstance(va, PaperVectorizer):
        raise TypeError(f"telearm-proj needs the paper VA's projections, not {type(va).__name__}")
    vec, conf = va.projection_vectors(sk.positions, sk.confidence, sk.joint_set)
    comp = np.degrees(np.concatenate([vec[..., 0], vec[..., 1]], axis=1))  # (T, 2K): first parts, then second
    c = np.concatenate([conf, conf], axis=1)
    names = tuple(f"{ch}.{part}" for part in ("u", "v") for ch in va.channels)
    out = make_filter("telearm", fold_angles=False, **params).run(AngleSequence(sk.timestamps, comp, c, names))
    k = vec.shape[-2]
    return angle_between(np.stack([out.values[:, :k], out.values[:, k:]], axis=-1), PAPER_AXIS)


def _filtered(case: Case, name: str, params: dict[str, Any]) -> FloatArray:
    """The filter's output angles on one case; the ``-joints`` entries smooth the joints and re-run the VA,
    ``telearm-proj`` smooths the VA's projection vectors."""
    if name == "telearm-proj":
        return _projection_filtered(case, params)
    if not name.endswith("-joints"):
        return make_filter(name, **params).run(case.raw).values
    assert case.skeleton is not None
    va = input_va()
    if name == "holt-joints":  # the CLI's and the evaluation's joint stage, no angle filter after it
        rest = {k: v for k, v in params.items() if k != "preset"}
        spec = f"holt:{params.get('preset', 'default')}"
        return smoothed(case.skeleton, case.raw, va, "none", {}, spec, rest).values
    return make_filter("none").run(va.sequence(_zero_phase_joints(case.skeleton, **params))).values


def score(cases: list[Case], name: str, params: dict[str, Any]) -> dict[str, float]:
    """Mean over cases and scored channels of strict accuracy, RMSE, lag, added lag, jitter and excursion
    (``metrics.excursion``; its max is the largest over all channels and cases)."""
    rows, measurable = [], []
    for case in cases:
        out = _filtered(case, name, params)
        raw_lag = _raw_lags(case)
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
    keys = ("strict_accuracy", "rmse_deg", "lag_frames", "lag_ms", "jitter_deg", "added_lag_frames",
            "excursion_mean_deg")  # fmt: skip
    res = {k: float(v) for k, v in zip(keys, m, strict=True)}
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


def perturb(space: dict[str, tuple[Any, ...]], p: dict[str, Any], rng: np.random.Generator) -> dict[str, Any]:
    """A point near ``p`` (stage 2 of the search): log-scales x exp(N(0, 0.4)), linear ones +- 10 % of range,
    integers +- 2, choices kept; clipped to the stated range."""
    out = dict(p)
    for k, (kind, lo, hi) in space.items():
        v = p.get(k)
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
    space: dict[str, tuple[Any, ...]], evaluate: Callable[[dict[str, Any]], dict[str, Any]], seed: int, budget: int
) -> list[dict[str, Any]]:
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
    drop = set()
    if base == "telearm" and p.get("model", FoldKalman().model) == "cp":
        drop.add("lead")
    if p.get("gate", getattr(make_filter(base), "gate", None)) is None:
        drop |= {"gate_reset", "gate_mode"}
    elif base == "kalman" and p.get("gate_mode", "reject") == "inflate":
        drop.add("gate_reset")  # an inflated sample is taken in, never rejected: nothing to count
    return {k: v for k, v in p.items() if k not in drop}


def tune(task: tuple[str, str, int]) -> dict[str, Any]:
    """Random search on TRAIN (same budget and seed for every filter), refined around the best, then TEST."""
    dataset, name, budget = task

    def evaluate(p: dict[str, Any]) -> dict[str, Any]:
        p = meaningful(name, p)
        try:
            m = score(CASES[dataset]["train"], name, p)
        except ValueError as e:  # a point outside a filter's valid range: count it, report it
            m = {"objective": float("inf"), "error": str(e)}
        return {"params": p, "train": m, "objective": m["objective"]}

    samples = search(SPACES[name], evaluate, 20240, budget)
    best = samples[0]
    test = score(CASES[dataset]["test"], name, best["params"])
    return {"dataset": dataset, "filter": name, "params": best["params"], "train": best["train"],
            "test": test, "samples": samples}  # fmt: skip


#: The data sets one-for-all parameter sets are chosen on: DHP19 (real human motion from Vicon with the realistic
#: kinect-v1 noise model, an exact truth) and KERAAL (a real Kinect v2 against Vicon functional joint centres,
#: defined angles only: the only real sensor error here). Reported on every set, chosen on these: the Fig. 6
#: sweep's ``paper`` noise is calibrated to the paper's raw score and far noisier than a real Kinect (and the
#: sweep, under either noise, rewards a rigid constant-velocity model that real motion does not); MSR's
#: reference is the raw angles' own 2 Hz low-pass, which rewards a 2 Hz low-pass by construction; KERAAL's
#: BlazePose has a non-metric z, whose channels correlate too poorly with Vicon for its lags to mean much
#: (a filter can win there by offsetting a per-channel delay). (KERAAL was
#: left out while its truth was built from target-to-target stand-ins, tens of degrees off the Kinect for whole
#: seconds: a Holt joint set chosen on it then drifted toward Vicon's biased value on the demo recording.)
JOINT_SETS = ("dhp19", "keraal")


def tune_joint(name: str, budget: int) -> dict[str, Any]:
    """One parameter set for every data set (how ``telearm``'s defaults are chosen): the same search, on the
    mean over :data:`JOINT_SETS` of the TRAIN objective relative to the raw VA's, ``mean_d J_d(p) / J_d(none)``;
    reported on every data set's TEST part."""
    ref = {d: score(CASES[d]["train"], "none", {})["objective"] for d in JOINT_SETS}

    def evaluate(p: dict[str, Any]) -> dict[str, Any]:
        p = meaningful(name, p)
        per = {d: score(CASES[d]["train"], name, p)["objective"] / ref[d] for d in JOINT_SETS}
        return {"params": p, "relative_objective": per, "objective": float(np.mean(list(per.values())))}

    samples = search(SPACES[name], evaluate, 20241, budget)
    best = samples[0]
    defaults = next(s for s in samples if not s["params"])
    return {"filter": name, "params": best["params"], "train_objective": best["objective"],
            "defaults_train_objective": defaults["objective"],
            "test": {d: score(CASES[d]["test"], name, best["params"]) for d in CASES},
            "defaults_test": {d: score(CASES[d]["test"], name, {}) for d in CASES}}  # fmt: skip


# -- peers and cost -----------------------------------------------------------------------------------------


def _best_time(fn: Callable[[], object], repeat: int = 3) -> float:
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
            "ours_us_per_sample": 1e6 * _best_time(lambda: ours_f.run(seq)) / n,
            f"{peer}_us_per_sample": 1e6 * _best_time(run_peer) / n}  # fmt: skip


def peers(results: dict[tuple[str, str], dict[str, Any]]) -> dict[str, Any]:
    """PyPI OneEuroFilter and filterpy on the fig6 TEST seed 100 input, with fig6-tuned parameters."""
    case = CASES["fig6"]["test"][0]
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
        from OneEuroFilter import OneEuroFilter as PyPIOneEuro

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
        from filterpy.kalman import KalmanFilter as FPKalman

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
    for name in ("none", "paper-lkf", "one-euro", "holt", "kalman", "telearm"):
        f = make_filter(name, **(results[("fig6", name)]["params"] if ("fig6", name) in results else {}))

        def loop(f: Any = f) -> None:  # what a live loop does: one step per frame, nothing else
            f.reset()
            for ti, vi, ci in rows:
                f.step(ti, vi, ci)

        cost[name] = 1e6 * _best_time(loop) / n
    out["us_per_sample_tuned"] = cost
    return out


def equal_jitter(results: dict[tuple[str, str], dict[str, Any]], dataset: str) -> dict[str, Any]:
    """Each filter's least-|lag| searched point with TRAIN jitter <= the tuned paper LKF's; shown on TEST."""
    level = results[(dataset, "paper-lkf")]["train"]["jitter_deg"]
    out: dict[str, Any] = {"lkf_train_jitter_deg": level, "filters": {}}
    for name in ("one-euro", "holt", "holt-joints", "kalman", "telearm"):
        ok = [s for s in results[(dataset, name)]["samples"]
              if s["train"].get("jitter_deg", np.inf) <= level]  # fmt: skip
        if not ok:
            out["filters"][name] = {"reached": False}
            continue
        pick = min(ok, key=lambda s: s["train"]["abs_added_lag_frames"])
        out["filters"][name] = {"reached": True, "params": pick["params"], "train": pick["train"],
                                "test": score(CASES[dataset]["test"], name, pick["params"])}  # fmt: skip
    out["filters"]["paper-lkf"] = {"reached": True, "params": results[(dataset, "paper-lkf")]["params"],
                                   "train": results[(dataset, "paper-lkf")]["train"],
                                   "test": results[(dataset, "paper-lkf")]["test"]}  # fmt: skip
    return out


# -- main ---------------------------------------------------------------------------------------------------


def _fmt_params(p: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}" for k, v in p.items()) or "defaults"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write every number to this JSON file")
    ap.add_argument("--budget", type=int, default=64, help="random points per filter (plus its defaults)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--vectorizer", default="paper", choices=sorted(VECTORIZERS),
                    help="what computes the filters' input angles and confidences (references never change)")
    ap.add_argument("--vectorizer-param", action="append", default=[], metavar="K=V",
                    help="a field of that vectorizer, e.g. geometric_floor=0.1; repeatable")
    ap.add_argument("--cost", type=int, metavar="RUNS", help="only the per-step cost of each filter, RUNS times")
    args = ap.parse_args(argv)
    if args.cost:
        costs = cost_only(args.cost)
        if args.json:
            args.json.write_text(json.dumps({"us_per_step_defaults": costs}, indent=1))
        return 0
    INPUT.update(vectorizer=args.vectorizer, params=dict(_kv(p) for p in args.vectorizer_param))
    t0 = time.perf_counter()
    CASES.update(build_data())
    print(f"data built in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    tasks = [(d, f, args.budget) for d in CASES for f in TUNED]
    results: dict[tuple[str, str], dict[str, Any]] = {}
    ctx = mp.get_context("fork")
    with ctx.Pool(args.jobs) as pool:
        for r in pool.imap_unordered(tune, tasks):
            results[(r["dataset"], r["filter"])] = r
    for d in CASES:
        m = score(CASES[d]["test"], "none", {})
        results[(d, "none")] = {"dataset": d, "filter": "none", "params": {}, "test": m,
                                "train": score(CASES[d]["train"], "none", {}), "samples": []}  # fmt: skip
    print(f"search done at {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    hdr = f"{'data':7} {'filter':11} {'strict':>7} {'RMSE':>7} {'lag fr':>7} {'lag ms':>7} {'jitter':>7}  params"
    va = f"{args.vectorizer} VA" + (f" {INPUT['params']}" if INPUT["params"] else "")
    print(f"TEST results (input: {va}; tuned on TRAIN; see the module docstring for the split).")
    print("lag: filtered vs reference;", end=" ")
    print("+lag: the lag the filter adds to the raw VA's, per channel (KERAAL's raw is not at lag 0).")
    print("exc: excursion beyond the reference's range within +-5 frames, mean / max (metrics.excursion).")
    print(hdr.replace("jitter", "+lag fr  jitter   exc mean/max"))
    for d in CASES:
        for f in FILTERS:
            r = results[(d, f)]
            m = r["test"]
            print(f"{d:7} {f:17} {m['strict_accuracy']:7.3f} {m['rmse_deg']:7.2f} {m['lag_frames']:7.2f} "
                  f"{m['lag_ms']:7.1f} {m['added_lag_frames']:7.2f} {m['jitter_deg']:7.3f} "
                  f"{m['excursion_mean_deg']:6.2f}/{m['excursion_max_deg']:6.1f}  "
                  f"{_fmt_params(r['params'])}")  # fmt: skip
        print()
    print("KERAAL test half: mean raw VA error vs Vicon per channel (deg; a filter cannot remove it):")
    print("  " + ", ".join(f"{c} {b:+.1f}" for c, b in KERAAL_INFO["test_bias_deg"].items()))
    print(f"  alignment: {KERAAL_INFO['alignment']}")
    print("  joint centre residuals (mm): " + ", ".join(
        f"{j} {v:.1f}" for j, v in KERAAL_INFO["joint_centre_residual_mm"].items()))
    print("  frames scored (angle defined; whole recording): " + ", ".join(
        f"{c} {v:.0%}" for c, v in KERAAL_INFO["defined_fraction"].items()))

    eq = {d: equal_jitter(results, d) for d in ("fig6", "keraal")}
    print("\nEqual jitter: least-lag searched point with TRAIN jitter <= the tuned paper LKF's; TEST numbers")
    for d, e in eq.items():
        print(f"{d}: paper-lkf TRAIN jitter {e['lkf_train_jitter_deg']:.3f} deg")
        for f, v in e["filters"].items():
            if not v["reached"]:
                print(f"  {f:10} never reached that jitter in its search")
                continue
            m = v["test"]
            print(f"  {f:10} lag {m['lag_frames']:6.2f} fr ({m['lag_ms']:6.1f} ms)  jitter {m['jitter_deg']:.3f}  "
                  f"RMSE {m['rmse_deg']:6.2f}  {_fmt_params(v['params'])}")  # fmt: skip

    with ctx.Pool(args.jobs) as pool:  # one parameter set per filter for all data: what a user gets untuned
        tasks_joint = [(f, args.budget) for f in (*PEERS, *CANDIDATES)]
        joints = {r["filter"]: r for r in pool.starmap(tune_joint, tasks_joint)}
    joint = joints["telearm"]
    print("\nOne parameter set per filter for all data (searched on the TRAIN parts of " + ", ".join(JOINT_SETS))
    print("at once; J: objective relative to the raw VA's, mean over those). TEST strict/RMSE/+lag frames:")
    for f, j in joints.items():
        head = f"  {f:11} J {j['train_objective']:.3f} (defaults {j['defaults_train_objective']:.3f})  "
        print(head + "  ".join(
            f"{d} {m['strict_accuracy']:.3f}/{m['rmse_deg']:.2f}/{m['added_lag_frames']:+.2f}"
            for d, m in j["test"].items()) + f"  {_fmt_params(j['params'])}")  # fmt: skip
    print("  (telearm's filter defaults: " + "  ".join(
        f"{d} {m['strict_accuracy']:.3f}/{m['rmse_deg']:.2f}/{m['added_lag_frames']:+.2f}"
        for d, m in joint["defaults_test"].items()) + ")")  # fmt: skip

    pr = peers(results)
    print(f"\nPeers on {pr['input']} ({pr['frames']} frames x {pr['channels']} channels), same inputs, same run:")
    for f in ("one-euro", "kalman"):
        v = pr[f]
        if "error" in v:
            print(f"  {f}: peer not importable ({v['error']})")
            continue
        peer_key = next(k for k in v if k.endswith("_us_per_sample") and not k.startswith("ours"))
        print(f"  {f:9} max |ours - {peer_key.split('_us')[0]}| = {v['max_abs_diff_deg']:.2e} deg;  "
              f"us/sample ours {v['ours_us_per_sample']:.1f}, theirs {v[peer_key]:.1f} "
              f"(x{v[peer_key] / v['ours_us_per_sample']:.1f})")  # fmt: skip
    print("  us per 8-channel sample (run over the sequence, tuned params): "
          + ", ".join(f"{k} {u:.1f}" for k, u in pr["us_per_sample_tuned"].items()))  # fmt: skip

    dflt, dcost = default_results(), default_cost()
    print("\nThe default (no --filter: telearm with its shipped parameters), TEST:")
    print("  " + "  ".join(f"{d} {m['strict_accuracy']:.3f}/{m['rmse_deg']:.2f}/{m['added_lag_frames']:+.2f}"
                           for d, m in dflt.items()) + "   (strict/RMSE/+lag fr)")  # fmt: skip
    per_channel = keraal_channels(results)
    print("\nKERAAL TEST RMSE per channel (deg; peers and bounds tuned on KERAAL TRAIN):")
    names = list(next(iter(per_channel.values())))
    print(f"  {'':17}" + "".join(f"{c:>12}" for c in names))
    for label, row in per_channel.items():
        print(f"  {label:17}" + "".join(f"{row[c]:12.2f}" for c in names))
    goals = check_goals(results, dflt, dcost)
    print("\nGoals (the default, TEST data; peers tuned per data set on TRAIN):")
    for g, v in goals.items():
        print(f"  {'MET ' if v['met'] else 'MISS'} {g}: {v['detail']}")
    print(f"\ntotal {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    if args.json:
        payload = {
            "protocol": {"vectorizer": args.vectorizer, "vectorizer_params": INPUT["params"],
                         "objective": f"RMSE + {LAG_WEIGHT} * max(0, |lag| - {LAG_FREE})", "budget": args.budget,
                         "spaces": {k: {p: list(r) for p, r in v.items()} for k, v in SPACES.items()},
                         "splits": {d: {s: [c.name for c in cs] for s, cs in v.items()}
                                    for d, v in CASES.items()}},
            "results": {f"{d}/{f}": r for (d, f), r in results.items()},
            "keraal": KERAAL_INFO, "keraal_channels": per_channel,
            "equal_jitter": eq, "peers": pr, "goals": goals, "one_set_for_all_data": joints,
            "default": {"filter": DEFAULT, "test": dflt, "us_per_frame": dcost},
        }  # fmt: skip
        args.json.write_text(json.dumps(payload, indent=1, default=str))
    return 0


#: What the CLI runs with no --filter (telearm.cli.DEFAULT_FILTER): the shipped parameters, never searched here,
#: so every data set's TEST part is data it was not tuned on.
DEFAULT = ("telearm", {})


def default_results() -> dict[str, dict[str, float]]:
    return {d: score(CASES[d]["test"], DEFAULT[0], DEFAULT[1]) for d in CASES}


def default_cost() -> float:
    """Microseconds per 8-channel step of the default filter with its shipped parameters (``step_cost``)."""
    return step_cost(*DEFAULT)


def step_cost(name: str, params: dict[str, Any], repeat: int = 3) -> float:
    """Microseconds per 8-channel step of a filter, stepping the fig6 TEST seed 100 input (jittered clock) as a
    live loop does, best of ``repeat`` runs over its 800 frames."""
    raw = CASES["fig6"]["test"][0].raw
    rows = [(float(raw.timestamps[i]), raw.values[i].copy(), raw.confidence[i].copy()) for i in range(len(raw))]
    f = make_filter(name, **params)

    def loop() -> None:
        f.reset()
        for ti, vi, ci in rows:
            f.step(ti, vi, ci)

    return 1e6 * _best_time(loop, repeat) / len(rows)


def cost_only(runs: int) -> dict[str, list[float]]:
    """``--cost``: the step loop of every causal filter at its defaults, ``runs`` times in turn (each best of 5),
    with each one's ratio to ``kalman`` in the same run: the comparison that survives a noisy machine."""
    CASES["fig6"] = {"test": fig6_cases(SPLITS["test"][:1])}
    names = ("none", "paper-lkf", "one-euro", "holt", "kalman", "telearm")
    out: dict[str, list[float]] = {n: [] for n in names}
    for _ in range(runs):
        for n in names:
            out[n].append(step_cost(n, {}, repeat=5))
    print("us per 8-channel step at defaults (fig6 TEST seed 100), per run; ratio to kalman in the same run")
    for n in names:
        ratios = [v / k for v, k in zip(out[n], out["kalman"], strict=True)]
        times = "  ".join(f"{v:6.1f}" for v in out[n])
        print(f"  {n:10} {times}   x" + " x".join(f"{r:.2f}" for r in ratios))
    return out


def _channel_rmse(err: FloatArray) -> float:
    """The bench's RMSE of an error table (frames x channels): per-channel RMSE, then the mean (a resample may
    leave a sparsely scored channel, KERAAL's Gamma, without frames: it is left out of that mean)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # "mean of empty slice" for such a channel
        return float(np.nanmean(np.sqrt(np.nanmean(err**2, axis=0))))


def rmse_difference_ci(
    err_a: FloatArray, err_b: FloatArray, block: int = 15, n: int = 2000, seed: int = 0
) -> tuple[float, float, float]:
    """RMSE(a) - RMSE(b) on the frames and channels where both are scored, and its 95 % interval from a
    circular block bootstrap over frames (blocks of ``block`` frames, half a second at 30/s, keep the errors'
    autocorrelation; circular, so that the first and last frames weigh as much as the others): how far apart
    two filters' RMSEs on one short recording really are. A resample that misses a channel the recording
    scores (KERAAL's Gamma is scored on a few dozen frames) is not the same quantity and is drawn again."""
    both = np.isfinite(err_a) & np.isfinite(err_b)
    scored = both.any(axis=0)
    a = np.where(both, err_a, np.nan)[:, scored]
    b = np.where(both, err_b, np.nan)[:, scored]
    t = a.shape[0]
    block = max(1, min(block, t))
    rng = np.random.default_rng(seed)
    diffs: list[float] = []
    while len(diffs) < n:
        starts = rng.integers(0, t, size=-(-t // block))
        i = ((starts[:, None] + np.arange(block)) % t).reshape(-1)[:t]
        if np.isfinite(a[i]).any(axis=0).all():
            diffs.append(_channel_rmse(a[i]) - _channel_rmse(b[i]))
    lo, hi = np.percentile(diffs, [2.5, 97.5])
    return _channel_rmse(a) - _channel_rmse(b), float(lo), float(hi)


def keraal_intervals(results: dict[tuple[str, str], dict[str, Any]]) -> dict[str, tuple[float, float, float]]:
    """The default's KERAAL TEST RMSE minus raw's and minus each tuned peer's, with 95 % bootstrap intervals."""
    case = CASES["keraal"]["test"][0]
    ch = list(case.channels)

    def err(name: str, params: dict[str, Any]) -> FloatArray:
        return (_filtered(case, name, params)[case.mask][:, ch] - case.truth[case.mask][:, ch]).astype(float)

    mine = err(*DEFAULT)
    out = {"raw": rmse_difference_ci(mine, err("none", {}))}
    for f in PEERS:
        out[f] = rmse_difference_ci(mine, err(f, results[("keraal", f)]["params"]))
    return out


def keraal_channels(results: dict[tuple[str, str], dict[str, Any]]) -> dict[str, dict[str, float]]:
    """KERAAL TEST RMSE per channel (degrees) of raw, the default and each tuned peer and bound: where the
    default wins or loses against them."""
    case = CASES["keraal"]["test"][0]
    runs = {"raw": ("none", {}), "default": DEFAULT}
    runs.update({f: (f, results[("keraal", f)]["params"]) for f in (*PEERS, *BOUNDS)})
    out = {}
    for label, (name, params) in runs.items():
        x = _filtered(case, name, params)
        out[label] = {case.raw.channels[k]: rmse(x[case.mask, k], case.truth[case.mask, k]) for k in case.channels}
    return out


def check_goals(results: dict[tuple[str, str], dict[str, Any]], dflt: dict[str, dict[str, float]],
                cost: float) -> dict[str, Any]:  # fmt: skip
    f6 = dflt["fig6"]
    ke = {f: results[("keraal", f)]["test"] for f in FILTERS}
    tel = dflt["keraal"]
    peers_rmse = {f: ke[f]["rmse_deg"] for f in PEERS}
    peers_lag = {f: ke[f]["added_lag_frames"] for f in PEERS}
    bound = min(ke[b]["rmse_deg"] for b in BOUNDS)
    ci = keraal_intervals(results)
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


if __name__ == "__main__":
    raise SystemExit(main())

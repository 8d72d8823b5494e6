"""The bench's cases: every data set's TRAIN and TEST parts, built once per run (the split is in
``bench/filters.py``'s docstring)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.evaluation.groundtruth import (
    DHP19_SPLITS,
    defined_angles,
    dhp19_skeleton,
    keraal_truth,
    zero_phase_reference,
)
from telearm.evaluation.noise import preset
from telearm.evaluation.runner import SPLITS
from telearm.evaluation.scenarios import make_scenario
from telearm.vectorize.paper import PaperVectorizer

from .context import BenchContext, Case, CaseSets

MSR_TRAIN = ("a01_s01_e01", "a05_s01_e01")
MSR_TEST = ("a01_s03_e01", "a05_s03_e01", "a09_s03_e01")
#: A DHP19 channel is scored if its clean angle is defined on at least this fraction of the frames (its Gamma
#: is undefined throughout some takes: the forearm hangs straight down).
DHP19_MIN_DEFINED = 0.1
#: DHP19's noise seed per split.
DHP19_NOISE_SEED = {"train": 0, "test": 100}
#: The KERAAL CTK recordings (``../shared/data/paired/keraal``): the Kinect v2 and BlazePose of one Vicon take.
KERAAL_KINECT = "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
KERAAL_BLAZEPOSE = "G3-BP-CTK-P1T1-Unknown-C-0.json"
KERAAL_VICON_FILE = "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"


def _all(n: int) -> NDArray[np.bool_]:
    return np.ones(n, dtype=bool)


def fig6_cases(ctx: BenchContext, seeds: tuple[int, ...], noise: str = "paper") -> list[Case]:
    va = ctx.input_va()
    out = []
    for s in seeds:  # the same construction as telearm.evaluation.runner.run_scenario
        sc = make_scenario("fig6", seed=s)
        noisy = preset(noise).apply(sc.skeleton, np.random.default_rng([s, 7]))
        raw = va.sequence(noisy)
        idx = tuple(sc.truth.channels.index(c) for c in sc.primary)
        out.append(Case(f"fig6 {noise} seed {s}", raw, sc.truth.values, idx, _all(len(raw)), 30.0, noisy))
    return out


def dhp19_cases(ctx: BenchContext, files: tuple[str, ...], seed: int) -> list[Case]:
    from telearm.formats import read_dhp19

    va, ref_va = ctx.input_va(), PaperVectorizer()
    out = []
    for f in files:  # the same construction as groundtruth.evaluate_mocap_noise, kinect-v1 noise
        clean = dhp19_skeleton(read_dhp19(ctx.data_dir / "mocap" / "dhp19" / f))
        noisy = preset("kinect-v1").apply(clean, np.random.default_rng([seed, 11]))
        truth = defined_angles(clean, ref_va)
        raw = va.sequence(noisy)
        idx = tuple(k for k in range(truth.shape[1]) if np.isfinite(truth[:, k]).mean() >= DHP19_MIN_DEFINED)
        out.append(Case(f"dhp19 {f} noise seed {seed}", raw, truth, idx, _all(len(raw)), 30.0, noisy))
    return out


def keraal_cases(
    ctx: BenchContext, sensor_file: str = KERAAL_KINECT
) -> tuple[list[Case], list[Case], dict[str, Any]]:
    """First half / second half of one KERAAL sensor recording against the Vicon; the truth of
    groundtruth.evaluate_pair (functional joint centres, aligned, defined angles only)."""
    from telearm.formats import read_skeletons

    d = ctx.data_dir / "paired" / "keraal"
    sensor = read_skeletons(d / sensor_file)
    truth, info = keraal_truth(sensor, d / KERAAL_VICON_FILE)
    raw = ctx.input_va().sequence(sensor)
    n = len(raw)
    idx = tuple(range(truth.shape[1]))
    first = np.arange(n) < n // 2
    train = [Case(f"{sensor_file} first half", raw, truth, idx, first, 30.0, sensor)]
    test = [Case(f"{sensor_file} second half", raw, truth, idx, ~first, 30.0, sensor)]
    err = raw.values - truth
    bias = {c: float(np.nanmean(err[~first, k])) for k, c in enumerate(raw.channels)}
    return train, test, {"frames": n, "test_bias_deg": bias, **info.to_json()}


def msr_cases(ctx: BenchContext, names: tuple[str, ...]) -> list[Case]:
    from telearm.formats import read_skeletons

    va = ctx.input_va()
    out = []
    for name in names:
        path = ctx.data_dir / "kinect_v1" / "msr_action3d" / f"{name}_skeleton3D.txt"
        s = read_skeletons(path, confidence="tracked")
        raw = va.sequence(s)
        ref = zero_phase_reference(raw.values, 15.0, 2.0)
        idx = tuple(k for k in range(ref.shape[1]) if np.isfinite(ref[:, k]).mean() > 0.5)
        out.append(Case(f"msr {name}", raw, ref, idx, _all(len(raw)), 15.0, s))
    return out


def build_data(ctx: BenchContext) -> tuple[CaseSets, dict[str, Any]]:
    """Every data set's cases, and what the KERAAL (Kinect v2) truth reported about itself."""
    kt, ke, info = keraal_cases(ctx)
    bt, be, _ = keraal_cases(ctx, KERAAL_BLAZEPOSE)
    cases = {
        "fig6": {"train": fig6_cases(ctx, SPLITS["train"]), "test": fig6_cases(ctx, SPLITS["test"])},
        "fig6-k1": {s: fig6_cases(ctx, SPLITS[s], "kinect-v1") for s in ("train", "test")},
        "dhp19": {s: dhp19_cases(ctx, DHP19_SPLITS[s], DHP19_NOISE_SEED[s]) for s in ("train", "test")},
        "keraal": {"train": kt, "test": ke},
        "keraal-bp": {"train": bt, "test": be},
        "msr": {"train": msr_cases(ctx, MSR_TRAIN), "test": msr_cases(ctx, MSR_TEST)},
    }
    return cases, info

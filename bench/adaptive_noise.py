"""Candidates for the default filter's online noise estimate (``adapt_frames``), side by side in one run.

    .venv/bin/python bench/adaptive_noise.py [--json out.json] [--quick] [--filter-bench] [--cost REPEAT]

Per candidate (``FoldKalman`` parameters on top of the default's, on the kinematic retargeter's direction
filter): KERAAL CTK pose fidelity (pooled median / RMS / p90, raw Kinect floor beside it), the mocap fed as
perfect input (KERAAL CTK Vicon and DHP19's TRAIN takes: RMS on reachable frames, flips), and DHP19's TRAIN
takes with the ``kinect-v1`` and ``paper`` noise models. Only tuning data: DHP19's TEST takes are not read.

``--filter-bench``: the filter bench's objective J (``filterbench.scoring.score``) of the ``telearm`` filter on the
paper's VA angles, today's parameters against each candidate in degrees (components are radians of arc for
small steps: ``q`` and ``r`` times (180/pi)^2), TRAIN and TEST of every data set. ``--cost REPEAT``: the
default pipeline's per-frame ``process()`` (kinematic retargeter), today's filter and each candidate,
interleaved pass by pass in one run (compare the ratio, not the microseconds).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from telearm.evaluation import pose_fidelity as pf
from telearm.evaluation.groundtruth import DHP19_SPLITS, dhp19_skeleton, vicon_joint_skeleton
from telearm.formats import read_dhp19, read_keraal_vicon, read_keraal_vicon_orientations

ROOT = Path(__file__).resolve().parents[1]
ROBOT = ROOT / "robots" / "telebot.toml"
KERAAL = ROOT / "data" / "keraal"
KINECT = KERAAL / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
VICON = KERAAL / "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"
DHP19 = ROOT.parent / "shared" / "data" / "mocap" / "dhp19"

#: name -> FoldKalman parameters beside the default's (the kinematic path adds fold_angles=False itself)
CANDIDATES: dict[str, dict[str, Any]] = {
    "fixed r (today)": {},
    # q and r in the direction components' units (1 degree ~ 0.0175): r adapts from 0.01 within [1e-6, 1]
    # (adapt_bounds as FoldKalman's default, given here so the figures do not move with it)
    **{
        f"adapt {n}, q {q:g}": {"q": q, "r": 0.01, "adapt_frames": n, "adapt_bounds": (1e-4, 100.0)}
        for q, n in ((0.5, 30), (1.0, 30), (1.0, 100))
    },
    "adapt 30, q 1, gate 3": {"q": 1.0, "r": 0.01, "adapt_frames": 30, "adapt_bounds": (1e-4, 100.0), "gate": 3.0},
    "adapt 30, q 1, r >= 1e-3": {"q": 1.0, "r": 0.01, "adapt_frames": 30, "adapt_bounds": (0.1, 100.0)},
}


def _summary(e: Any) -> dict[str, float]:
    j = e.to_json()
    return {k: round(float(j[k]), 2) for k in ("median_deg", "rms_deg", "p90_deg")}


def run(candidates: dict[str, dict[str, Any]], quick: bool) -> dict[str, Any]:
    vicon, _ = vicon_joint_skeleton(read_keraal_vicon(VICON), read_keraal_vicon_orientations(VICON))
    perfect = {"CTK Vicon": vicon}
    train = DHP19_SPLITS["train"][:1] if quick else DHP19_SPLITS["train"]
    if DHP19.is_dir():
        for name in train:
            perfect[f"DHP19 {name}"] = dhp19_skeleton(read_dhp19(DHP19 / name))
    out: dict[str, Any] = {}
    for label, params in candidates.items():
        print(f"{label}: CTK", file=sys.stderr, flush=True)
        row: dict[str, Any] = {}
        k = pf.evaluate_pose_pair(KINECT, VICON, ROBOT, retargets=("kinematic",), params=params)
        row["CTK"] = _summary(k.rows["kinematic"].score.pooled)
        row["CTK raw"] = _summary(k.rows["kinect"].score.pooled)
        for name, seq in perfect.items():
            r = pf.evaluate_perfect_input(seq, ROBOT, "kinematic", pf.DEFAULT_FILTER, params)
            row[f"perfect {name}"] = {"rms_deg": round(r.reachable.pooled.rms_deg, 2), "flips": r.flips}
        if DHP19.is_dir():
            for noise in ("kinect-v1", "paper"):
                for name in train:
                    n = pf.evaluate_pose_mocap_noise(DHP19 / name, ROBOT, ("kinematic",), noise=noise,
                                                     params=params)  # fmt: skip
                    row[f"DHP19 {name} {noise}"] = _summary(n.rows["kinematic"].score.pooled)
                    row[f"DHP19 {name} {noise} raw"] = _summary(n.rows["noisy"].score.pooled)
        out[label] = row
        print(json.dumps({label: row}), flush=True)
    return out


def in_degrees(params: dict[str, Any]) -> dict[str, Any]:
    """A candidate's parameters for the paper's angles: q and r from direction components to degrees."""
    scale = (180.0 / math.pi) ** 2
    return params | {k: params[k] * scale for k in ("q", "r") if k in params}


def filter_bench(candidates: dict[str, dict[str, Any]]) -> dict[str, Any]:
    from filterbench.context import BenchContext
    from filterbench.data import build_data
    from filterbench.scoring import score

    ctx = BenchContext()
    ctx.cases, ctx.keraal_info = build_data(ctx)
    out: dict[str, Any] = {}
    for label, params in candidates.items():
        p = in_degrees(params)
        out[label] = {
            f"{d} {part}": round(score(ctx, ctx.cases[d][part], "telearm", p)["objective"], 3)
            for d in ctx.cases
            for part in ("train", "test")
        }
        print(json.dumps({label: out[label]}), flush=True)
    return out


def cost(candidates: dict[str, dict[str, Any]], repeat: int) -> dict[str, Any]:
    from telearm.cli import DEMO_RECORDING
    from telearm.cli.options import PipelineSpec, build_pipeline
    from telearm.formats import read_skeletons

    frames = list(read_skeletons(DEMO_RECORDING))
    pipes = {
        label: build_pipeline(PipelineSpec(robot=str(ROBOT), retarget="kinematic", params=params))
        for label, params in candidates.items()
    }
    took: dict[str, list[float]] = {k: [] for k in pipes}
    for _ in range(repeat):
        for label, pipe in pipes.items():
            pipe.reset()
            for sk in frames:
                t0 = time.perf_counter()
                pipe.process(sk)
                took[label].append(time.perf_counter() - t0)
    base = float(np.median(took[next(iter(took))]))
    return {
        k: {"median_us": round(float(np.median(v)) * 1e6, 1), "ratio": round(float(np.median(v)) / base, 3)}
        for k, v in took.items()
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=None)
    ap.add_argument("--quick", action="store_true", help="one DHP19 TRAIN take instead of all")
    ap.add_argument("--filter-bench", action="store_true", help="only the filter bench's J on the paper's angles")
    ap.add_argument("--cost", type=int, default=0, metavar="REPEAT", help="only the per-frame cost")
    args = ap.parse_args()
    if args.filter_bench or args.cost:
        res = filter_bench(CANDIDATES) if args.filter_bench else cost(CANDIDATES, args.cost)
        print(json.dumps(res, indent=1))
        if args.json:
            Path(args.json).write_text(json.dumps(res, indent=1))
        return
    res = run(CANDIDATES, args.quick)
    for label, row in res.items():
        print(f"\n{label}")
        for case, v in row.items():
            print(f"  {case:32s} {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()

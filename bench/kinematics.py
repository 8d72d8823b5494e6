"""Inverse kinematics on a real recording: per-frame cost beside the paper's VA, and how well each robot follows.

    .venv/bin/python bench/kinematics.py [--input FILE] [--repeat 5] [--json out.json] [--results FILE.md]

For every frame of the recording (default: the bundled KERAAL Kinect take) the operator's upper arm and
forearm directions in the body frame are solved for each robot's arms, frame after frame from the previous
solution (as the pipeline does). Printed per robot: microseconds per frame for both arms (mean, median, p99;
per frame the best of --repeat runs), the paper's VA on the same frames one at a time for scale, the direction
error of the solution (forward kinematics against the operator's segments: median, p90, max over both arms'
upper arms and forearms), the share of arm-frames out of reach, and flips: frames where a robot segment turns
by more than 30 degrees while the operator's turns by less than 5 (issue 12's definition). Timings are
wall-clock on a shared machine: compare rows of one run, not across runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from telearm.formats import read_skeletons
from telearm.kinematics import RobotModel, load_robot_model, solve_path
from telearm.skeleton import SkeletonSequence
from telearm.vectorize.paper import PaperVectorizer, body_rotation

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
ROBOTS = {"telebot": ROOT / "robots" / "telebot.toml", "poppy": ROOT / "robots" / "poppy_humanoid" / "poppy.toml"}


def operator_segments(seq: SkeletonSequence) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Unit upper-arm and forearm directions (T, 3) per arm, in the body frame the paper's VA uses."""

    def joint(name: str) -> np.ndarray:
        return seq.positions[:, seq.joint_set.names.index(name)]

    R = body_rotation(joint("ShoulderLeft"), joint("ShoulderRight"), joint("SpineShoulder"), joint("SpineBase"))
    out = {}
    for side, cap in (("right", "Right"), ("left", "Left")):
        s, e, w = joint(f"Shoulder{cap}"), joint(f"Elbow{cap}"), joint(f"Wrist{cap}")
        up = np.einsum("tji,tj->ti", R, e - s)
        fo = np.einsum("tji,tj->ti", R, w - e)
        out[side] = (up / np.linalg.norm(up, axis=-1, keepdims=True),
                     fo / np.linalg.norm(fo, axis=-1, keepdims=True))  # fmt: skip
    return out


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))
    return out


def _per_frame_us(model: RobotModel, segs: dict[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """Microseconds per frame for both arms, each frame solved from the previous solution (as the pipeline)."""
    T = next(iter(segs.values()))[0].shape[0]
    prev = {side: arm.zero for side, arm in model.arms.items()}
    out = np.empty(T)
    for t in range(T):
        t0 = time.perf_counter()
        for side, arm in model.arms.items():
            prev[side] = arm.solve(segs[side][0][t], segs[side][1][t], prev[side]).q
        out[t] = (time.perf_counter() - t0) * 1e6
    return out


def follow(model: RobotModel, segs: dict[str, tuple[np.ndarray, np.ndarray]], repeat: int) -> dict[str, float]:
    cost = np.min([_per_frame_us(model, segs) for _ in range(repeat)], axis=0)  # per frame, best of the runs
    results = {side: solve_path(arm, *segs[side]) for side, arm in model.arms.items()}
    T = next(iter(segs.values()))[0].shape[0]
    errors, out, flips = [], 0, 0
    for side, r in results.items():
        fk = model.arms[side].fk(r.q)
        for robot, operator in ((fk.upper, segs[side][0]), (fk.fore, segs[side][1])):
            errors.append(_angles(robot, operator))
            turn = _angles(robot[1:], robot[:-1])
            flips += int(np.sum((turn > 30.0) & (_angles(operator[1:], operator[:-1]) < 5.0)))
        out += int((~r.reachable).sum())
    err = np.concatenate(errors)
    return {
        "ik_us_per_frame": float(np.mean(cost)),
        "ik_us_median": float(np.median(cost)),
        "ik_us_p99": float(np.percentile(cost, 99)),
        "error_median_deg": float(np.median(err)),
        "error_p90_deg": float(np.percentile(err, 90)),
        "error_max_deg": float(err.max()),
        "out_of_reach_share": out / (T * len(results)),
        "flips": flips,
    }


def paper_va_us(seq: SkeletonSequence, repeat: int) -> np.ndarray:
    """Microseconds per frame of the paper's VA, one frame at a time, best of the runs per frame."""
    va = PaperVectorizer()
    runs = []
    for _ in range(repeat):
        out = np.empty(len(seq.timestamps))
        for t in range(len(seq.timestamps)):
            t0 = time.perf_counter()
            va.compute(seq.positions[t], seq.confidence[t], seq.joint_set)
            out[t] = (time.perf_counter() - t0) * 1e6
        runs.append(out)
    return np.min(runs, axis=0)  # type: ignore[no-any-return]


LABELS = {"telebot": "IK, Telebot (closed form)", "poppy": "IK, Poppy (closed-form seeds + least squares)"}


def markdown(rows: list[dict[str, object]], frames: int, name: str, repeat: int) -> str:
    """The table docs/kinematics.md shows, and the ratio of a Telebot frame to the VA at the median."""
    lines = [
        f"{name}, {frames} frames, per frame the best of {repeat} runs:",
        "",
        "| | us/frame mean | median | p99 | error median | p90 | max | arm-frames out of reach | flips |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        cells = [str(r["label"]), f"{r['us_per_frame']:.0f}", f"{r['us_median']:.0f}", f"{r['us_p99']:.0f}"]
        if "error_median_deg" in r:
            cells += [f"{r['error_median_deg']:.2f} deg", f"{r['error_p90_deg']:.2f}", f"{r['error_max_deg']:.2f}",
                      f"{float(r['out_of_reach_share']):.1%}", str(r["flips"])]  # type: ignore[arg-type]  # fmt: skip
        else:
            cells += [""] * 5
        lines.append("| " + " | ".join(cells) + " |")
    va, telebot = rows[0], rows[1]
    ratio = float(telebot["us_median"]) / float(va["us_median"])  # type: ignore[arg-type]
    lines += ["", f"At the median a Telebot frame (both arms) costs {ratio:.1f} times the paper's VA."]
    return "\n".join(lines)


def write_results(path: Path, table: str) -> None:
    """This script's section of ``path`` (docs/kinematics.md), between its markers; the prose stays."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_sections import this_machine, write_generated

    command = f"python bench/kinematics.py --repeat 3 --results {path}"
    write_generated(path, "bench/kinematics.py", command, this_machine(), table, "## Inverse kinematics cost")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--input", default=str(DEMO))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="also write the rows here")
    ap.add_argument("--results", help="rewrite this script's section of this markdown file (docs/kinematics.md)")
    args = ap.parse_args(argv)
    seq = read_skeletons(args.input)
    segs = operator_segments(seq)
    va = paper_va_us(seq, args.repeat)
    rows: list[dict[str, object]] = [
        {
            "what": "paper VA, one frame at a time",
            "label": "paper VA, one frame at a time",
            "us_per_frame": float(np.mean(va)),
            "us_median": float(np.median(va)),
            "us_p99": float(np.percentile(va, 99)),
        }
    ]
    for name, path in ROBOTS.items():
        row = follow(load_robot_model(path), segs, args.repeat)
        timing = {"us_per_frame": row.pop("ik_us_per_frame"), "us_median": row.pop("ik_us_median"),
                  "us_p99": row.pop("ik_us_p99")}  # fmt: skip
        rows.append({"what": f"IK {name}, both arms", "label": LABELS[name], **timing, **row})
    print(f"{Path(args.input).name}: {len(seq.timestamps)} frames")
    print(f"{'what':<30} {'us mean':>8} {'median':>7} {'p99':>7} {'err med':>8} {'err p90':>8} {'err max':>8} "
          f"{'out':>6} {'flips':>6}")  # fmt: skip
    for r in rows:
        line = f"{r['what']:<30} {r['us_per_frame']:>8.0f} {r['us_median']:>7.0f} {r['us_p99']:>7.0f}"
        if "error_median_deg" in r:
            line += (f" {r['error_median_deg']:>8.2f} {r['error_p90_deg']:>8.2f} {r['error_max_deg']:>8.2f}"
                     f" {r['out_of_reach_share']:>6.1%} {r['flips']:>6d}")  # fmt: skip
        print(line)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    if args.results:
        write_results(Path(args.results), markdown(rows, len(seq.timestamps), Path(args.input).name, args.repeat))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

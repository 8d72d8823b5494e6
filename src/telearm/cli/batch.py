"""``telearm angles``: a whole recording through the batch pipeline into one CSV row per frame.

Besides the channels, the servo commands and the safety states, each row has the operator's segment
directions as tracked (``operator.{right,left}.{upper,fore}.{x,y,z}``: unit vectors in the operator's body
frame) and the robot's from forward kinematics of the servo commands actually sent
(``robot.{right,left}.{upper,fore}.{x,y,z}``, the same frame), and the joints the tracking gate rejected and
the arms out of reach that frame (``rejected``, ``unreachable``). Other tools read these names: keep them.
"""

from __future__ import annotations

import argparse
import csv
import time
from typing import Any

import numpy as np

from telearm.cli.options import add_pipeline_options, build_pipeline, spec_from_args
from telearm.pipeline import Pipeline
from telearm.pose import arm_pose, direction_columns
from telearm.servo import RobotFileError
from telearm.skeleton import SkeletonSequence
from telearm.sources import load_recording


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.3f}"


def _fmt4(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.5f}"


def _pose_columns(seq: SkeletonSequence, pipe: Pipeline, servo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The operator's segment directions as tracked (T, 12) and the robot's from FK of the servo commands sent
    (T, 12; NaN where the robot file has no arm chains)."""
    from telearm.evaluation.pose_fidelity import robot_directions
    from telearm.kinematics import load_robot_model

    operator = arm_pose(seq.positions, seq.confidence, seq.joint_set).flat()
    try:
        model = load_robot_model(pipe.robot)
    except RobotFileError:  # a robot described by servos alone: no kinematics to run
        return operator, np.full_like(operator, np.nan)
    return operator, robot_directions(model, servo).reshape(len(seq), 12)


def cmd_angles(args: argparse.Namespace) -> int:
    seq = load_recording(args.input, args.format)
    pipe = build_pipeline(spec_from_args(args))
    start = time.perf_counter()
    result = pipe.run_batch(seq)
    elapsed = time.perf_counter() - start
    operator, robot = _pose_columns(seq, pipe, result.servo)
    rejected = result.rejected if len(result.rejected) else np.zeros(len(seq), dtype=np.int64)
    unreachable = result.unreachable if len(result.unreachable) else np.zeros(len(seq), dtype=np.int64)
    channels = result.raw.channels
    ids = result.servo_ids
    with open(args.out, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(
            ["t"]
            + [f"raw.{c}" for c in channels]
            + [f"conf.{c}" for c in channels]
            + [f"filtered.{c}" for c in channels]
            + [f"servo{i}.angle" for i in ids]
            + [f"servo{i}.speed" for i in ids]
            + direction_columns("operator")
            + direction_columns("robot")
            + ["rejected", "unreachable", "state", "bytes"]
        )
        for i in range(len(seq)):
            w.writerow(
                [f"{result.raw.timestamps[i]:.6f}"]
                + [_fmt(v) for v in result.raw.values[i]]
                + [f"{v:.2f}" for v in result.raw.confidence[i]]
                + [_fmt(v) for v in result.filtered.values[i]]
                + [_fmt(v) for v in result.servo[i]]
                + [_fmt(v) for v in result.speeds[i]]
                + [_fmt4(v) for v in operator[i]]
                + [_fmt4(v) for v in robot[i]]
                + [str(int(rejected[i])), str(int(unreachable[i]))]
                + [" ".join(result.states[i]), result.data[i].decode("ascii").rstrip("\n")]
            )
    fps = len(seq) / elapsed if elapsed > 0 else float("inf")
    print(
        f"{len(seq)} frames from {args.input} -> {args.out} in {elapsed:.3f} s ({fps:,.0f} frames/s); "
        f"clamped {result.counters.clamped}, held {result.counters.held}, rested {result.counters.rested}, "
        f"rejected joints {result.counters.rejected}, out of reach {result.counters.unreachable} arm-frames"
    )
    return 0


def register(sub: Any) -> None:
    """Add ``angles`` to the ``telearm`` subparsers."""
    p = sub.add_parser("angles", help="batch: a whole recording to raw/filtered angles and servo commands (CSV)")
    p.add_argument("--input", required=True, help="recording to read")
    p.add_argument("--format", default=None, help="file format (default: guessed from the file)")
    add_pipeline_options(p)
    p.add_argument("--out", required=True, help="CSV to write")
    p.set_defaults(func=cmd_angles)

"""``telearm angles``: a whole recording through the batch pipeline into one row per frame (CSV or Parquet).

Besides the channels, the servo commands and the safety states, each row has the operator's segment
directions as tracked (``operator.{right,left}.{upper,fore}.{x,y,z}``: unit vectors in the operator's body
frame) and the robot's from forward kinematics of the servo commands actually sent
(``robot.{right,left}.{upper,fore}.{x,y,z}``, the same frame), and the joints the tracking gate rejected and
the arms out of reach that frame (``rejected``, ``unreachable``). Other tools read these names: keep them.

The recording is read, run and written in chunks (a generic CSV is read as it goes; other formats are read
whole and cut), so a long recording costs the memory of a chunk; an offline smoother needs the whole
recording and gets it in one piece.
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from telearm.cli.angles_table import OUT_FORMATS, AnglesChunk, open_writer
from telearm.cli.options import add_pipeline_options, build_pipeline, spec_from_args
from telearm.formats import FormatError
from telearm.kinematics import RobotModel, load_robot_model
from telearm.kinematics.model import robot_directions
from telearm.pipeline import BatchResult, Pipeline
from telearm.pose import arm_pose
from telearm.servo import RobotFileError
from telearm.skeleton import SkeletonSequence
from telearm.sources import read_recording_chunks

#: Frames per chunk: numpy's per-call cost is spread thin, and a chunk's arrays stay a few tens of MB.
CHUNK_FRAMES = 8192


def _robot_model(pipe: Pipeline) -> RobotModel | None:
    try:
        return load_robot_model(pipe.robot)
    except RobotFileError:  # a robot described by servos alone: no kinematics to run
        return None


def _pose_columns(
    seq: SkeletonSequence, model: RobotModel | None, servo: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The operator's segment directions as tracked (T, 12) and the robot's from FK of the servo commands sent
    (T, 12; NaN where the robot file has no arm chains)."""
    operator = arm_pose(seq.positions, seq.confidence, seq.joint_set).flat()
    if model is None:
        return operator, np.full_like(operator, np.nan)
    return operator, robot_directions(model, servo).reshape(len(seq), 12)


def _results(pipe: Pipeline, chunks: Iterator[SkeletonSequence]) -> Iterator[tuple[SkeletonSequence, BatchResult]]:
    """Each chunk with its result; a pipeline with an offline stage gets the recording joined in one piece."""
    if pipe.causal:
        yield from _paired(chunks, pipe)
        return
    parts = list(chunks)
    whole = parts[0] if len(parts) == 1 else _concat(parts)
    yield whole, pipe.run_batch(whole)


def _paired(chunks: Iterator[SkeletonSequence], pipe: Pipeline) -> Iterator[tuple[SkeletonSequence, BatchResult]]:
    """Feed ``pipe.run_chunks`` while keeping each input chunk beside its result."""
    current: list[SkeletonSequence] = []

    def feed() -> Iterator[SkeletonSequence]:
        for seq in chunks:
            current[:] = [seq]
            yield seq

    for result in pipe.run_chunks(feed()):
        yield current[0], result


def _concat(parts: list[SkeletonSequence]) -> SkeletonSequence:
    first = parts[0]
    return SkeletonSequence(
        np.concatenate([p.timestamps for p in parts]),
        np.concatenate([p.positions for p in parts]),
        np.concatenate([p.confidence for p in parts]),
        first.joint_set,
        first.source,
    )


def cmd_angles(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    chunks = read_recording_chunks(args.input, args.format, CHUNK_FRAMES)
    first = next(chunks, None)  # a file that cannot be read at all fails here, before anything is written
    if first is None:
        raise FormatError(args.input, "file", "at least one frame", "none")
    pipe = build_pipeline(spec_from_args(args))
    model = _robot_model(pipe)
    writer = open_writer(args.out, args.out_format, pipe.vectorizer.channels, tuple(int(i) for i in pipe.map.ids))
    frames = 0
    try:
        for seq, result in _results(pipe, itertools.chain([first], chunks)):
            operator, robot = _pose_columns(seq, model, result.servo)
            writer.write(AnglesChunk(result, operator, robot))
            frames += len(seq)
    except BaseException:  # a bad frame later in the file: no half-written table is left behind
        writer.close()
        Path(args.out).unlink(missing_ok=True)
        raise
    writer.close()
    elapsed = time.perf_counter() - start
    c = pipe.safety.counters
    fps = frames / elapsed if elapsed > 0 else float("inf")
    print(
        f"{frames} frames from {args.input} -> {args.out} in {elapsed:.3f} s ({fps:,.0f} frames/s, read to "
        f"written); clamped {c.clamped}, held {c.held}, rested {c.rested}, "
        f"rejected joints {c.rejected}, out of reach {c.unreachable} arm-frames"
    )
    return 0


def register(sub: Any) -> None:
    """Add ``angles`` to the ``telearm`` subparsers."""
    p = sub.add_parser(
        "angles", help="batch: a whole recording to raw/filtered angles and servo commands (CSV or Parquet)"
    )
    p.add_argument("--input", required=True, help="recording to read")
    p.add_argument("--format", default=None, help="file format (default: guessed from the file)")
    add_pipeline_options(p)
    p.add_argument("--out", required=True, help="table to write (.csv, or .parquet with the [parquet] extra)")
    p.add_argument(
        "--out-format", choices=OUT_FORMATS, default="auto", help="table format (default: from --out's suffix)"
    )
    p.set_defaults(func=cmd_angles)

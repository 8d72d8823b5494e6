"""``telearm angles``: a whole recording through the batch pipeline into one CSV row per frame."""

from __future__ import annotations

import argparse
import csv
import time
from typing import Any

import numpy as np

from telearm.cli.options import add_pipeline_options, build_pipeline, spec_from_args
from telearm.sources import load_recording


def _fmt(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.3f}"


def cmd_angles(args: argparse.Namespace) -> int:
    seq = load_recording(args.input, args.format)
    pipe = build_pipeline(spec_from_args(args))
    start = time.perf_counter()
    result = pipe.run_batch(seq)
    elapsed = time.perf_counter() - start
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
            + ["state", "bytes"]
        )
        for i in range(len(seq)):
            w.writerow(
                [f"{result.raw.timestamps[i]:.6f}"]
                + [_fmt(v) for v in result.raw.values[i]]
                + [f"{v:.2f}" for v in result.raw.confidence[i]]
                + [_fmt(v) for v in result.filtered.values[i]]
                + [_fmt(v) for v in result.servo[i]]
                + [_fmt(v) for v in result.speeds[i]]
                + [" ".join(result.states[i]), result.data[i].decode("ascii").rstrip("\n")]
            )
    fps = len(seq) / elapsed if elapsed > 0 else float("inf")
    print(
        f"{len(seq)} frames from {args.input} -> {args.out} in {elapsed:.3f} s ({fps:,.0f} frames/s); "
        f"clamped {result.counters.clamped}, held {result.counters.held}, rested {result.counters.rested}"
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

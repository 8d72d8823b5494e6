"""Batch ``telearm angles`` end to end: frames/s with CSV and with Parquet output, and peak memory, in one run.

    .venv/bin/python bench/batch.py [--frames 100000] [--memory-frames 100000 1000000] [--options "..."]
                                    [--json out.json]

The recording is the bundled KERAAL Kinect sample repeated (timestamps continued at its own rate) and
written once as a generic CSV, the format the batch reads as it goes. Each ``telearm angles`` run is its own
process: frames/s are over the whole command (interpreter start, imports, read, pipeline, write), over what
the command itself reports (read to written), and over the process's CPU time (user + system, ``os.wait4``:
what a busy shared machine changes least); peak memory is that process's maximum resident set. The reader
rows time the chunked CSV reader alone (``read_csv_chunks``, each in its own process) with each of its
parsers: pyarrow's (the ``parquet`` extra) and numpy's (the core). Wall-clock on a shared machine: compare
rows of one run with each other.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from telearm.cli import DEMO_RECORDING
from telearm.formats import read_skeletons


def write_recording(path: Path, frames: int) -> None:
    """The demo recording repeated to ``frames`` rows of generic CSV (with confidences), written in blocks."""
    seq = read_skeletons(DEMO_RECORDING)
    names = [seq.joint_set.canonical[n] for n in seq.joint_set.names if n in seq.joint_set.canonical]
    idx = [seq.joint_set.names.index(n) for n in seq.joint_set.names if n in seq.joint_set.canonical]
    step = float(np.median(np.diff(seq.timestamps)))
    block = np.column_stack(
        [np.concatenate([seq.positions[:, i, :], seq.confidence[:, i, None]], axis=1) for i in idx]
    )
    row = ",".join(["%.6f"] + ["%.5f", "%.5f", "%.5f", "%g"] * len(idx))
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(["t", *(f"{j}_{s}" for j in names for s in "xyzc")]) + "\n")
        done = 0
        while done < frames:
            n = min(len(seq), frames - done)
            t = (done + np.arange(n)) * step
            fh.write("\n".join(row % tuple(r) for r in np.column_stack([t, block[:n]]).tolist()) + "\n")
            done += n


def run_angles(recording: Path, out: Path, options: list[str]) -> dict[str, float]:
    """One ``telearm angles`` in its own process: wall time, the command's own time, and its peak RSS."""
    run = "import sys; from telearm.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", run, "angles", "--input", str(recording), "--out", str(out), *options]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.stdout.read(), proc.stderr.read()  # type: ignore[union-attr]
    proc.stdout.close()  # type: ignore[union-attr]
    proc.stderr.close()  # type: ignore[union-attr]
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {stderr.strip()}")
    m = re.search(r"^(\d+) frames .* in ([0-9.]+) s", stdout)
    if m is None:
        raise RuntimeError(f"unexpected output of telearm angles: {stdout!r}")
    frames, own = int(m.group(1)), float(m.group(2))
    cpu = usage.ru_utime + usage.ru_stime
    return {
        "frames": frames,
        "wall_s": wall,
        "frames_per_s": frames / wall,
        "command_s": own,
        "command_frames_per_s": frames / own,
        "cpu_s": cpu,
        "cpu_frames_per_s": frames / cpu,
        "peak_rss_mb": usage.ru_maxrss / 1024,  # kilobytes on Linux
        "out_mb": out.stat().st_size / 1e6,
    }


_READ = """
import sys, time
from telearm.formats import csv_generic
if sys.argv[2] == "numpy":
    csv_generic._arrow_csv = lambda: None
elif csv_generic._arrow_csv() is None:
    sys.exit("pyarrow is not installed (the parquet extra)")
t0, c0 = time.perf_counter(), time.process_time()
n = sum(len(c) for c in csv_generic.read_csv_chunks(sys.argv[1]))
print(n, time.perf_counter() - t0, time.process_time() - c0)
"""


def time_reader(recording: Path, parser: str) -> dict[str, float]:
    """``read_csv_chunks`` over the recording in its own process with ``parser`` (pyarrow or numpy)."""
    out = subprocess.run(
        [sys.executable, "-c", _READ, str(recording), parser], capture_output=True, text=True, check=True
    ).stdout.split()
    frames, wall, cpu = int(out[0]), float(out[1]), float(out[2])
    return {"frames": frames, "wall_s": wall, "frames_per_s": frames / wall, "cpu_s": cpu,
            "cpu_frames_per_s": frames / cpu}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=100_000, help="recording length for the speed rows")
    ap.add_argument("--memory-frames", type=int, nargs="*", default=[100_000, 1_000_000])
    ap.add_argument("--options", default="", help='pipeline options for telearm angles, e.g. "--retarget paper"')
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    options = shlex.split(args.options)

    results: dict[str, object] = {"speed": {}, "memory": {}}
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        recordings: dict[int, Path] = {}
        for n in sorted({args.frames, *args.memory_frames}):  # written before any run: the same disk cache
            recordings[n] = d / f"rec{n}.csv"
            write_recording(recordings[n], n)
        results["options"] = args.options
        print(
            f"telearm angles {args.options or '(default pipeline)'}, "
            f"the KERAAL sample repeated to {args.frames:,} frames"
        )
        print(
            f"  {'output':8s} {'frames/s':>10s} {'(command)':>10s} {'(CPU)':>10s} {'peak MB':>8s} {'out MB':>7s}"
        )
        for kind in ("csv", "parquet"):
            r = run_angles(recordings[args.frames], d / f"out.{kind}", options)
            results["speed"][kind] = r  # type: ignore[index]
            print(
                f"  {kind:8s} {r['frames_per_s']:10,.0f} {r['command_frames_per_s']:10,.0f} "
                f"{r['cpu_frames_per_s']:10,.0f} {r['peak_rss_mb']:8.0f} {r['out_mb']:7.0f}"
            )
        print("the CSV reader alone (read_csv_chunks), by parser")
        results["reader"] = {}
        for parser in ("pyarrow", "numpy"):
            r = time_reader(recordings[args.frames], parser)
            results["reader"][parser] = r  # type: ignore[index]
            print(f"  {parser:8s} {r['frames_per_s']:10,.0f} frames/s, {r['cpu_frames_per_s']:10,.0f} on CPU time")
        print("peak memory by recording length (Parquet output)")
        for n in args.memory_frames:
            same = n == args.frames  # the Parquet speed row is that run
            r = results["speed"]["parquet"] if same else run_angles(recordings[n], d / "mem.parquet", options)  # type: ignore[index]
            results["memory"][str(n)] = r  # type: ignore[index]
            print(f"  {n:>9,} frames: {r['peak_rss_mb']:6.0f} MB peak RSS, {r['frames_per_s']:,.0f} frames/s")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()

"""Pipeline speed and wire figures: per-frame cost (skeleton in, bytes out), batch throughput, link use.

    .venv/bin/python bench/pipeline.py [--repeat 20] [--json out.json] [--against main [--results docs/latency.md]]

``--against REV`` also measures the per-frame cost of git revision REV's code side by side with this tree's:
REV's ``src/`` is taken with ``git archive`` into a temporary directory, and both trees run the same worker
(this script's ``--worker``) in alternating subprocess rounds, so the machine's load hits both alike.

Prints a table; with --json also writes the numbers, with --results the ``--against`` table into that markdown
file between its markers. Timings are wall-clock on a shared machine: read them
as orders of magnitude, and compare rows of one run with each other rather than across runs.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from doc_sections import replace_section
from telearm.cli import DEMO_RECORDING, main
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.filters import make_filter
from telearm.formats import read_skeletons
from telearm.pipeline import FrameResult, LiveSummary, Pipeline, run_live
from telearm.servo import load_robot
from telearm.vectorize import make_vectorizer

ROOT = Path(__file__).resolve().parents[1]
MSR = ROOT.parent / "shared" / "data" / "kinect_v1" / "msr_action3d"
ROBOT = ROOT / "robots" / "telebot.toml"
SCRIPT = "bench/pipeline.py"
HEADING = "## The host's per-frame cost, this tree against another (bench/pipeline.py --against)"


def per_frame_cost(filter_name: str, repeat: int) -> dict[str, float]:
    """Median and p99 of one frame through process() and encoding, on the bundled Kinect recording.
    ``holt-joints`` is ``--joint-filter holt``: the SDK's smoothing on the joints, then no angle filter."""
    seq = read_skeletons(DEMO_RECORDING)
    if filter_name == "holt-joints":
        pipe = build_pipeline(PipelineSpec(robot=str(ROBOT), filter="none", joint_filter="holt", retarget="paper"))
    else:
        pipe = Pipeline(make_vectorizer("paper"), make_filter(filter_name), load_robot(ROBOT))
    frames = list(seq)
    cost = []
    for _ in range(repeat):
        pipe.reset()
        for sk in frames:
            t0 = time.perf_counter()
            pipe.process(sk)
            cost.append(time.perf_counter() - t0)
    us = np.array(cost) * 1e6
    return {"frames": len(us), "median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}


def retarget_cost(repeat: int) -> dict[str, dict[str, float]]:
    """The default pipeline (``telearm`` filter) with each retargeter, interleaved pass by pass in one run so
    the machine's load hits both alike: median and p99 of process() per frame, and their ratio."""
    frames = list(read_skeletons(DEMO_RECORDING))
    pipes = {r: build_pipeline(PipelineSpec(robot=str(ROBOT), retarget=r)) for r in ("paper", "kinematic")}
    cost: dict[str, list[float]] = {r: [] for r in pipes}
    for _ in range(repeat):
        for r, pipe in pipes.items():
            pipe.reset()
            for sk in frames:
                t0 = time.perf_counter()
                pipe.process(sk)
                cost[r].append(time.perf_counter() - t0)
    out = {}
    for r, c in cost.items():
        us = np.array(c) * 1e6
        out[r] = {"frames": len(us), "median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99))}
    out["ratio"] = {k: out["kinematic"][k] / out["paper"][k] for k in ("median_us", "p99_us")}
    return out


RETARGETERS = ("paper", "kinematic")
#: wall-clock, and the CPU time of the thread alone (what the frame itself cost, without preemption)
CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}


class _Sink:
    """A link that takes the bytes and keeps nothing."""

    def write(self, data: bytes) -> None:
        pass


def _keep(kept: list[FrameResult]) -> Callable[[FrameResult, LiveSummary], None]:
    """``run_live``'s on_frame that keeps every result, as ``telearm live`` does."""
    return lambda result, _summary: kept.append(result)


def worker(repeat: int) -> None:
    """Print, as JSON, the per-frame cost (us) of ``run_live`` for each retargeter with the default filter, as
    ``telearm live`` runs it (keeping every frame's result, over all the passes): wall-clock, and the thread's
    CPU time in passes of their own, so that a frame the machine's load preempted shows in the first and not in
    the second. What ``--against`` runs in each tree (only APIs that main has too), on this tree's copy of the
    recording."""
    frames = list(read_skeletons(ROOT / DEMO_RECORDING.relative_to(DEMO_RECORDING.parents[2])))
    pipes = {r: build_pipeline(PipelineSpec(robot=str(ROBOT), retarget=r)) for r in RETARGETERS}
    cost: dict[str, list[float]] = {f"{r} {c}": [] for r in pipes for c in CLOCKS}
    kept: list[FrameResult] = []  # over every pass, as one long run keeps its frames
    for _ in range(repeat):
        for r, pipe in pipes.items():
            for c, clock in CLOCKS.items():
                pipe.reset()
                summary = run_live(pipe, frames, _Sink(), _keep(kept), clock=clock)
                cost[f"{r} {c}"].extend(s * 1e6 for s in summary.cost_s)
    print(json.dumps(cost))


def against(rev: str, repeat: int, rounds: int = 4) -> dict[str, dict[str, float]]:
    """Per-frame median and p99 (us) of this tree and of git revision ``rev``, in alternating rounds."""
    with tempfile.TemporaryDirectory() as tmp:
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "src"], check=True, capture_output=True)
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            tar.extractall(tmp, filter="data")
        trees = {rev: str(Path(tmp) / "src"), "this tree": str(ROOT / "src")}
        cost: dict[str, dict[str, list[float]]] = {t: {f"{r} {c}": [] for r in RETARGETERS for c in CLOCKS}
                                                    for t in trees}  # fmt: skip
        for _ in range(rounds):
            for tree, src in trees.items():
                env = dict(os.environ, PYTHONPATH=src)
                passes = str(max(1, repeat // rounds))
                cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--repeat", passes]
                out = subprocess.run(cmd, env=env, cwd=ROOT, check=True, capture_output=True, text=True).stdout
                for r, c in json.loads(out.splitlines()[-1]).items():
                    cost[tree][r].extend(c)
    table: dict[str, dict[str, float]] = {}
    for tree, by_r in cost.items():
        for r in RETARGETERS:
            wall, cpu = np.array(by_r[f"{r} wall"]), np.array(by_r[f"{r} cpu"])
            table[f"{tree}: {r}"] = {
                "frames": len(wall), "median_us": float(np.median(wall)), "p99_us": float(np.percentile(wall, 99)),
                "max_us": float(wall.max()), "cpu_median_us": float(np.median(cpu)),
                "cpu_p99_us": float(np.percentile(cpu, 99)), "cpu_max_us": float(cpu.max()),
            }  # fmt: skip
    return table


def against_markdown(rev: str, table: dict[str, dict[str, float]], repeat: int) -> str:
    """``--against``'s table as markdown, with the command and the machine's load."""
    load = os.getloadavg()[0]
    out = [
        f"_Generated by `.venv/bin/python bench/pipeline.py --against {rev} --repeat {repeat} --results "
        f"docs/latency.md` on {platform.machine()}, {os.cpu_count()} CPUs, load average {load:.1f}; do not edit "
        "by hand._",
        "",
        "`run_live` keeping every result, default filter, microseconds a frame: wall-clock, and the thread's CPU "
        "time (which a preempted frame does not inflate).",
        "",
        "| tree: retargeter | frames | median | p99 | max | CPU median | CPU p99 | CPU max |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in table.items():
        out.append(f"| {name} | {r['frames']} | {r['median_us']:.1f} | {r['p99_us']:.1f} | {r['max_us']:.0f} "
                   f"| {r['cpu_median_us']:.1f} | {r['cpu_p99_us']:.1f} | {r['cpu_max_us']:.0f} |")  # fmt: skip
    for r in RETARGETERS:
        a, b = table[f"{rev}: {r}"], table[f"this tree: {r}"]
        ratios = ", ".join(
            f"{k.replace('_us', '').replace('_', ' ')} x{b[k] / a[k]:.2f}" for k in a if k.endswith("_us")
        )
        out += ["", f"{r}, this tree / {rev}: {ratios}."]
    return "\n".join(out)


def write_results(path: Path, body: str) -> None:
    doc = path.read_text() if path.is_file() else ""
    path.write_text(replace_section(doc, SCRIPT, None, body, HEADING))


def longest_msr() -> Path | None:
    if not MSR.is_dir():
        return None
    return max(MSR.glob("*_skeleton3D.txt"), key=lambda p: p.stat().st_size)


def angles_throughput(path: Path, repeat: int = 3) -> dict[str, float]:
    """Frames per second of the whole `telearm angles` command (read, pipeline, CSV), best of `repeat`."""
    n = len(read_skeletons(path))
    best = float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeat):
            t0 = time.perf_counter()
            with contextlib.redirect_stdout(io.StringIO()):
                main(["angles", "--input", str(path), "--out", str(Path(tmp) / "out.csv")])
            best = min(best, time.perf_counter() - t0)
    return {"file": path.name, "frames": n, "seconds": best, "frames_per_s": n / best}


def wire(baud: int = 115200, fps: float = 30.0) -> dict[str, float]:
    seq = read_skeletons(DEMO_RECORDING)
    out = {}
    for checksum in (False, True):
        robot = load_robot(ROBOT)
        robot = type(robot)(**{**robot.__dict__, "checksum": checksum})
        batch = Pipeline(make_vectorizer("paper"), make_filter("paper-lkf"), robot).run_batch(seq)
        sizes = np.array([len(d) for d in batch.data if d])
        key = "with_checksum" if checksum else "plain"
        out[key] = {
            "bytes_per_frame_mean": float(sizes.mean()),
            "bytes_per_frame_max": int(sizes.max()),
            "link_share_at_fps": float(sizes.mean() * fps * 10 / baud),  # 8N1: 10 bits per byte
        }
    return out


def main_bench() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=20, help="passes over the 197-frame recording")
    ap.add_argument("--json", default=None)
    ap.add_argument("--against", metavar="REV", default=None, help="also measure git revision REV (e.g. main)")
    ap.add_argument(
        "--results",
        type=Path,
        default=None,
        help="with --against: write its table into this markdown file's bench/pipeline.py section",
    )
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.repeat)
        return

    results: dict[str, object] = {"per_frame": {}}
    print("per-frame cost, whole pipeline for 8 servos (VA, filter, map, safety, encode), KERAAL Kinect v2 sample")
    print(f"  {'filter':12s} {'frames':>7s} {'median us':>10s} {'p99 us':>8s}")
    for name in ("none", "paper-lkf", "one-euro", "kalman", "telearm", "holt-joints"):
        r = per_frame_cost(name, args.repeat)
        results["per_frame"][name] = r  # type: ignore[index]
        print(f"  {name:12s} {r['frames']:7d} {r['median_us']:10.1f} {r['p99_us']:8.1f}")

    print("per-frame cost by retargeter, default filter (telearm), side by side in one run")
    rc = retarget_cost(args.repeat)
    results["retarget"] = rc
    for name in ("paper", "kinematic"):
        r = rc[name]
        print(f"  {name:12s} {r['frames']:7d} {r['median_us']:10.1f} {r['p99_us']:8.1f}")
    print(f"  kinematic / paper: median x{rc['ratio']['median_us']:.2f}, p99 x{rc['ratio']['p99_us']:.2f}")

    if args.against:
        print(
            f"per-frame cost of run_live (keeping every result, as `telearm live` does), default filter, this "
            f"tree against {args.against} (alternating rounds); wall-clock, then the thread's CPU time"
        )
        print(f"  {'tree: retargeter':28s} {'frames':>7s} {'median us':>10s} {'p99 us':>8s} {'max us':>8s} "
              f"{'cpu median':>10s} {'cpu p99':>8s} {'cpu max':>8s}")  # fmt: skip
        table = against(args.against, args.repeat)
        results["against"] = {"rev": args.against, **table}
        for name, r in table.items():
            print(f"  {name:28s} {r['frames']:7d} {r['median_us']:10.1f} {r['p99_us']:8.1f} {r['max_us']:8.0f} "
                  f"{r['cpu_median_us']:10.1f} {r['cpu_p99_us']:8.1f} {r['cpu_max_us']:8.0f}")  # fmt: skip
        base, now = f"{args.against}: ", "this tree: "
        for r in RETARGETERS:
            a, b = table[base + r], table[now + r]
            print(f"  {r}: this tree / {args.against}: " + ", ".join(
                f"{k.replace('_us', '')} x{b[k] / a[k]:.2f}" for k in a if k.endswith("_us")))  # fmt: skip
        k, p = table[now + "kinematic"], table[base + "paper"]
        print(f"  kinematic (this tree) / paper ({args.against}): median x{k['median_us'] / p['median_us']:.2f}, "
              f"p99 x{k['p99_us'] / p['p99_us']:.2f}")  # fmt: skip
        if args.results:
            write_results(args.results, against_markdown(args.against, table, args.repeat))

    path = longest_msr()
    if path is None:
        print("telearm angles throughput: skipped (../shared/data/kinect_v1/msr_action3d is absent)")
    else:
        r = angles_throughput(path)
        results["angles"] = r
        print(
            f"telearm angles on the longest MSR Action3D file {r['file']} ({r['frames']} frames): "
            f"{r['seconds'] * 1000:.0f} ms, {r['frames_per_s']:,.0f} frames/s"
        )

    w = wire()
    results["wire"] = w
    for key, v in w.items():
        print(
            f"on the wire ({key}): {v['bytes_per_frame_mean']:.1f} bytes/frame mean, "
            f"{v['bytes_per_frame_max']} max; "
            f"{100 * v['link_share_at_fps']:.1f}% of 115200 baud at 30 frames/s"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))


if __name__ == "__main__":
    main_bench()

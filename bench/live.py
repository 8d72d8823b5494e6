"""Live figures: MediaPipe Pose plus the whole pipeline on a real video, and capture-to-serial latency.

    .venv/bin/python bench/live.py [--video ../shared/data/video/dumbells.mp4] [--port P] [--json out.json]

Frames are read from the video as fast as the machine allows (not paced at 30 frames/s), so frames per
second is the throughput of decode + MediaPipe + vectorizer + filter + servo map + encoding + serial write.
Latency is per frame, from the moment the frame is read from the video (``MediaPipeSource.last_capture``)
to the moment the command bytes have been written to the serial port (the write to the tty returned): by
default the emulated controller's pseudo-terminal, or a real port with ``--port``.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.links.serial_link import SerialLink
from telearm.pipeline import FrameResult, LiveSummary, run_live
from telearm.sources.mediapipe_pose import MediaPipeSource

ROOT = Path(__file__).resolve().parents[1]
VIDEO = ROOT.parent / "shared" / "data" / "video" / "dumbells.mp4"


def measure(video: Path, port: str, baud: int, every: int, filt: str) -> dict[str, float | int | str]:
    pipe = build_pipeline(PipelineSpec(filter=filt))
    src = MediaPipeSource(video, every=every)
    latency: list[float] = []

    def on_frame(r: FrameResult, s: LiveSummary) -> None:
        latency.append(time.perf_counter() - src.last_capture)

    with SerialLink(port, baud) as link:
        start = time.perf_counter()
        summary = run_live(pipe, src, link, on_frame)
        wall = time.perf_counter() - start
    lat = np.array(latency) * 1e3
    est = np.array(src.estimate_s) * 1e3
    cost = np.array(summary.cost_s) * 1e3
    return {
        "video": str(video),
        "frames": summary.frames,
        "tracked_frames": summary.tracked_frames,
        "wall_s": wall,
        "fps": summary.frames / wall,
        "latency_ms_median": float(np.median(lat)),
        "latency_ms_p99": float(np.percentile(lat, 99)),
        "mediapipe_ms_median": float(np.median(est)),
        "pipeline_ms_median": float(np.median(cost)),
        "pipeline_ms_p99": float(np.percentile(cost, 99)),
        "bytes_sent": summary.bytes_sent,
        "filter": filt,
        "machine": f"{platform.processor() or platform.machine()}, {__import__('os').cpu_count()} CPUs",
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--video", type=Path, default=VIDEO)
    p.add_argument("--port", default=None, help="serial port (default: the emulated controller on a pty)")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("--every", type=int, default=1, help="estimate one frame in this many")
    p.add_argument("--filter", default="telearm", help="angle filter (default: the CLI's default)")
    p.add_argument("--runs", type=int, default=1, help="repeat and report each run")
    p.add_argument("--json", default=None, help="write the figures as JSON")
    args = p.parse_args()
    if not args.video.is_file():
        raise SystemExit(f"bench/live.py: video {args.video} not found")
    rows = []
    for _ in range(args.runs):
        if args.port:
            rows.append(measure(args.video, args.port, args.baud, args.every, args.filter))
        else:
            from telearm.links.emulator import emulated_controller

            with emulated_controller() as (port, _ctl):
                rows.append(measure(args.video, port, args.baud, args.every, args.filter))
    print(f"{'run':>3} {'frames':>6} {'tracked':>7} {'fps':>6} {'latency med ms':>14} {'p99 ms':>7} "
          f"{'mediapipe ms':>12} {'pipeline ms':>11}")  # fmt: skip
    for i, r in enumerate(rows, 1):
        print(
            f"{i:>3} {r['frames']:>6} {r['tracked_frames']:>7} {r['fps']:>6.1f} {r['latency_ms_median']:>14.1f} "
            f"{r['latency_ms_p99']:>7.1f} {r['mediapipe_ms_median']:>12.1f} {r['pipeline_ms_median']:>11.3f}"
        )
    print(f"video {args.video.name}, filter {args.filter}, {rows[0]['machine']}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

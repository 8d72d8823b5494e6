"""``telearm demo`` and ``telearm run``: a recording or a live source through the pipeline to a serial port."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import time
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from telearm.cli.options import (
    REPO,
    add_link_options,
    add_pipeline_options,
    add_pose_options,
    build_pipeline,
    open_live_link,
    pose_source_options,
    positive_baud,
    resolve_retarget,
    robot_path,
    spec_from_args,
)
from telearm.cli.view import add_view_options, pipeline_view
from telearm.errors import ParameterError
from telearm.links.base import Link
from telearm.links.open import emulated_controller_for
from telearm.links.serial_link import SerialLink
from telearm.pipeline import FrameResult, LiveSummary, run_live
from telearm.protocols import Reply
from telearm.servo import load_robot
from telearm.shutdown import Terminated, graceful_signals
from telearm.skeleton import Skeleton
from telearm.sources import load_recording
from telearm.sources.replay import replay
from telearm.status import LiveStatus

#: Exit status when the run ended but the rest pose could not be written (the link was down at the end).
EXIT_REST_NOT_SENT = 3

DEMO_RECORDING = REPO / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"


@dataclass
class LiveResult:
    """What a live run did, for the summary printout and ``--json``; ``frames`` stays out of the JSON."""

    recording: str
    frames: int
    tracked_frames: int
    duration_s: float
    interrupted: bool
    bytes_sent: int
    bytes_per_frame: float
    link_share_at_30fps: float
    cost_us_median: float
    cost_us_p99: float
    clamped: int
    held: int
    rested: int
    bad_frames: int
    rejected: int
    unreachable: int
    replies: dict[str, int]
    servo_ids: list[int]
    servo_min: list[float]
    servo_max: list[float]
    limits: list[list[float]]
    #: servo id -> [current, target, attached] as the controller reported them at the end
    final_positions: dict[str, list[Any]] | None
    #: the rest pose reached the link at the end (False: the link was down)
    rest_sent: bool = True
    #: what ended the run early: "" (its input ended), "SIGINT", "SIGTERM", "SIGHUP"
    stopped_by: str = ""
    #: the serial link's status at the end (handshake, watchdog, drops, disconnects, reconnects)
    link: dict[str, Any] = field(default_factory=dict)
    #: the live source's counters where it keeps them (UDP: received, accepted, dropped by reason, resyncs)
    source_stats: dict[str, Any] = field(default_factory=dict)
    frame_results: list[FrameResult] = field(default_factory=list, repr=False)

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("frame_results")
        return out


def _percentile_us(cost: list[float], q: float) -> float:
    return float(np.percentile(np.array(cost) * 1e6, q)) if cost else float("nan")


def _settle(link: Link, timeout_s: float) -> Reply | None:
    """Poll the controller's state until every servo reached its target (the rest pose), or time runs out.
    None when the controller cannot report its state (SSC-32, Maestro)."""
    deadline = time.monotonic() + timeout_s
    final = None
    while True:
        state = link.read_state(timeout=1.0)
        if state is None:
            return final
        final = state
        if all(abs(c.current - c.target) < 0.05 for c in final.channels) or time.monotonic() > deadline:
            return final
        time.sleep(0.1)


def live(
    args: argparse.Namespace, port: str, frames_in: Iterable[Skeleton], total: int, source: str, quiet: bool
) -> LiveResult:
    spec = spec_from_args(args)
    pipe = build_pipeline(spec)
    if not pipe.causal:
        raise ParameterError(f"filter {spec.filter!r} is an offline smoother; a live run needs a causal filter")
    frames: list[FrameResult] = []
    stopped_by = ""
    final: Reply | None = None
    # SIGTERM/SIGHUP end the run as Ctrl-C does: rest pose, watchdog off, port closed (docs/safety.md).
    # Installed once the link is open: a signal during the handshake ends the process before any move.
    with (
        pipeline_view(args, pipe, Path(source).name or "live") as tap,
        open_live_link(port, args, pipe) as link,
        graceful_signals() as signals,
    ):
        status = LiveStatus(total, frames_in, quiet, link=link)

        def on_frame(r: FrameResult, s: LiveSummary) -> None:
            frames.append(r)
            tap.on_frame(r)
            status(r, s)

        try:
            summary = run_live(pipe, tap.frames(frames_in), link, on_frame)
        finally:
            stop = getattr(frames_in, "stop", None)
            if callable(stop):
                stop()
        if summary.interrupted:
            stopped_by = signal_name(signals)
        # The rest pose is on its way; a signal from here on only cuts the wait for the servos short.
        with contextlib.suppress(Terminated):
            status.end()
            if not signals:  # after SIGTERM, exit at once: the controller finishes the rest move by itself
                final = _settle(link, args.settle)
                time.sleep(0.1)
        if signals and not stopped_by:
            stopped_by = signal_name(signals)
        link.replies()
        counts = dict(link.counts)
        link_status = asdict(link.status()) if isinstance(link, SerialLink) else {}
    source_stats = frames_in.stats() if hasattr(frames_in, "stats") else {}
    sent = np.array([r.servo for r in frames]) if frames else np.zeros((0, len(pipe.map.ids)))
    line_bytes = [len(r.data) for r in frames if r.data]
    per_frame = float(np.mean(line_bytes)) if line_bytes else 0.0
    return LiveResult(
        recording=source,
        frames=summary.frames,
        tracked_frames=summary.tracked_frames,
        duration_s=float(summary.last_t - summary.first_t) if summary.frames else 0.0,
        interrupted=summary.interrupted,
        bytes_sent=int(link_status.get("bytes_written", summary.bytes_sent)),  # what reached the wire
        bytes_per_frame=per_frame,
        link_share_at_30fps=per_frame * 30 * 10 / args.baud,  # 10 bits per byte at 8N1
        cost_us_median=_percentile_us(summary.cost_s, 50),
        cost_us_p99=_percentile_us(summary.cost_s, 99),
        clamped=summary.counters.clamped,
        held=summary.counters.held,
        rested=summary.counters.rested,
        bad_frames=summary.counters.bad_frames,
        rejected=summary.counters.rejected,
        unreachable=summary.counters.unreachable,
        replies=counts,
        servo_ids=[int(i) for i in pipe.map.ids],
        servo_min=[float(v) for v in np.nanmin(sent, axis=0)] if len(sent) else [],
        servo_max=[float(v) for v in np.nanmax(sent, axis=0)] if len(sent) else [],
        limits=[[float(lo), float(hi)] for lo, hi in zip(pipe.map.lower, pipe.map.upper, strict=True)],
        final_positions=(
            {str(c.servo_id): [c.current, c.target, c.attached] for c in final.channels} if final else None
        ),
        rest_sent=summary.rest_sent,
        stopped_by=stopped_by,
        link=link_status,
        source_stats=source_stats,
        frame_results=frames,
    )


def signal_name(received: list[int]) -> str:
    """What ended a run early: the first termination signal received, else Ctrl-C."""
    return signal.Signals(received[0]).name if received else "SIGINT"


def exit_status(s: LiveResult) -> int:
    """0 when the servos were sent to rest, whatever ended the run (end of input, Ctrl-C, SIGTERM, SIGHUP);
    3 when the rest pose could not be written (docs/safety.md)."""
    return 0 if s.rest_sent else EXIT_REST_NOT_SENT


def print_summary(s: LiveResult, controller: str) -> None:
    print(f"\nsummary ({controller})")
    print(f"  frames           {s.frames} over {s.duration_s:.2f} s, {s.tracked_frames} tracked")
    print(
        f"  per-frame cost   median {s.cost_us_median:.0f} us, p99 {s.cost_us_p99:.0f} us (skeleton in, bytes out)"
    )
    print(
        f"  on the wire      {s.bytes_sent} bytes, {s.bytes_per_frame:.0f} per frame, "
        f"{100 * s.link_share_at_30fps:.1f}% of the link at 30 frames/s"
    )
    print(f"  safety           clamped {s.clamped}, held {s.held}, rested {s.rested}, bad frames {s.bad_frames}")
    print(f"  tracking gate    rejected {s.rejected} joints; out of reach {s.unreachable} arm-frames")
    print(f"  replies          {s.replies}")
    if s.link:
        ln = s.link
        print(
            f"  link             handshake {ln['handshake']}, watchdog {ln['watchdog']}, "
            f"{ln['frames_sent']} frames sent, {ln['frames_dropped']} dropped (newest kept), "
            f"{ln['disconnects']} lost, {ln['reconnects']} reconnected"
            + (f", rtt median {ln['rtt_ms']:.1f} ms" if np.isfinite(ln["rtt_ms"]) else "")
        )
    if s.source_stats:
        print(f"  source           {s.source_stats}")
    ended = {"": "end of input", "SIGINT": "Ctrl-C"}.get(s.stopped_by, s.stopped_by)
    print(f"  ended by         {ended}; rest pose {'sent' if s.rest_sent else 'NOT sent (link down)'}")
    for i, lo, hi in zip(s.servo_ids, s.servo_min, s.servo_max, strict=True):
        fin = (s.final_positions or {}).get(str(i))
        end = f", controller at {fin[0]:.1f} (rest {fin[1]:.1f})" if fin else ""
        print(f"  servo {i}          moved {lo:6.1f} .. {hi:6.1f} deg{end}")


def plot_frames(frames: list[FrameResult], channels: tuple[str, ...], out: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.array([f.timestamp for f in frames])
    raw = np.array([f.raw.values for f in frames])
    filt = np.array([f.filtered for f in frames])
    fig, axes = plt.subplots(4, 2, figsize=(12, 10), sharex=True)
    for k, ch in enumerate(channels[:8]):
        ax = axes[k % 4][k // 4]
        ax.plot(t, raw[:, k], color="0.6", lw=0.8, label="raw")
        ax.plot(t, filt[:, k], color="C3", lw=1.4, label="filtered")
        ax.set_title(f"servo {k + 1}: {ch}", fontsize=9)
        ax.set_ylabel("deg")
    axes[0][0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)


def cmd_run(args: argparse.Namespace) -> int:
    if args.source:
        from telearm.sources import open_source

        opts = pose_source_options(args)
        frames: Iterable[Skeleton] = open_source(args.source, speed=args.speed, format=args.format, **opts)
        summary = live(args, args.port, frames, 0, args.source, args.quiet)
    else:
        seq = load_recording(args.input, args.format)
        summary = live(args, args.port, replay(seq, args.speed), len(seq), seq.source, args.quiet)
    print_summary(summary, args.port)
    return exit_status(summary)


def cmd_demo(args: argparse.Namespace) -> int:
    seq = load_recording(str(args.input), args.format)
    spec = spec_from_args(args)
    robot = load_robot(robot_path(args.robot))
    label = f"retarget {resolve_retarget(spec.retarget, robot, spec.filter)}, smoothing {spec.label}"
    with emulated_controller_for(robot, args.controller) as (port, name):
        name_in = Path(seq.source).name
        print(f"telearm demo: {name_in} ({len(seq)} frames), {label}, -> {name} on {port}")
        summary = live(args, port, replay(seq, args.speed), len(seq), seq.source, args.quiet)
    print_summary(summary, name)
    frames = summary.frame_results
    if args.plot and frames:
        plot_frames(frames, frames[0].raw.channels, Path(args.plot), f"{Path(seq.source).name}: raw vs {label}")
        print(f"  plot             {args.plot}")
    if args.json:
        Path(args.json).write_text(json.dumps(summary.to_json() | {"controller": name}, indent=1))
    if args.report:
        from telearm.evaluation.report import write_report

        page = write_report(Path(args.report))
        print(f"  report           {page}")
    return exit_status(summary)


def register(sub: Any) -> None:
    """Add ``demo`` and ``run`` to the ``telearm`` subparsers."""
    p = sub.add_parser(
        "demo", help="the bundled Kinect recording through the whole pipeline into an emulated controller"
    )
    p.add_argument("--input", default=str(DEMO_RECORDING), help="recording (default: the bundled KERAAL sample)")
    p.add_argument("--format", default=None, help="file format (default: guessed from the file)")
    add_pipeline_options(p)
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 0 = as fast as possible")
    p.add_argument("--controller", choices=["auto", "avr", "emulator"], default="auto")
    p.add_argument("--baud", type=positive_baud, default=115200)
    p.add_argument("--plot", default="report/demo-angles.png", help="PNG of raw vs filtered angles ('' for none)")
    p.add_argument("--report", default=None, help="also write the evaluation report into this folder")
    p.add_argument("--json", default=None, help="write the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.add_argument("--settle", type=float, default=8.0, help="seconds to wait for the servos to reach rest")
    add_link_options(p)
    add_view_options(p)
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("run", help="drive a serial port from a recording (real timing) or a live source")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--input", help="recording to replay with its real timing")
    src.add_argument("--source", help="live source: udp://host:port, webcam:N, video:path, file:path")
    p.add_argument("--format", default=None, help="file format (default: guessed from the file)")
    add_pose_options(p)
    add_pipeline_options(p)
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0 (any pyserial URL)")
    p.add_argument("--baud", type=positive_baud, default=115200)
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 0 = as fast as possible")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--settle", type=float, default=0.5, help="seconds to wait for the servos to reach rest")
    add_link_options(p)
    add_view_options(p)
    p.set_defaults(func=cmd_run)

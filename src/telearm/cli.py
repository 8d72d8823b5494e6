"""The ``telearm`` command: demo, angles (batch), run (live to a serial port), and evaluation subcommands."""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import sys
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from telearm.filters import FILTERS, make_filter, make_joint_smoother
from telearm.filters import smoothing_label as filters_smoothing_label
from telearm.pipeline import FrameResult, LiveSummary, Pipeline, run_live
from telearm.servo import RobotFileError, load_robot
from telearm.skeleton import Skeleton, SkeletonSequence
from telearm.sources.replay import replay
from telearm.status import LiveStatus
from telearm.vectorize import make_vectorizer

REPO = Path(__file__).resolve().parents[2]
DEMO_RECORDING = REPO / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
DEFAULT_ROBOT = "robots/telebot.toml"


def _robot_path(arg: str) -> Path:
    """A robot file as given, or relative to the project (so the default works from any directory)."""
    p = Path(arg)
    return p if p.exists() or p.is_absolute() else REPO / p


def _params(pairs: list[str]) -> dict[str, Any]:
    """``--param k=v`` pairs; values parsed as JSON where they can be (numbers, true/false), else strings."""
    out: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(f"telearm: --param expects key=value, got {pair!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _load(path: str, fmt: str | None) -> SkeletonSequence:
    """Any recording a reader understands, or a session .mcap that `telearm record` wrote."""
    from telearm.sources import load_recording

    return load_recording(path, fmt)


#: telearm's default smoothing: the angle filter, and the joint stage before the VA (off; docs/filters.md says
#: why: the joint stage tuned on KERAAL scored best there by drifting toward Vicon's biased angles).
DEFAULT_FILTER, DEFAULT_JOINT_FILTER = "telearm", "none"


def resolve_smoothing(args: argparse.Namespace) -> tuple[str, str]:
    """(angle filter, joint smoother) from ``--filter`` and ``--joint-filter``: neither given -> the default
    pair; one given -> that one alone (``--filter paper-lkf`` is the paper's pipeline); both -> both."""
    f, j = getattr(args, "filter", None), getattr(args, "joint_filter", None)
    if f is None and j is None:
        return DEFAULT_FILTER, DEFAULT_JOINT_FILTER
    return (f or "none"), (j or "none")


def smoothing_label(args: argparse.Namespace) -> str:
    return filters_smoothing_label(*resolve_smoothing(args))


def build_pipeline(args: argparse.Namespace) -> Pipeline:
    robot = load_robot(_robot_path(args.robot))
    f, j = resolve_smoothing(args)
    va = make_vectorizer("paper")
    joint_params = {"joints": va.inputs} | _params(getattr(args, "joint_param", []))
    joints = make_joint_smoother(j, **joint_params) if j != "none" else None
    return Pipeline(va, make_filter(f, **_params(args.param)), robot, joint_smoother=joints)


# -- telearm angles --------------------------------------------------------------------------------------


def cmd_angles(args: argparse.Namespace) -> int:
    seq = _load(args.input, args.format)
    pipe = build_pipeline(args)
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

            def fmt(v: float) -> str:
                return "" if not np.isfinite(v) else f"{v:.3f}"

            w.writerow(
                [f"{result.raw.timestamps[i]:.6f}"]
                + [fmt(v) for v in result.raw.values[i]]
                + [f"{v:.2f}" for v in result.raw.confidence[i]]
                + [fmt(v) for v in result.filtered.values[i]]
                + [fmt(v) for v in result.servo[i]]
                + [fmt(v) for v in result.speeds[i]]
                + [" ".join(result.states[i]), result.data[i].decode("ascii").rstrip("\n")]
            )
    fps = len(seq) / elapsed if elapsed > 0 else float("inf")
    print(
        f"{len(seq)} frames from {args.input} -> {args.out} in {elapsed:.3f} s ({fps:,.0f} frames/s); "
        f"clamped {result.counters.clamped}, held {result.counters.held}, rested {result.counters.rested}"
    )
    return 0


# -- live runs (telearm run, telearm demo) -----------------------------------------------------------------


def _percentile_us(cost: list[float], q: float) -> float:
    return float(np.percentile(np.array(cost) * 1e6, q)) if cost else float("nan")


@contextlib.contextmanager
def _controller(kind: str) -> Iterator[tuple[str, str, Any]]:
    """(port path, controller name, emulator object or None) for the demo's emulated controller."""
    if kind in ("avr", "auto"):
        try:
            from telearm.links.avr import avr_available, avr_controller
        except ImportError:
            ok, why = False, "telearm.links.avr is not installed"
        else:
            ok, why = avr_available()
        if ok:
            with avr_controller() as port:
                yield port, "AVR firmware in simavr", None
            return
        if kind == "avr":
            raise SystemExit(f"telearm: --controller avr is not available: {why}")
    from telearm.links.emulator import emulated_controller

    with emulated_controller() as (port, ctl):
        yield port, "Python emulated controller", ctl


def _settle(link: Any, status_query: bytes, timeout_s: float) -> Any:
    """Poll the controller's status until every servo reached its target (the rest pose), or time runs out."""
    deadline = time.monotonic() + timeout_s
    final = None
    while True:
        try:
            final = link.request(status_query, "POS", timeout=1.0)
        except TimeoutError:
            return final
        if all(abs(c.current - c.target) < 0.05 for c in final.channels) or time.monotonic() > deadline:
            return final
        time.sleep(0.1)


def live(
    args: argparse.Namespace, port: str, frames_in: Iterable[Skeleton], total: int, source: str, quiet: bool
) -> dict[str, Any]:
    from telearm.links.serial_link import SerialLink
    from telearm.protocols.telearm_ascii import encode_status

    pipe = build_pipeline(args)
    if not pipe.filter.causal:
        raise ValueError(f"filter {pipe.filter.name!r} is an offline smoother; a live run needs a causal filter")
    frames: list[FrameResult] = []
    status = LiveStatus(total, frames_in, quiet)

    def on_frame(r: FrameResult, s: LiveSummary) -> None:
        frames.append(r)
        status(r, s)

    with SerialLink(port, args.baud) as link:
        summary = run_live(pipe, frames_in, link, on_frame)
        status.end()
        final = _settle(link, encode_status(), args.settle)
        time.sleep(0.1)
        link.replies()
        counts = dict(link.counts)
    sent = np.array([r.servo for r in frames]) if frames else np.zeros((0, len(pipe.map.ids)))
    line_bytes = [len(r.data) for r in frames if r.data]
    per_frame = float(np.mean(line_bytes)) if line_bytes else 0.0
    return {
        "recording": source,
        "frames": summary.frames,
        "tracked_frames": summary.tracked_frames,
        "duration_s": float(summary.last_t - summary.first_t) if summary.frames else 0.0,
        "interrupted": summary.interrupted,
        "bytes_sent": summary.bytes_sent,
        "bytes_per_frame": per_frame,
        "link_share_at_30fps": per_frame * 30 * 10 / args.baud,  # 10 bits per byte at 8N1
        "cost_us_median": _percentile_us(summary.cost_s, 50),
        "cost_us_p99": _percentile_us(summary.cost_s, 99),
        "clamped": summary.counters.clamped,
        "held": summary.counters.held,
        "rested": summary.counters.rested,
        "bad_frames": summary.counters.bad_frames,
        "replies": counts,
        "servo_ids": [int(i) for i in pipe.map.ids],
        "servo_min": [float(v) for v in np.nanmin(sent, axis=0)] if len(sent) else [],
        "servo_max": [float(v) for v in np.nanmax(sent, axis=0)] if len(sent) else [],
        "limits": [[float(lo), float(hi)] for lo, hi in zip(pipe.map.lower, pipe.map.upper, strict=True)],
        "final_positions": (
            {str(c.servo_id): [c.current, c.target, c.attached] for c in final.channels} if final else None
        ),
        "_frames": frames,
    }


def _print_summary(s: dict[str, Any], controller: str) -> None:
    print(f"\nsummary ({controller})")
    print(f"  frames           {s['frames']} over {s['duration_s']:.2f} s, {s['tracked_frames']} tracked")
    print(
        f"  per-frame cost   median {s['cost_us_median']:.0f} us, p99 {s['cost_us_p99']:.0f} us "
        "(skeleton in, bytes out)"
    )
    print(
        f"  on the wire      {s['bytes_sent']} bytes, {s['bytes_per_frame']:.0f} per frame, "
        f"{100 * s['link_share_at_30fps']:.1f}% of the link at 30 frames/s"
    )
    print(
        f"  safety           clamped {s['clamped']}, held {s['held']}, rested {s['rested']}, "
        f"bad frames {s['bad_frames']}"
    )
    print(f"  replies          {s['replies']}")
    for i, lo, hi in zip(s["servo_ids"], s["servo_min"], s["servo_max"], strict=True):
        fin = (s["final_positions"] or {}).get(str(i))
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
        ax.plot(t, raw[:, k], color="0.6", lw=0.8, label="raw (VA)")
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

        frames: Iterable[Skeleton] = open_source(args.source, speed=args.speed, format=args.format)
        summary = live(args, args.port, frames, 0, args.source, args.quiet)
    else:
        seq = _load(args.input, args.format)
        summary = live(args, args.port, replay(seq, args.speed), len(seq), seq.source, args.quiet)
    _print_summary(summary, args.port)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    seq = _load(str(args.input), args.format)
    with _controller(args.controller) as (port, name, _ctl):
        name_in = Path(seq.source).name
        print(f"telearm demo: {name_in} ({len(seq)} frames), {smoothing_label(args)}, -> {name} on {port}")
        summary = live(args, port, replay(seq, args.speed), len(seq), seq.source, args.quiet)
    _print_summary(summary, name)
    frames = summary.pop("_frames")
    if args.plot:
        plot_frames(
            frames,
            frames[0].raw.channels,
            Path(args.plot),
            f"{Path(seq.source).name}: raw vs {smoothing_label(args)}",
        )
        print(f"  plot             {args.plot}")
    if args.json:
        Path(args.json).write_text(json.dumps(summary | {"controller": name}, indent=1))
    if args.report:
        try:
            from telearm.evaluation.report import write_report
        except ImportError:
            print("  report           skipped: telearm.evaluation is not available")
        else:
            page = write_report(Path(args.report))
            print(f"  report           {page}")
    return 0


# -- the parser ---------------------------------------------------------------------------------------------


def _common(p: argparse.ArgumentParser, need_input: bool = True) -> None:
    if need_input:
        p.add_argument("--input", required=True, help="recording to read")
    p.add_argument("--format", default=None, help="file format (default: guessed from the file)")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help="robot description TOML (default: %(default)s)")
    add_filter_options(p)


def add_filter_options(p: argparse.ArgumentParser) -> None:
    """The filtering options every pipeline command takes (what :func:`build_pipeline` reads)."""
    p.add_argument(
        "--filter",
        default=None,
        choices=sorted(FILTERS),
        help=f"angle filter (default: {DEFAULT_FILTER})",
    )
    p.add_argument("--param", action="append", default=[], metavar="K=V", help="filter parameter, repeatable")
    p.add_argument(
        "--joint-filter",
        default=None,
        metavar="NAME[:PRESET]",
        help="smooth the joints before the VA, as the Kinect SDK does: holt[:PRESET] (presets default, moderate, "
        "heavy, kinect2-sample) or none; given alone, no angle filter runs after it (default: none)",
    )
    p.add_argument(
        "--joint-param", action="append", default=[], metavar="K=V", help="joint smoother parameter, repeatable"
    )


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="telearm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser(
        "demo", help="the bundled Kinect recording through the whole pipeline into an emulated controller"
    )
    _common(p, need_input=False)
    p.add_argument("--input", default=str(DEMO_RECORDING), help="recording (default: the bundled KERAAL sample)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 0 = as fast as possible")
    p.add_argument("--controller", choices=["auto", "avr", "emulator"], default="auto")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("--plot", default="report/demo-angles.png", help="PNG of raw vs filtered angles ('' for none)")
    p.add_argument("--report", default=None, help="also write the evaluation report into this folder")
    p.add_argument("--json", default=None, help="write the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.add_argument("--settle", type=float, default=8.0, help="seconds to wait for the servos to reach rest")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("angles", help="batch: a whole recording to raw/filtered angles and servo commands (CSV)")
    _common(p)
    p.add_argument("--out", required=True, help="CSV to write")
    p.set_defaults(func=cmd_angles)

    p = sub.add_parser("run", help="drive a serial port from a recording (real timing) or a live source")
    _common(p, need_input=False)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--input", help="recording to replay with its real timing")
    src.add_argument("--source", help="live source: udp://host:port, webcam:N, video:path, file:path")
    p.add_argument("--port", required=True, help="serial port, e.g. /dev/ttyUSB0 (any pyserial URL)")
    p.add_argument("--baud", type=int, default=115200)
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 0 = as fast as possible")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--settle", type=float, default=0.5, help="seconds to wait for the servos to reach rest")
    p.set_defaults(func=cmd_run)

    from telearm.evaluation.commands import register as register_evaluation
    from telearm.sources.commands import register as register_sources

    register_evaluation(sub)
    register_sources(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (RobotFileError, FileNotFoundError, ConnectionError, ImportError) as e:  # ImportError: an extra
        print(f"telearm: {e}", file=sys.stderr)
        return 2
    except ValueError as e:  # FormatError and bad parameters
        print(f"telearm: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())

"""``telearm record``, ``telearm replay`` and ``telearm convert``: live sources and MCAP sessions.

Ctrl-C during ``record``/``replay`` ends the
source at the next frame: the loop sends the rest pose and the MCAP file is finalized (a second Ctrl-C
interrupts at once; the loop still sends the rest pose).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from telearm.cli.options import (
    PipelineSpec,
    add_link_options,
    add_pipeline_options,
    add_pose_options,
    build_pipeline,
    open_live_link,
    pose_source_options,
    positive_baud,
    spec_from_args,
)
from telearm.cli.view import add_view_options, pipeline_view
from telearm.errors import ExtraMissingError, ParameterError
from telearm.kinematics import RobotModel, load_robot_model
from telearm.links.base import Link
from telearm.links.open import emulated_controller_for
from telearm.links.serial_link import SerialLink
from telearm.pipeline import FrameResult, LiveSummary, Pipeline, run_live

if TYPE_CHECKING:
    from telearm.ros2_zenoh import JointStatePublisher
from telearm.shutdown import graceful_signals
from telearm.skeleton import Skeleton
from telearm.sources import SOURCE_SPECS, load_recording, open_source
from telearm.sources.base import LiveSource, Source
from telearm.sources.mcap_io import SessionWriter
from telearm.status import LiveStatus


@contextlib.contextmanager
def _graceful_interrupt(source: Source) -> Iterator[list[bool]]:
    """First Ctrl-C asks the source to end (so writers finish cleanly); the second one interrupts."""
    flag = [False]
    previous = signal.getsignal(signal.SIGINT)

    def handler(signum: int, frame: Any) -> None:
        if flag[0]:
            signal.signal(signal.SIGINT, previous)
            raise KeyboardInterrupt
        flag[0] = True
        if isinstance(source, LiveSource):
            source.stop()

    try:
        signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread: leave Ctrl-C alone
        yield flag
        return
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _until(frames: Iterable[Skeleton], flag: list[bool], writer: SessionWriter | None) -> Iterator[Skeleton]:
    for sk in frames:
        if flag[0]:
            return
        if writer is not None:
            writer.write_skeleton(sk)
        yield sk


def record_frame(writer: SessionWriter, r: FrameResult, model: RobotModel | None = None) -> None:
    """The pipeline channels of one frame (the skeleton is written as it arrives), and the robot's joints
    as a ROS 2 JointState when there is a robot model."""
    writer.write_angles(r.timestamp, r.raw.values, r.raw.confidence, r.raw.channels)
    writer.write_angles(r.timestamp, r.filtered, r.raw.confidence, r.raw.channels, filtered=True)
    writer.write_commands(r.timestamp, r.commands, r.states, r.data)
    if model is not None:
        names, radians = model.joint_state(r.servo)
        if names:
            writer.write_joint_state(r.timestamp, names, radians)


def _joint_state_model(pipe: Pipeline) -> RobotModel | None:
    """The robot model whose joints go on ``/joint_states``: None (with a one-line note) when the robot file
    has no arm chains or the ROS 2 extra is missing."""
    if not pipe.robot.extra.get("arm"):
        return None
    try:
        from telearm.sources.ros2_messages import joint_state_schema

        joint_state_schema()
    except ExtraMissingError as e:
        print(f"telearm: no /joint_states in the session: {e}")
        return None
    return load_robot_model(pipe.robot)


@contextlib.contextmanager
def _ros2_out(args: argparse.Namespace, pipe: Pipeline) -> Iterator[tuple[JointStatePublisher, RobotModel] | None]:
    """The live ``/joint_states`` publisher of ``--ros2-out`` (rmw_zenoh's wire), or None without it."""
    if not getattr(args, "ros2_out", None):
        yield None
        return
    if not pipe.robot.extra.get("arm"):
        raise ParameterError(f"--ros2-out publishes the robot's joints: {pipe.robot.name} has no [arm.*] chains")
    from telearm.ros2_zenoh import JointStatePublisher

    with JointStatePublisher(args.ros2_out, args.ros2_domain, wait_s=args.ros2_wait) as pub:
        print(f"telearm: /joint_states on {pub.key} via {args.ros2_out}"
              + ("" if pub.matched else f" (no subscriber yet after {args.ros2_wait:g} s; publishing anyway)"))
        yield pub, load_robot_model(pipe.robot)


@contextlib.contextmanager
def _link(args: argparse.Namespace, pipe: Pipeline) -> Iterator[tuple[Link, str]]:
    if args.port:
        with open_live_link(args.port, args, pipe) as link:
            yield link, args.port
        return
    with emulated_controller_for(pipe.robot, "emulator") as (path, name), open_live_link(path, args, pipe) as link:
        yield link, name


def _session(
    args: argparse.Namespace,
    spec: PipelineSpec,
    pipe: Pipeline,
    source: Source,
    frames: Iterable[Skeleton],
    out: str | None,
) -> int:
    status = LiveStatus(0, source, args.quiet)
    meta = {
        "source": args.source_name,
        "robot": spec.robot,
        "filter": spec.filter,
        "joint_filter": spec.joint_filter,
    }
    with contextlib.ExitStack() as stack:
        tap = stack.enter_context(pipeline_view(args, pipe, args.source_name))
        writer = stack.enter_context(SessionWriter(out, meta)) if out else None
        link, name = stack.enter_context(_link(args, pipe))
        signals = stack.enter_context(graceful_signals())  # SIGTERM/SIGHUP: rest, close, as Ctrl-C
        status.link = link
        flag = stack.enter_context(_graceful_interrupt(source))

        model = _joint_state_model(pipe) if writer is not None else None
        ros2 = stack.enter_context(_ros2_out(args, pipe))

        def on_frame(r: FrameResult, s: LiveSummary) -> None:
            if writer is not None:
                record_frame(writer, r, model)
            if ros2 is not None:
                names, radians = ros2[1].joint_state(r.servo)
                if names:
                    ros2[0].publish(names, radians)
            tap.on_frame(r)
            status(r, s)

        print(f"telearm: {args.source_name} -> {name}" + (f", recording {out}" if out else ""))
        summary = run_live(pipe, tap.frames(_until(frames, flag, writer)), link, on_frame)
        if ros2 is not None:
            failed = f", {ros2[0].failed} refused by Zenoh" if ros2[0].failed else ""
            print(f"/joint_states: {ros2[0].sequence} messages published{failed}")
        if writer is not None and summary.frames:
            t_end = summary.last_t
            writer.write_commands(t_end, pipe.safety.rest_commands(), ("rest",) * len(pipe.map.ids),
                                  pipe.shutdown_bytes())  # fmt: skip
        stopped = getattr(source, "dropped", None)
    status.end()
    lat = np.array(status.latency_s) * 1e3
    print(
        f"{summary.frames} frames ({summary.tracked_frames} tracked), {summary.bytes_sent} bytes to {name}; "
        + (f"latency median {np.median(lat):.1f} ms, p99 {np.percentile(lat, 99):.1f} ms; " if len(lat) else "")
        + f"held {summary.counters.held}, rested {summary.counters.rested}, clamped {summary.counters.clamped}, "
        + f"rejected {summary.counters.rejected}"
        + (", stopped by Ctrl-C" if flag[0] or (summary.interrupted and not signals) else "")
        + (f", stopped by {signal.Signals(signals[0]).name}" if signals else "")
    )
    link_line = f"{link.status().line()}; " if isinstance(link, SerialLink) else ""
    print(f"{link_line}rest pose {'sent' if summary.rest_sent else 'NOT sent (link down)'}")
    if stopped:
        print(f"dropped datagrams: {dict(stopped)}")
    if out:
        print(f"session written to {out}")
    return 0 if summary.rest_sent else 3  # docs/safety.md: exit status


def _pipeline(args: argparse.Namespace) -> tuple[PipelineSpec, Pipeline]:
    spec = spec_from_args(args)
    pipe = build_pipeline(spec)
    if not pipe.causal:
        raise ParameterError(f"filter {spec.filter!r} is an offline smoother; a live run needs a causal filter")
    return spec, pipe


def cmd_record(args: argparse.Namespace) -> int:
    spec, pipe = _pipeline(args)
    opts: dict[str, Any] = {"speed": args.speed, "format": args.format, "every": args.every}
    opts |= pose_source_options(args)
    if args.max_frames:
        opts["max_frames"] = args.max_frames
    source = open_source(args.source, **opts)
    args.source_name = args.source
    frames: Iterable[Skeleton] = source
    if args.duration:
        frames = _for_seconds(source, args.duration)
    return _session(args, spec, pipe, source, frames, args.out)


def _for_seconds(frames: Source, seconds: float) -> Iterator[Skeleton]:
    end = time.monotonic() + seconds
    for sk in frames:
        yield sk
        if time.monotonic() >= end:
            if isinstance(frames, LiveSource):
                frames.stop()
            return


def cmd_replay(args: argparse.Namespace) -> int:
    from telearm.sources.replay import replay

    seq = load_recording(args.session, "mcap" if args.session.endswith(".mcap") else None)
    args.source_name = f"{args.session} ({len(seq)} frames)"
    args.source = args.session
    spec, pipe = _pipeline(args)
    frames = replay(seq, args.speed)
    return _session(args, spec, pipe, frames, frames, args.out)


def cmd_convert(args: argparse.Namespace) -> int:
    seq = load_recording(args.input, args.format)
    out = Path(args.out)
    if out.suffix.lower() == ".mcap":
        from telearm.sources.mcap_io import write_sequence

        write_sequence(seq, out)
    elif out.suffix.lower() == ".csv":
        from telearm.formats.csv_generic import write_csv

        write_csv(out, seq)
    else:
        raise ParameterError(f"--out must end in .mcap or .csv, got {args.out}")
    print(f"{len(seq)} frames ({seq.joint_set.name}) from {args.input} -> {out}")
    return 0


def _pipeline_options(p: argparse.ArgumentParser) -> None:
    add_pipeline_options(p)
    p.add_argument("--port", default=None, help="serial port (default: an emulated controller on a pty)")
    p.add_argument("--baud", type=positive_baud, default=115200)
    add_link_options(p)
    add_view_options(p)
    p.add_argument("--quiet", action="store_true", help="no live status line")
    p.add_argument(
        "--ros2-out", nargs="?", const="tcp/127.0.0.1:7447", default=None, metavar="ENDPOINT",
        help="also publish the robot's joints live as ROS 2 /joint_states, the way rmw_zenoh carries topics, "
        "through the Zenoh router at ENDPOINT (default: rmw_zenohd's tcp/127.0.0.1:7447); needs the ros2-zenoh "
        "extra",
    )  # fmt: skip
    p.add_argument("--ros2-domain", type=int, default=0, help="ROS_DOMAIN_ID for --ros2-out (default: 0)")
    p.add_argument("--ros2-wait", type=float, default=2.0, metavar="S",
                   help="seconds to wait for a ROS 2 subscriber before the first frame (default: %(default)s)")


def register(sub: Any) -> None:
    """Add ``record``, ``replay`` and ``convert`` to the ``telearm`` subparsers."""
    p = sub.add_parser("record", help="run the pipeline on a live source and record a session MCAP")
    p.add_argument("--source", required=True, help=SOURCE_SPECS)
    p.add_argument("--out", required=True, help="session .mcap to write")
    p.add_argument("--format", default=None, help="file format of a file: source")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed of a file: source")
    add_pose_options(p)
    p.add_argument("--every", type=int, default=1, help="MediaPipe: estimate one frame in this many")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    _pipeline_options(p)
    p.set_defaults(func=cmd_record)

    p = sub.add_parser("replay", help="play a session's skeletons with their real timing into the pipeline")
    p.add_argument("session", help="session .mcap (or any recording)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, 0 = as fast as possible")
    p.add_argument("--out", default=None, help="also record the replayed session to this .mcap")
    _pipeline_options(p)
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("convert", help="convert any recording to a session MCAP or generic CSV")
    p.add_argument("--input", required=True)
    p.add_argument("--format", default=None, help="input format (default: guessed from the file)")
    p.add_argument("--out", required=True, help="output .mcap or .csv")
    p.set_defaults(func=cmd_convert)

"""``telearm keys``, ``telearm robot`` and ``telearm operator``: the two stations of a remote robot.

The robot station owns the robot file, the serial link and every safety rule; the operator station sends
the operator's arm state. They meet over Zenoh (QUIC with mutual TLS, docs/network.md).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

from telearm.skeleton import Skeleton, SkeletonSequence

DEFAULT_KEYS = "keys"


# -- telearm keys ---------------------------------------------------------------------------------------


def cmd_keys(args: argparse.Namespace) -> int:
    from telearm.errors import ExtraMissingError
    from telearm.net.transport import HINT, NetSetupError

    try:
        from telearm.net.keys import make_ca, make_station
    except ImportError:
        raise ExtraMissingError(HINT) from None

    out = Path(args.out)
    if (out / "ca.pem").exists() and not args.force:
        if not args.role:
            raise NetSetupError(f"{out}/ca.pem exists; --force makes a new CA (and invalidates every certificate)")
    elif not args.role:
        make_ca(out)
        print(f"CA               {out / 'ca.pem'} (give to both stations), {out / 'ca-key.pem'} (keep offline)")
    for role in args.role or ["operator", "robot"]:
        hosts = args.robot_host if role == "robot" else args.operator_host
        files = make_station(out, role, hosts)
        print(f"{role:16s} {files.certificate}, {files.private_key}")
    return 0


# -- telearm robot --------------------------------------------------------------------------------------


def _net_config(args: argparse.Namespace, role: str) -> Any:
    from telearm.net.transport import NetConfig

    return NetConfig(role, Path(args.keys), tuple(args.listen or ()), tuple(args.connect or ()), args.mode)


@contextlib.contextmanager
def _stop_on_signals() -> Iterator[threading.Event]:
    """An event set by SIGTERM, SIGINT or SIGHUP, so the loop can rest the servos and close cleanly."""
    stop = threading.Event()

    def handler(signum: int, _frame: Any) -> None:
        stop.set()

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)}
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _logger(quiet: bool) -> Callable[[str], None]:
    def log(message: str) -> None:
        if not quiet:
            print(message, flush=True)

    return log


def _trace_file(path: str | None) -> contextlib.AbstractContextManager[IO[str] | None]:
    if not path:
        return contextlib.nullcontext()
    return open(path, "w", buffering=1)


def cmd_robot(args: argparse.Namespace) -> int:
    from telearm.cli.options import robot_path
    from telearm.cli.video import robot_video
    from telearm.cli.view import robot_view
    from telearm.errors import ParameterError
    from telearm.links.serial_link import SerialLink
    from telearm.net.robot_station import RobotStation, StationTiming, rest_line
    from telearm.net.transport import open_session
    from telearm.protocols import make_protocol
    from telearm.servo import load_robot

    robot = load_robot(robot_path(args.robot))
    timing = StationTiming(hold_after_s=args.hold_after)
    protocol = make_protocol(robot.protocol)
    least_ms = round(3 * timing.keepalive_s * 1000)
    if args.watchdog_ms and args.watchdog_ms < least_ms:
        raise ParameterError(f"--watchdog-ms must be at least {least_ms} (three keep-alive periods)")
    log = _logger(args.quiet)
    cfg = _net_config(args, "robot")
    with _stop_on_signals() as stop, _trace_file(args.trace) as trace:
        session = open_session(cfg)
        try:
            link = SerialLink(
                args.port, args.baud or robot.baud, protocol=protocol, checksum=robot.checksum,
                handshake_s=args.handshake, watchdog_ms=args.watchdog_ms or None,
                safe_state=lambda: rest_line(robot, protocol),
            )  # fmt: skip
            with robot_view(args, robot) as view, link:  # the view starts before the port opens
                on_sent = view.publish_sent if view is not None else None
                station = RobotStation(robot, link, session, args.name, timing, log, trace, on_sent)
                with robot_video(args, session, station.boot, log) as video:
                    log(
                        f"robot {args.name}: {robot.name} on {args.port}, boot {station.boot[:8]}, listening "
                        f"{', '.join(cfg.listen) or '-'}, connecting {', '.join(cfg.connect) or '-'}"
                    )
                    station.run(stop, args.max_s)
                    if video is not None:
                        print(
                            f"robot {args.name}: video answered {video.answered} offers, refused "
                            f"{dict(video.refused)}, camera frames {video.camera.count}",
                            flush=True,
                        )
                time.sleep(0.05)  # let the rest line's reply come back before the summary
                c = station.safety.counters
                print(
                    f"robot {args.name}: {station.frames_used} frames used, {station.lines_written} lines out, "
                    f"refused {dict(station.gate.refused)}, takeovers "
                    f"{station.gate.takeovers}, clamped {c.clamped}, replies {dict(link.counts)}",
                    flush=True,
                )
        finally:
            session.close()
    return 0


# -- telearm operator -----------------------------------------------------------------------------------


def _looped(seq: SkeletonSequence, speed: float, times: int) -> Iterator[Skeleton]:
    """The recording ``times`` times in a row with real timing, its clock running on across repeats."""
    from telearm.sources.replay import replay

    span = float(seq.timestamps[-1] - seq.timestamps[0]) if len(seq) > 1 else 0.0
    step = span + (span / max(len(seq) - 1, 1))
    for k in range(times):
        for sk in replay(seq, speed):
            yield dataclasses.replace(sk, timestamp=sk.timestamp + k * step) if k else sk


def _frames(args: argparse.Namespace) -> Iterable[Skeleton]:
    if args.source:
        from telearm.cli.options import pose_source_options
        from telearm.sources import open_source

        return open_source(args.source, speed=args.speed, format=args.format, **pose_source_options(args))
    from telearm.sources import load_recording

    return _looped(load_recording(args.input, args.format), args.speed, args.loop)


def _tracker(args: argparse.Namespace) -> Any:
    from telearm.cli.options import spec_from_args
    from telearm.errors import ParameterError
    from telearm.filters import make_filter, make_joint_smoother
    from telearm.net.operator_station import ArmTracker
    from telearm.vectorize import make_vectorizer

    spec = spec_from_args(args)
    va = make_vectorizer("paper")
    try:
        joints = (
            make_joint_smoother(spec.joint_filter, **({"joints": va.inputs} | spec.joint_params))
            if spec.joint_filter != "none"
            else None
        )
        angle_filter = make_filter(spec.filter, **spec.params)
    except (TypeError, ValueError) as e:
        raise ParameterError(str(e)) from None
    if not angle_filter.causal:
        raise ParameterError(
            f"filter {angle_filter.name!r} is an offline smoother; a live station needs a causal one"
        )
    return ArmTracker(va, angle_filter, joints)


def cmd_operator(args: argparse.Namespace) -> int:
    from telearm.cli.video import operator_video
    from telearm.cli.view import operator_view, reported_servos
    from telearm.errors import LinkError
    from telearm.net.operator_station import OperatorStation
    from telearm.net.operator_status import OperatorStatus
    from telearm.net.transport import open_session
    from telearm.view.live import ViewTap

    tracker = _tracker(args)
    frames = _frames(args)
    log = _logger(args.quiet)
    cfg = _net_config(args, "operator")
    session = open_session(cfg)
    try:
        station = OperatorStation(session, tracker, args.name, log)
        log(f"operator: session {station.session_id[:8]}, connecting {', '.join(cfg.connect) or '-'}")
        if not station.wait_for_robot(args.wait_robot):
            raise LinkError(
                f"no robot {args.name!r} heard within {args.wait_robot} s (check --connect, the keys, the robot)"
            )
        status = OperatorStatus(station.figures, args.quiet)
        with (
            _trace_file(args.trace) as trace,
            _stop_on_signals() as stop,
            operator_video(args, session, log) as video,
            operator_view(args, video) as view,
        ):
            tap = ViewTap(None)

            def on_frame(frame: Any, summary: Any) -> None:
                if trace is not None and frame is not None:
                    rec = {"seq": frame.seq, "sent_ns": frame.sent_ns, "arrival_ns": station.last_arrival_ns}
                    trace.write(json.dumps(rec) + "\n")
                if view is not None and tap.last is not None:  # the skeleton, the robot as it last reported
                    servo, states = reported_servos(station.figures.robot, view.layout.servo_ids)
                    view.publish_values(tap.last, tap.last.timestamp, servo, states)
                status(frame, summary)

            summary = station.run(tap.frames(frames), on_frame, stop)
        status.end()
        time.sleep(0.2)  # the robot's last states
        fig = station.figures
        st = fig.robot
        print(
            f"operator: {summary.sent} frames sent of {summary.frames}, session {station.session_id[:8]}, "
            f"rtt median {fig.recent_rtt_ms():.2f} ms, robot {st.mode if st else '-'}, "
            f"refused by the robot {st.dropped if st else {}}",
            flush=True,
        )
        station.close()
    finally:
        session.close()
    return 0


# -- the parser -----------------------------------------------------------------------------------------


def _net_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--keys", default=DEFAULT_KEYS, help="folder made by `telearm keys` (default: %(default)s)")
    p.add_argument(
        "--listen", action="append", default=None, metavar="HOST:PORT",
        help="listen for the other station here (QUIC, repeatable)",
    )  # fmt: skip
    p.add_argument(
        "--connect", action="append", default=None, metavar="HOST:PORT",
        help="connect to the other station or a Zenoh router here (QUIC, repeatable)",
    )  # fmt: skip
    p.add_argument("--mode", choices=["peer", "client"], default="peer", help="Zenoh mode (client: via a router)")
    p.add_argument("--name", default="robot", help="the robot's name on the network (default: %(default)s)")
    p.add_argument("--trace", default=None, help="write a JSON line per frame and event to this file")
    p.add_argument("--quiet", action="store_true", help="no status line, no log lines")


def register(sub: Any) -> None:
    """Add ``keys``, ``robot`` and ``operator`` to the ``telearm`` command's subparsers."""
    from telearm.cli import video
    from telearm.cli.options import (
        DEFAULT_ROBOT,
        add_filter_options,
        add_link_options,
        add_pose_options,
        positive_baud,
    )
    from telearm.cli.view import add_operator_view_options, add_view_options

    p = sub.add_parser("keys", help="make a CA and the two stations' certificates for the network stations")
    p.add_argument("--out", default=DEFAULT_KEYS, help="folder to write (default: %(default)s)")
    p.add_argument("--robot-host", action="append", default=[], metavar="NAME",
                   help="a name or address the operator uses to reach the robot (repeatable)")  # fmt: skip
    p.add_argument("--operator-host", action="append", default=[], metavar="NAME",
                   help="a name or address the robot uses to reach the operator (repeatable)")  # fmt: skip
    p.add_argument("--role", action="append", choices=["operator", "robot"],
                   help="only (re)make this station's certificate with the existing CA")  # fmt: skip
    p.add_argument("--force", action="store_true", help="replace an existing CA")
    p.set_defaults(func=cmd_keys)

    p = sub.add_parser("robot", help="the robot station: arm frames from the network -> safety -> serial port")
    _net_options(p)
    p.add_argument("--robot", default=DEFAULT_ROBOT, help="robot description TOML (default: %(default)s)")
    p.add_argument("--port", required=True, help="serial port of the servo controller (any pyserial URL)")
    p.add_argument("--baud", type=positive_baud, default=None, help="baud rate (default: the robot file's)")
    p.add_argument("--hold-after", type=float, default=0.1, help="seconds without a frame before holding")
    add_link_options(p)
    video.add_robot_options(p)
    add_view_options(p)
    p.set_defaults(watchdog_ms=300)
    p.add_argument("--max-s", type=float, default=None, help="stop after this many seconds")
    p.set_defaults(func=cmd_robot)

    p = sub.add_parser("operator", help="the operator station: a sensor or recording -> arm state -> network")
    _net_options(p)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--input", help="recording to replay with its real timing")
    src.add_argument("--source", help="live source: udp://127.0.0.1:PORT, webcam:N, video:path, openni:")
    p.add_argument("--format", default=None, help="file format (default: guessed from the file)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed (default: real time)")
    p.add_argument("--loop", type=int, default=1, help="play the recording this many times")
    add_pose_options(p)
    p.add_argument("--wait-robot", type=float, default=10.0, help="seconds to wait for the robot to be heard")
    add_filter_options(p)
    video.add_operator_options(p)
    add_operator_view_options(p)
    p.set_defaults(func=cmd_operator)

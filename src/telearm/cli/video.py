"""The camera options of ``telearm robot`` (``--camera``) and ``telearm operator`` (``--video``), and their
set-up: the robot serves its camera over WebRTC, the operator receives it (docs/network.md)."""

from __future__ import annotations

import argparse
import contextlib
import re
from collections.abc import Callable, Iterator
from typing import Any

from telearm.errors import ParameterError


def _size(text: str) -> tuple[int, int]:
    from telearm.video.stamp import size

    m = re.fullmatch(r"(\d+)x(\d+)", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 640x480, got {text!r}")
    h, w = size()
    if int(m[1]) < w or int(m[2]) < h:
        raise argparse.ArgumentTypeError(f"{text}: at least {w}x{h} (the frame stamp must fit)")
    return int(m[1]), int(m[2])


def _addresses(args: argparse.Namespace) -> tuple[str, ...] | None:
    from telearm.video.ice import default_addresses

    if args.video_address:
        return tuple(args.video_address)
    return default_addresses([*(args.listen or ()), *(args.connect or ())])


def _address_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--video-address", action="append", default=None, metavar="IP",
        help="offer only this local address for the video (repeatable; default: loopback when every "
        "--listen/--connect is on loopback, else every interface)",
    )  # fmt: skip


def _camera(text: str) -> Any:
    from telearm.errors import TelearmError
    from telearm.video.camera import parse_camera

    try:
        return parse_camera(text)
    except TelearmError as e:  # at parse time: before a session or a serial port is opened
        raise argparse.ArgumentTypeError(str(e)) from None


def add_robot_options(p: argparse.ArgumentParser) -> None:
    from telearm.video.camera import CAMERA_SPECS

    p.add_argument(
        "--camera", type=_camera, default=None, metavar="SPEC",
        help=f"send this camera to the operator over WebRTC: {CAMERA_SPECS}",
    )  # fmt: skip
    p.add_argument(
        "--camera-size", type=_size, default=(640, 480), metavar="WxH",
        help="scale the camera down to fit this (default: 640x480)",
    )  # fmt: skip
    _address_option(p)


def add_operator_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--video", action="store_true", help="receive the robot's camera (WebRTC)")
    p.add_argument(
        "--video-http", type=_page_address, default=None, metavar="HOST:PORT",
        help="serve the robot's camera to a browser here, on loopback (implies --video; port 0: any free one)",
    )  # fmt: skip
    p.add_argument(
        "--video-trace", default=None, help="write a JSON line per received video frame (implies --video)"
    )
    _address_option(p)


@contextlib.contextmanager
def robot_video(args: argparse.Namespace, session: Any, boot: str, log: Callable[[str], None]) -> Iterator[Any]:
    """The robot's :class:`~telearm.video.server.VideoServer` while the block runs (None without --camera)."""
    if not args.camera:
        yield None
        return
    from telearm.video import ice
    from telearm.video.camera import open_camera
    from telearm.video.server import VideoServer

    spec = args.camera
    ice.use_addresses(_addresses(args))
    server = VideoServer(session, args.name, boot, lambda: open_camera(spec, args.camera_size), log)
    log(f"robot {args.name}: camera {spec.kind}:{spec.target or f'{spec.width}x{spec.height}'} for the operator")
    try:
        yield server
    finally:
        server.close()


def _page_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` of the camera page, loopback only: the page has no authentication of its own."""
    from telearm.video.ice import is_loopback

    host, colon, port = text.rpartition(":")
    host = host.strip("[]")
    if not colon or not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise argparse.ArgumentTypeError(f"expected HOST:PORT, e.g. 127.0.0.1:8088, got {text!r}")
    if not is_loopback(host):
        raise argparse.ArgumentTypeError(
            f"{text}: the camera page has no login, so it listens on loopback only (127.0.0.1, ::1)"
        )
    return host, int(port)


@contextlib.contextmanager
def operator_video(args: argparse.Namespace, session: Any, log: Callable[[str], None]) -> Iterator[Any]:
    """The operator's :class:`~telearm.video.receiver.VideoReceiver` while the block runs (None if not asked)."""
    if not (args.video or args.video_http or args.video_trace):
        yield None
        return
    from telearm.video import ice
    from telearm.video.page_camera import PageCamera
    from telearm.video.receiver import VideoReceiver
    from telearm.video.sinks import CameraPage, LatestFrame, TraceSink

    ice.use_addresses(_addresses(args))
    with contextlib.ExitStack() as stack:
        sinks: list[Any] = []
        if args.video_trace:
            sinks.append(TraceSink(stack.enter_context(open(args.video_trace, "w", buffering=1))))
        latest = LatestFrame()
        if args.video_http:
            sinks.append(latest)
        receiver = VideoReceiver(session, args.name, sinks, log)
        stack.callback(
            lambda: print(
                f"operator: video {receiver.frames} frames received, {receiver.stamped} with a readable stamp, "
                f"{receiver.offers} offers",
                flush=True,
            )
        )  # after the receiver has closed: these are all the frames
        stack.callback(receiver.close)
        if args.video_http:
            host, port = args.video_http
            try:
                page = CameraPage(latest, host, port, PageCamera(receiver))
            except OSError as e:
                raise ParameterError(f"--video-http {host}:{port}: cannot listen: {e}") from None
            stack.callback(page.close)
            print(f"operator: the robot's camera at {page.url}", flush=True)
        receiver.start()
        yield receiver

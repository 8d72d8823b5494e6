"""``telearm view`` (a session MCAP with a frame scrubber) and the ``--view`` option of the live commands."""

from __future__ import annotations

import argparse
import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

import numpy as np

from telearm.cli.options import DEFAULT_ROBOT, robot_path
from telearm.pipeline import IDLE, Pipeline


def add_view_options(p: argparse.ArgumentParser) -> None:
    """``--view``: the live 3D view in the browser, at a URL the command prints (loopback only)."""
    p.add_argument("--view", action="store_true", help="show the run live in the browser (needs telearm[view])")
    p.add_argument(
        "--view-port", type=int, default=0, metavar="PORT", help="the page's port (default: a free one)"
    )


@contextlib.contextmanager
def pipeline_view(args: argparse.Namespace, pipe: Pipeline, title: str) -> Iterator[Any]:
    """The live view of ``pipe``'s run when ``--view`` was given (a :class:`telearm.view.live.ViewTap`), else a
    tap that does nothing."""
    from telearm.view.live import ViewTap

    if not getattr(args, "view", False):
        yield ViewTap(None)
        return
    from telearm.view.live import layout_for, optional_view

    layout = layout_for(pipe.vectorizer.channels, tuple(int(i) for i in pipe.map.ids), pipe.robot.source)
    with optional_view(True, layout, port=args.view_port, title=title) as view:
        yield ViewTap(view)
        if view is not None and view.counts.dropped:
            c = view.counts
            print(f"telearm: the view missed {c.dropped} of {c.sent + c.dropped} frames (the view was behind)")


def add_operator_view_options(p: argparse.ArgumentParser) -> None:
    """``--view`` for the operator station: its skeleton and the robot as the robot station reports it."""
    add_view_options(p)
    p.add_argument("--view-robot", default=DEFAULT_ROBOT, help="robot file to draw (default: %(default)s)")


def reported_servos(state: Any, servo_ids: tuple[int, ...]) -> tuple[np.ndarray, tuple[str, ...]]:
    """The servo angles and states a robot station reported (``RobotState``), in ``servo_ids``' order:
    NaN and idle for servos it did not report."""
    servo = np.full(len(servo_ids), np.nan)
    states = [IDLE] * len(servo_ids)
    if state is not None:
        at = {int(i): k for k, i in enumerate(servo_ids)}
        for i, target, st in zip(state.servo_ids, state.targets, state.servo_states, strict=False):
            k = at.get(int(i))
            if k is not None:
                servo[k] = float(target)
                states[k] = st
    return servo, tuple(states)


@contextlib.contextmanager
def operator_view(args: argparse.Namespace, video: Any) -> Iterator[Any]:
    """The operator station's live view when ``--view`` was given (else None), with the robot's camera
    from ``video`` (a VideoReceiver, or None) in its page."""
    if not getattr(args, "view", False):
        yield None
        return
    from telearm.kinematics import load_robot_model
    from telearm.skeleton import CANONICAL
    from telearm.view.frame import ViewLayout
    from telearm.view.live import optional_view

    path = robot_path(args.view_robot)
    model = load_robot_model(path)
    assert model.robot is not None
    layout = ViewLayout(CANONICAL.name, (), tuple(int(s.id) for s in model.robot.servos), str(path))
    camera = None
    if video is not None:
        from telearm.video.page_camera import PageCamera

        camera = PageCamera(video)
    with optional_view(True, layout, port=args.view_port, camera=camera, title="operator") as view:
        yield view


@contextlib.contextmanager
def robot_view(args: argparse.Namespace, robot: Any) -> Iterator[Any]:
    """The robot station's live view when ``--view`` was given (else None): ``robot`` posed by the commands
    the station sends, each arm coloured by its state. The camera slot stays empty: the page's camera
    (:class:`telearm.video.page_camera.PageCamera`) relays a received track, and the robot has none."""
    if not getattr(args, "view", False):
        yield None
        return
    from telearm.skeleton import CANONICAL
    from telearm.view.frame import ViewLayout
    from telearm.view.live import optional_view

    layout = ViewLayout(CANONICAL.name, (), tuple(int(s.id) for s in robot.servos), str(robot.source))
    with optional_view(True, layout, port=args.view_port, title=f"robot {args.name}") as view:
        yield view
        if view is not None and view.counts.dropped:
            c = view.counts
            print(f"telearm: the view missed {c.dropped} of {c.sent + c.dropped} lines (the view was behind)")


def cmd_view(args: argparse.Namespace) -> int:
    from telearm.sources.mcap_io import read_session
    from telearm.view.live import require_view_extra
    from telearm.view.session import SessionView, serve_session

    require_view_extra()
    robot = args.robot or read_session(args.session).metadata.get("robot") or DEFAULT_ROBOT
    stop = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        with SessionView(args.session, robot_path(robot), port=args.view_port) as view:
            print(
                f"telearm: {args.session} ({len(view.frames)} frames) at {view.url} (Ctrl-C to stop)", flush=True
            )
            serve_session(view, stop)
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0


def register(sub: Any) -> None:
    """Add ``view`` to the ``telearm`` subparsers."""
    p = sub.add_parser("view", help="a session MCAP in the browser: 3D, with a frame scrubber (telearm[view])")
    p.add_argument("session", help="session .mcap (telearm record / replay --out)")
    p.add_argument("--robot", default=None, help="robot file (default: the one the session names)")
    p.add_argument(
        "--view-port", type=int, default=0, metavar="PORT", help="the page's port (default: a free one)"
    )
    p.set_defaults(func=cmd_view)

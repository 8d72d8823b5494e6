"""``telearm calibrate``: jog each servo to the zero pose and its stops, write a calibrated robot file."""

from __future__ import annotations

import argparse
import contextlib
import sys
import termios
import tty
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from telearm.calibration import HELP, MARGIN_DEG, Calibration, write_calibrated
from telearm.cli.options import DEFAULT_ROBOT, positive_baud, robot_path
from telearm.errors import ParameterError
from telearm.links.open import open_link
from telearm.protocols import make_protocol
from telearm.servo import load_robot


def keys(stream: IO[str]) -> Iterator[str]:
    """Single key presses: raw (cbreak) from a terminal, else one character at a time from the stream."""
    if stream.isatty():
        fd = stream.fileno()
        old = termios.tcgetattr(fd)
        try:
            tty.setcbreak(fd)
            while ch := stream.read(1):
                yield ch
        finally:
            termios.tcsetattr(fd, termios.TCSADRAIN, old)
        return
    while ch := stream.read(1):
        if not ch.isspace() or ch == "\n":
            yield ch


@contextlib.contextmanager
def _port(port: str | None, robot_ids: tuple[int, ...]) -> Iterator[tuple[str, str]]:
    if port:
        yield port, port
        return
    from telearm.links.emulator import emulated_controller

    with emulated_controller(ids=robot_ids) as (path, _ctl):
        yield path, "emulated controller (try it out; give --port for a real robot)"


def cmd_calibrate(args: argparse.Namespace) -> int:
    source = robot_path(args.robot)
    robot = load_robot(source)
    out = Path(args.out) if args.out else source.with_name(source.stem + ".calibrated.toml")
    if out.resolve() == source.resolve():
        raise ParameterError("--out must not be the robot file itself: calibration writes a copy")
    protocol = make_protocol(robot.protocol, robot.model)
    ids = tuple(s.id for s in robot.servos)
    with _port(args.port, ids) as (port, name), open_link(port, args.baud, protocol, ids) as link:
        print(f"telearm calibrate: {robot.name} on {name}")
        print("Put the robot where every joint can move freely. Zero pose = the robot file's rest pose.")
        print(HELP)
        cal = Calibration(robot, protocol, link.write, margin=args.margin)
        print(cal.status(), flush=True)
        for k in keys(sys.stdin):
            print(cal.key(k), flush=True)
            if cal.done:
                break
    if not cal.saved:
        print("nothing written")
        return 1 if not cal.done else 0
    calibrated = write_calibrated(source, cal.values(), out)
    print(f"wrote {out} ({len(calibrated.servos)} servos; it loads as a robot file: use --robot {out})")
    return 0


def register(sub: Any) -> None:
    """Add ``calibrate`` to the ``telearm`` subparsers."""
    p = sub.add_parser("calibrate", help="jog each servo to its zero pose and stops; write a calibrated copy")
    p.add_argument("--robot", default=DEFAULT_ROBOT, help="robot file to start from (default: %(default)s)")
    p.add_argument("--port", default=None, help="serial port of the robot (default: an emulated controller)")
    p.add_argument("--baud", type=positive_baud, default=115200)
    p.add_argument("--out", default=None, help="calibrated copy to write (default: <robot>.calibrated.toml)")
    p.add_argument(
        "--margin",
        type=float,
        default=MARGIN_DEG,
        help="degrees kept inside each marked stop (default: %(default)s)",
    )
    p.set_defaults(func=cmd_calibrate)

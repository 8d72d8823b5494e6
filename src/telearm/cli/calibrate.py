"""``telearm calibrate``: jog each servo to the zero pose and its stops, write a calibrated robot file; with
``--operator``, capture the operator's poses, write an operator file and check the servos' signs on the robot."""

from __future__ import annotations

import argparse
import contextlib
import sys
import termios
import time
import tty
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from telearm.calibration import HELP, MARGIN_DEG, Calibration, write_calibrated
from telearm.cli.options import DEFAULT_ROBOT, positive_baud, robot_path
from telearm.errors import ParameterError
from telearm.links.open import emulated_controller_for, open_link
from telearm.protocols import MODEL_PROTOCOLS, make_protocol
from telearm.servo import Robot, load_robot
from telearm.skeleton import SkeletonSequence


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
def _port(port: str | None, robot: Robot) -> Iterator[tuple[str, str]]:
    """The robot's port, or an emulated controller that speaks its protocol (a Dynamixel bus for Dynamixel)."""
    if port:
        yield port, port
        return
    hint = " (try it out; give --port for a real robot)"
    if robot.protocol in MODEL_PROTOCOLS:
        with emulated_controller_for(robot, "emulator") as (path, name):
            yield path, name + hint
        return
    from telearm.links.emulator import emulated_controller

    with emulated_controller(ids=tuple(s.id for s in robot.servos)) as (path, _ctl):
        yield path, "emulated controller" + hint


def _capture_frames(spec: str, seconds: float, fmt: str | None) -> SkeletonSequence:
    """The capture: a recording as it is, or ``seconds`` of a live source while the prompts say what to do."""
    from telearm.sources import load_recording, open_source

    path = Path(spec)
    if path.exists() and not spec.startswith(("udp:", "webcam:", "video:", "openni:")):
        return load_recording(path, fmt)
    source = open_source(spec)
    prompts = [(0.0, "arms down"), (seconds / 3, "T-pose: arms straight out to the sides"),
               (2 * seconds / 3, "arms straight forward")]  # fmt: skip
    frames = []
    start = time.monotonic()
    print(f"capturing {seconds:g} s from {spec}: hold each pose until the next prompt", flush=True)
    for sk in source:
        now = time.monotonic() - start
        while prompts and now >= prompts[0][0]:
            print(f"  now: {prompts.pop(0)[1]}", flush=True)
        frames.append(sk)
        if now >= seconds:
            break
    stop = getattr(source, "stop", None)
    if stop is not None:
        stop()
    if not frames:
        raise ParameterError(f"--operator {spec}: no frames arrived in {seconds:g} s")
    return SkeletonSequence.from_frames(frames, source=spec)


def cmd_operator(args: argparse.Namespace, source: Path) -> int:
    """The operator half: lengths into an operator file, then the signs checked on the robot."""
    from telearm.kinematics import load_robot_model
    from telearm.operator_file import KEYS, write_operator
    from telearm.pose.named_poses import LABELS, capture
    from telearm.sign_check import SignCheck

    cap = capture(_capture_frames(args.operator, args.seconds, args.format))
    held = ", ".join(f"{LABELS[p]} {h.t0:.1f}-{h.t1:.1f} s" for p, h in cap.holds.items())
    print(f"poses held: {held}")
    lengths = write_operator(Path(args.operator_out), cap.lengths, f"from {args.operator}")
    print(f"wrote {args.operator_out}: " + ", ".join(f"{k} {v:.3f} m" for k, v in zip(KEYS, lengths, strict=True)))
    if args.no_robot:
        return 0
    robot = load_robot(source)
    model = load_robot_model(robot)
    protocol = make_protocol(robot.protocol, robot.model)
    ids = tuple(s.id for s in robot.servos)
    with _port(args.port, robot) as (port, name), open_link(port, args.baud or robot.baud, protocol, ids) as link:
        print(f"sign check: {robot.name} on {name}. Watch the robot; answer y or n for each move.")
        check = SignCheck(model, protocol, link.write, cap.directions)
        print(check.prompt(), flush=True)
        for k in keys(sys.stdin):
            print(check.key(k), flush=True)
            if check.done:
                break
        else:
            print("input ended before every servo was checked: nothing written to the robot file")
            return 1
    if not check.wrong:
        return 0
    out = Path(args.out) if args.out else _copy_name(source)
    print(f"flip invert on servo {', '.join(map(str, check.wrong))} in {out}? y / n", flush=True)
    answer = next(keys(sys.stdin), "n")
    if answer != "y":
        print("robot file left as it is")
        return 0
    write_calibrated(source, check.values(), out)
    print(f"wrote {out}: invert flipped on servo {', '.join(map(str, check.wrong))} (rest pose kept)")
    return 0


def _copy_name(source: Path) -> Path:
    """Where a calibration writes: ``<robot>.calibrated.toml``, or the file itself when it is such a copy."""
    if source.name.endswith(".calibrated.toml"):
        return source
    return source.with_name(source.stem + ".calibrated.toml")


def cmd_calibrate(args: argparse.Namespace) -> int:
    source = robot_path(args.robot)
    if args.operator:
        return cmd_operator(args, source)
    robot = load_robot(source)
    out = Path(args.out) if args.out else _copy_name(source)
    if out.resolve() == source.resolve() and not source.name.endswith(".calibrated.toml"):
        raise ParameterError("--out must not be the robot file itself: calibration writes a copy")
    protocol = make_protocol(robot.protocol, robot.model)
    ids = tuple(s.id for s in robot.servos)
    with _port(args.port, robot) as (port, name), open_link(port, args.baud or robot.baud, protocol, ids) as link:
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
    p.add_argument(
        "--baud", type=positive_baud, default=None, help="baud rate (default: the robot file's [robot] baud)"
    )
    p.add_argument("--out", default=None, help="calibrated copy to write (default: <robot>.calibrated.toml)")
    p.add_argument(
        "--margin",
        type=float,
        default=MARGIN_DEG,
        help="degrees kept inside each marked stop (default: %(default)s)",
    )
    p.add_argument(
        "--operator", default=None, metavar="SOURCE",
        help="calibrate the operator instead: a recording or a live source (udp://, webcam:N, ...) in which "
        "they hold arms down, a T-pose and arms forward; writes --operator-out, then checks each servo's sign "
        "on the robot",
    )  # fmt: skip
    p.add_argument("--operator-out", default="operator.toml", help="operator file to write (default: %(default)s)")
    p.add_argument("--seconds", type=float, default=10.0, help="live capture length (default: %(default)s)")
    p.add_argument("--format", default=None, help="file format of a recording --operator (default: guessed)")
    p.add_argument("--no-robot", action="store_true", help="with --operator: write the operator file only")
    p.set_defaults(func=cmd_calibrate)

"""The ``telearm`` command: the parser, and ``main``, which turns a user's error into one line and exit 2.

One module per command family registers its subcommands: ``live`` (demo, run), ``batch`` (angles),
``session`` (record, replay, convert), ``evaluate`` (eval, report), ``calibrate``, ``stations``
(keys, robot, operator: the two network stations) and ``view`` (a session in the browser). Stages never
import this package.
"""

from __future__ import annotations

import argparse
import sys

from telearm.cli import batch, calibrate, evaluate, live, session, stations, view
from telearm.cli.live import DEMO_RECORDING
from telearm.errors import TelearmError

__all__ = ["DEMO_RECORDING", "main", "make_parser"]


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="telearm", description="Drive a robot's arms from a person's tracked motion."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    live.register(sub)
    batch.register(sub)
    evaluate.register(sub)
    session.register(sub)
    calibrate.register(sub)
    stations.register(sub)
    view.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except TelearmError as e:
        print(f"telearm: {e}", file=sys.stderr)
        return 2

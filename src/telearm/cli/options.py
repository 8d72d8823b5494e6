"""What every pipeline command takes from its command line, parsed once into typed values.

``--param KEY=VALUE`` is read the same way everywhere (the live commands, evaluation, the bench): JSON
scalars (``3``, ``2.5``, ``true``, ``false``, ``null``), anything else as text; then checked against the
filter's own signature so a typo or a wrong type is a clear error at start, not a traceback mid-run.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import types
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from telearm.errors import ParameterError, TelearmError
from telearm.filters import FILTERS, filter_class, make_joint_smoother, smoothing_label
from telearm.links.base import Link
from telearm.links.open import open_link
from telearm.pipeline import Pipeline
from telearm.protocols import make_protocol
from telearm.servo import Robot, load_robot
from telearm.vectorize import RETARGETERS, make_retargeter

ParamValue = bool | int | float | str | None

REPO = Path(__file__).resolve().parents[3]
DEFAULT_ROBOT = "robots/telebot.toml"
#: telearm's default smoothing: the angle filter, and the joint stage before the VA (off; docs/filters.md says
#: why).
DEFAULT_FILTER, DEFAULT_JOINT_FILTER = "telearm", "none"
#: What evaluation compares against when no filter is named: the paper's own filter.
EVAL_DEFAULT_FILTER = "paper-lkf"
#: ``--latency low``: what the profile changes, each a setting that exists on its own (docs/latency.md): the
#: angle filter's process noise doubled (less lag for a little more jitter: bench/latency.py), the robot's
#: ramp off (every servo's speed 0: the controller moves at once; limits stay the robot file's) and, on the
#: MediaPipe sources, MediaPipe's own landmark smoothing off. The link's baud is the controller's: flash the
#: 1 Mbaud build and pass ``--baud 1000000``.
LATENCY_PROFILES = ("default", "low")
LOW_LATENCY_FILTER_PARAMS: dict[str, ParamValue] = {"q": 28000.0}
#: Skeleton -> channels (``RETARGETERS``): ``kinematic`` (the robot's joint angles that reproduce the operator's
#: segment directions, telearm.vectorize.kinematic) by default; ``paper`` is the paper's VA, as published.
DEFAULT_RETARGET = "kinematic"


def parse_value(text: str) -> ParamValue:
    """A JSON scalar (number, true, false, null) where the text is one, else the text itself."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError:
        return text
    if isinstance(value, bool | int | float | str) or value is None:
        return value
    raise ParameterError(f"expected a number, true, false, null or text, got {text!r}")


def parse_params(pairs: Iterable[str] | None, option: str = "--param") -> dict[str, ParamValue]:
    """``KEY=VALUE`` pairs as typed values; a pair without ``=`` or a key given twice is an error."""
    out: dict[str, ParamValue] = {}
    for pair in pairs or ():
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ParameterError(f"{option} expects KEY=VALUE, got {pair!r}")
        if key in out:
            raise ParameterError(f"{option} {key} is given twice")
        out[key] = parse_value(text.strip())
    return out


def _accepts(hint: Any, value: ParamValue) -> bool:
    """Whether ``value`` fits the type hint of a filter parameter (an int is a fine float, a bool is not)."""
    if hint is inspect.Parameter.empty or hint is Any:
        return True
    origin = typing.get_origin(hint)
    if origin is typing.Union or origin is types.UnionType:
        return any(_accepts(h, value) for h in typing.get_args(hint))
    if origin is typing.Literal:
        return value in typing.get_args(hint)
    if hint is type(None):
        return value is None
    if hint is float:
        return isinstance(value, int | float) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True


def check_filter_params(name: str, params: dict[str, ParamValue]) -> None:
    """Every key a parameter of filter ``name``, every value of its type; ParameterError otherwise."""
    cls = filter_class(name)
    hints = typing.get_type_hints(cls.__init__)
    sig = inspect.signature(cls.__init__)
    known = [p for p in sig.parameters if p != "self"]
    for key, value in params.items():
        if key not in known:
            raise ParameterError(
                f"filter {name!r} has no parameter {key!r}; it takes: {', '.join(known) or 'none'}"
            )
        hint = hints.get(key, inspect.Parameter.empty)
        if not _accepts(hint, value):
            want = getattr(hint, "__name__", None) or str(hint).replace("typing.", "")
            raise ParameterError(f"filter {name!r}: --param {key}={json.dumps(value)} must be {want}")


@dataclass(frozen=True)
class PipelineSpec:
    """A pipeline as the user asked for it: robot file, angle filter and joint stage, with their parameters."""

    robot: str = DEFAULT_ROBOT
    filter: str = DEFAULT_FILTER
    params: dict[str, ParamValue] = field(default_factory=dict)
    joint_filter: str = DEFAULT_JOINT_FILTER
    joint_params: dict[str, ParamValue] = field(default_factory=dict)
    #: ``kinematic`` or ``paper``; None: ``kinematic`` when the robot file describes its arms ([arm.*]), else
    #: ``paper`` (a robot described by its servos alone has no chain to solve on)
    retarget: str | None = None
    #: An operator file (``telearm calibrate --operator``) whose arm lengths seed the tracking gate; None: the
    #: gate learns them from the first frames
    operator: str | None = None
    #: False: every servo's ramp speed 0 (the controller moves at once; ``--latency low``); True: the robot file's
    ramp: bool = True

    @property
    def label(self) -> str:
        return smoothing_label(self.filter, self.joint_filter)


def resolve_smoothing(
    filter_name: str | None, joint_filter: str | None, default: str = DEFAULT_FILTER
) -> tuple[str, str]:
    """(angle filter, joint smoother) from ``--filter`` and ``--joint-filter``: neither given -> ``default``
    and no joint stage; one given -> that one alone (``--filter paper-lkf`` is the paper's pipeline); both ->
    both."""
    if filter_name is None and joint_filter is None:
        return default, DEFAULT_JOINT_FILTER
    return (filter_name or "none"), (joint_filter or "none")


def spec_from_args(args: argparse.Namespace, default_filter: str = DEFAULT_FILTER) -> PipelineSpec:
    """The :class:`PipelineSpec` of a parsed command line (the options :func:`add_pipeline_options` adds)."""
    f, j = resolve_smoothing(getattr(args, "filter", None), getattr(args, "joint_filter", None), default_filter)
    params = parse_params(getattr(args, "param", None))
    low = getattr(args, "latency", "default") == "low"
    if low and f == DEFAULT_FILTER and getattr(args, "filter", None) is None:
        params = LOW_LATENCY_FILTER_PARAMS | params  # the user's own --param wins
    check_filter_params(f, params)
    return PipelineSpec(
        robot=getattr(args, "robot", DEFAULT_ROBOT) or DEFAULT_ROBOT,
        filter=f,
        params=params,
        joint_filter=j,
        joint_params=parse_params(getattr(args, "joint_param", None), "--joint-param"),
        retarget=getattr(args, "retarget", None),
        operator=getattr(args, "operator", None),
        ramp=not low,
    )


def robot_path(arg: str) -> Path:
    """A robot file as given, or relative to the project (so the default works from any directory)."""
    p = Path(arg)
    return p if p.exists() or p.is_absolute() else REPO / p


def resolve_retarget(retarget: str | None, robot: Robot, filter_name: str = DEFAULT_FILTER) -> str:
    """The retargeter to run: as asked, or (None) the default where the robot has arm chains, else ``paper``;
    ``--filter paper-lkf`` alone is the paper's pipeline, so it picks ``paper`` too."""
    if retarget is None:
        from telearm.vectorize.kinematic import PAPER_ONLY_FILTERS

        if filter_name in PAPER_ONLY_FILTERS:
            return "paper"
        return DEFAULT_RETARGET if robot.extra.get("arm") else "paper"
    if retarget not in RETARGETERS:
        raise ParameterError(f"unknown retargeter {retarget!r}; known: {', '.join(RETARGETERS)}")
    return retarget


def build_pipeline(spec: PipelineSpec) -> Pipeline:
    """The live/batch pipeline of ``spec``: the retargeter (kinematic or the paper's VA), the chosen filters,
    the robot's servo map."""
    robot = load_robot(robot_path(spec.robot))
    if not spec.ramp:
        robot = without_ramp(robot)
    retarget = resolve_retarget(spec.retarget, robot, spec.filter)
    try:
        va, angle_filter = make_retargeter(retarget, robot, spec.filter, spec.params)
        joints = (
            make_joint_smoother(spec.joint_filter, **({"joints": va.inputs} | spec.joint_params))
            if spec.joint_filter != "none"
            else None
        )
    except TelearmError:
        raise  # a robot file without arm chains, ...: already a clear user error
    except (TypeError, ValueError) as e:
        raise ParameterError(str(e)) from None
    if spec.operator:
        _seed_gate(va, spec.operator)
    return Pipeline(va, angle_filter, robot, joint_smoother=joints)


def without_ramp(robot: Robot) -> Robot:
    """``robot`` with every servo's ramp speed 0: the controller moves each servo at once, within the same limits
    (the rest pose keeps its own ``rest_speed``)."""
    return dataclasses.replace(robot, servos=tuple(dataclasses.replace(s, speed=0.0) for s in robot.servos))


def _seed_gate(va: object, operator: str) -> None:
    """Seed the kinematic retargeter's tracking gate with an operator file's lengths."""
    from telearm.operator_file import load_operator
    from telearm.vectorize.kinematic import KinematicRetargeter

    if not isinstance(va, KinematicRetargeter):
        raise ParameterError("--operator seeds the kinematic retargeter's gate: --retarget paper has none")
    va.gate.seed(load_operator(operator))


def add_filter_options(p: argparse.ArgumentParser, default: str = DEFAULT_FILTER) -> None:
    """``--filter``/``--param``/``--joint-filter``/``--joint-param``, as every pipeline command takes them."""
    p.add_argument("--filter", default=None, choices=sorted(FILTERS), help=f"angle filter (default: {default})")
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


def add_retarget_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--retarget",
        default=None,
        choices=RETARGETERS,
        help="kinematic: the robot's joint angles that put its arms along the operator's (IK on the robot's "
        "chains); paper: the paper's VA angles through its map() (default: kinematic where the robot file has "
        "[arm.*] chains, else paper)",
    )


def add_pipeline_options(p: argparse.ArgumentParser) -> None:
    """The robot file, the retargeter and the filtering options: what :func:`spec_from_args` reads."""
    p.add_argument("--robot", default=DEFAULT_ROBOT, help="robot description TOML (default: %(default)s)")
    p.add_argument(
        "--operator", default=None, metavar="FILE",
        help="operator file from `telearm calibrate --operator`: its arm lengths seed the tracking gate "
        "(default: the gate learns them from the first frames)",
    )  # fmt: skip
    add_retarget_option(p)
    add_filter_options(p)


def add_link_options(p: argparse.ArgumentParser) -> None:
    """The serial-link safety options every live command takes (what :func:`open_live_link` reads)."""
    p.add_argument(
        "--watchdog-ms", type=_watchdog_ms, default=400, metavar="MS",
        help="switch the controller's command watchdog on at start: if the host dies, the controller stops "
        "the servos after this long without a move (0: off; default: %(default)s; SSC-32/Maestro have none)",
    )  # fmt: skip
    p.add_argument(
        "--handshake", type=float, default=1.0, metavar="S",
        help="seconds to wait for the controller's answer to a status query at open (default: %(default)s)",
    )  # fmt: skip


def add_pose_options(p: argparse.ArgumentParser) -> None:
    """``--pose-model`` and ``--pose-smoothing``, for the MediaPipe sources (``webcam:N``, ``video:path``)."""
    p.add_argument(
        "--pose-model", "--model", dest="pose_model", default=None, metavar="full|lite|FILE.task",
        help="MediaPipe pose model: full (default, in the wheel), lite (faster; only if its .tflite is in the "
        "mediapipe package: never downloaded) or a PoseLandmarker .task file",
    )  # fmt: skip
    p.add_argument(
        "--pose-smoothing", choices=["on", "off"], default=None,
        help="MediaPipe's own landmark smoothing (off: less lag before telearm's filter, more jitter; default: "
        "on, off with --latency low)",
    )  # fmt: skip
    p.add_argument(
        "--latency", choices=LATENCY_PROFILES, default="default",
        help="low: every optional delay off (MediaPipe's smoothing, the robot's ramp) and a lighter angle filter, "
        "for more jitter (docs/latency.md; the link's baud stays --baud's: 1000000 needs the 1 Mbaud firmware)",
    )  # fmt: skip


def pose_source_options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``open_source`` options of :func:`add_pose_options`' flags (only those the user set)."""
    opts: dict[str, Any] = {}
    if getattr(args, "pose_model", None):
        opts["model"] = args.pose_model
    smoothing = getattr(args, "pose_smoothing", None)
    if smoothing == "off" or (smoothing is None and getattr(args, "latency", "default") == "low"):
        opts["smooth"] = False
    return opts


def _watchdog_ms(text: str) -> int:
    try:
        ms = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"watchdog must be whole milliseconds, got {text!r}") from None
    if not 0 <= ms <= 60000:
        raise argparse.ArgumentTypeError(f"watchdog must be 0..60000 ms, got {ms}")
    return ms


def open_live_link(port: str, args: argparse.Namespace, pipe: Pipeline) -> Link:
    """The serial link of a live command: the pipeline's protocol, a handshake, the command watchdog at start
    and the rest pose as the safe state it resends after a reconnect.

    The safe state is encoded by a fresh protocol object: a controller that was unplugged lost its state,
    and a stateful encoder (the Maestro's speed cache) would otherwise leave out what it thinks was sent.
    """

    def safe_state() -> bytes:
        fresh = make_protocol(pipe.robot.protocol, pipe.robot.model)
        return fresh.encode(pipe.safety.rest_commands(), pipe.robot.checksum)

    return open_link(
        port,
        args.baud,
        pipe.protocol,
        [int(i) for i in pipe.map.ids],
        checksum=pipe.robot.checksum,
        handshake_s=getattr(args, "handshake", 1.0),
        watchdog_ms=getattr(args, "watchdog_ms", 400) or None,
        safe_state=safe_state,
    )


def positive_baud(text: str) -> int:
    """``--baud``: a positive whole number of bits per second."""
    try:
        baud = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"baud must be a whole number, got {text!r}") from None
    if baud <= 0:
        raise argparse.ArgumentTypeError(f"baud must be above 0, got {baud}")
    return baud


__all__: Sequence[str] = [
    "DEFAULT_FILTER", "DEFAULT_JOINT_FILTER", "DEFAULT_RETARGET", "DEFAULT_ROBOT", "EVAL_DEFAULT_FILTER",
    "LATENCY_PROFILES", "LOW_LATENCY_FILTER_PARAMS", "RETARGETERS", "ParamValue", "PipelineSpec",
    "add_filter_options", "add_link_options", "add_pipeline_options", "add_retarget_option", "build_pipeline",
    "check_filter_params", "open_live_link", "parse_params", "parse_value", "positive_baud", "resolve_retarget",
    "resolve_smoothing", "robot_path", "spec_from_args", "without_ramp",
]  # fmt: skip

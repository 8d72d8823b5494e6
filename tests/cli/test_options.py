"""The one ``--param`` parser and the typed pipeline spec, as a user meets them on the command line."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from telearm.cli import DEMO_RECORDING, main
from telearm.cli.options import PipelineSpec, build_pipeline, check_filter_params, parse_params, spec_from_args
from telearm.errors import ParameterError, TelearmError


def test_values_are_json_scalars_or_text() -> None:
    got = parse_params(["q=14000", "r=8.5", "steady_state=false", "gate=null", "model=cv", "lead=-0.1"])
    assert got == {"q": 14000, "r": 8.5, "steady_state": False, "gate": None, "model": "cv", "lead": -0.1}
    assert type(got["q"]) is int and got["steady_state"] is False


@pytest.mark.parametrize(
    ("pairs", "message"),
    [(["q"], "expects KEY=VALUE"), (["=3"], "expects KEY=VALUE"), (["q=1", "q=2"], "q is given twice")],
)
def test_malformed_pairs_are_refused(pairs: list[str], message: str) -> None:
    with pytest.raises(ParameterError, match=message):
        parse_params(pairs)


def test_values_are_checked_against_the_filters_signature() -> None:
    check_filter_params("telearm", {"gate": None, "q": 3, "steady_state": False, "model": "cv"})
    with pytest.raises(ParameterError, match='steady_state="maybe" must be bool'):
        check_filter_params("telearm", {"steady_state": "maybe"})
    with pytest.raises(ParameterError, match="q=true must be float"):
        check_filter_params("telearm", {"q": True})
    with pytest.raises(ParameterError, match="has no parameter 'qq'; it takes: q, r"):
        check_filter_params("telearm", {"qq": 1.0})


def test_steady_state_false_reaches_the_filter() -> None:
    ns = argparse.Namespace(
        robot="robots/telebot.toml", filter="telearm", param=["steady_state=false", "gate=null"]
    )
    spec = spec_from_args(ns)
    assert spec.params == {"steady_state": False, "gate": None}
    pipe = build_pipeline(spec)  # the kinematic retargeter: the filter smooths the segment directions
    smooth = pipe.vectorizer.direction_filter  # type: ignore[attr-defined]
    assert smooth.steady_state is False and smooth.gate is None and smooth.fold_angles is False
    assert pipe.filter.name == "none"
    pipe = build_pipeline(dataclasses.replace(spec, retarget="paper"))  # the paper's VA: after it, folded
    assert pipe.filter.steady_state is False and pipe.filter.gate is None  # type: ignore[attr-defined]
    assert pipe.filter.fold_angles is True  # type: ignore[attr-defined]


def test_the_spec_defaults_to_the_default_filter_and_no_joint_stage() -> None:
    spec = spec_from_args(argparse.Namespace())
    assert spec == PipelineSpec(filter="telearm", joint_filter="none", retarget=None)
    only_joints = spec_from_args(argparse.Namespace(joint_filter="holt"))
    assert (only_joints.filter, only_joints.joint_filter) == ("none", "holt")


@pytest.mark.parametrize(
    ("param", "message"),
    [("steady_state=maybe", "must be bool"), ("gate=[1]", "expected a number"), ("nope=1", "no parameter 'nope'")],
)
def test_a_bad_param_is_one_line_and_exit_2(
    param: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "x.csv"
    rc = main(["angles", "--input", str(DEMO_RECORDING), "--out", str(out), "--param", param])
    err = capsys.readouterr().err
    assert rc == 2 and message in err and "Traceback" not in err
    assert err.count("\n") == 1 and not out.exists()


def test_eval_uses_the_same_parser(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(
        ["eval", "scenario", "fig6", "--seed", "100", "--filter", "telearm", "--param", "steady_state=maybe"]
    )
    assert rc == 2 and "must be bool" in capsys.readouterr().err


def test_a_bug_is_not_swallowed(monkeypatch: pytest.MonkeyPatch) -> None:
    """Only TelearmError becomes a one-line message; anything else keeps its traceback."""
    import telearm.cli.batch as batch

    def broken(*_a: object) -> None:
        raise ValueError("a bug")

    monkeypatch.setattr(batch, "read_recording_chunks", broken)
    with pytest.raises(ValueError, match="a bug"):
        main(["angles", "--input", str(DEMO_RECORDING), "--out", "x.csv"])
    assert issubclass(ParameterError, TelearmError) and issubclass(ParameterError, ValueError)


def test_the_retargeter_defaults_by_robot_and_filter(tmp_path: Path) -> None:
    assert build_pipeline(PipelineSpec()).vectorizer.stateful  # Telebot has arm chains: kinematic
    assert build_pipeline(PipelineSpec(filter="paper-lkf")).vectorizer.channels[0] == "right.alpha"  # the paper's
    servos_only = tmp_path / "bot.toml"
    servos_only.write_text('[[servo]]\nid = 1\nangle = "right.alpha"\n')
    assert build_pipeline(PipelineSpec(robot=str(servos_only))).vectorizer.channels[0] == "right.alpha"
    with pytest.raises(ParameterError, match="paper's angles only"):
        build_pipeline(PipelineSpec(filter="paper-lkf", retarget="kinematic"))


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([], {}),
        (["--pose-model", "lite"], {"model": "lite"}),
        (["--model", "pose.task", "--pose-smoothing", "off"], {"model": "pose.task", "smooth": False}),
        (["--pose-smoothing", "on"], {}),
        (["--latency", "low"], {"smooth": False}),
        (["--latency", "low", "--pose-smoothing", "on"], {}),  # the user's own choice wins
        (["--latency", "default"], {}),
    ],
)
def test_pose_options_reach_the_source_only_when_set(argv: list[str], expected: dict[str, object]) -> None:
    from telearm.cli.options import add_pose_options, pose_source_options

    p = argparse.ArgumentParser()
    add_pose_options(p)
    assert pose_source_options(p.parse_args(argv)) == expected


@pytest.mark.parametrize("command", ["run", "record", "operator"])
def test_every_live_command_takes_the_pose_options(command: str) -> None:
    from telearm.cli import make_parser

    sub = next(a for a in make_parser()._actions if isinstance(a, argparse._SubParsersAction))
    options = {s for a in sub.choices[command]._actions for s in a.option_strings}
    assert {"--pose-model", "--pose-smoothing", "--latency"} <= options


def _spec(argv: list[str]) -> PipelineSpec:
    from telearm.cli.options import add_pipeline_options, add_pose_options

    p = argparse.ArgumentParser()
    add_pose_options(p)
    add_pipeline_options(p)
    return spec_from_args(p.parse_args(argv))


def test_latency_low_lightens_the_default_filter_and_turns_the_ramp_off() -> None:
    from telearm.cli.options import LOW_LATENCY_FILTER_PARAMS

    assert _spec([]) == PipelineSpec()
    low = _spec(["--latency", "low"])
    assert (low.filter, low.params, low.ramp) == ("telearm", LOW_LATENCY_FILTER_PARAMS, False)
    assert LOW_LATENCY_FILTER_PARAMS["q"] > _default_q()  # less smoothing than the default: less lag
    # the user's own filter settings win over the profile's; the ramp stays off
    assert _spec(["--latency", "low", "--param", "q=9000"]).params == {"q": 9000}
    named = _spec(["--latency", "low", "--filter", "one-euro"])
    assert (named.filter, named.params, named.ramp) == ("one-euro", {}, False)


def _default_q() -> float:
    import inspect

    from telearm.filters import filter_class

    return float(inspect.signature(filter_class("telearm").__init__).parameters["q"].default)


@pytest.mark.parametrize("retarget", ["paper", "kinematic"])
def test_without_the_ramp_every_line_moves_at_once_within_the_same_limits(retarget: str) -> None:
    from telearm.formats import read_skeletons
    from telearm.protocols.telearm_ascii import LineParser

    frames = list(read_skeletons(DEMO_RECORDING))[:60]
    ramp = build_pipeline(PipelineSpec(retarget=retarget))
    flat = build_pipeline(dataclasses.replace(PipelineSpec(retarget=retarget), ramp=False))
    assert [s.speed for s in ramp.robot.servos] != [0.0] * 8 and [s.speed for s in flat.robot.servos] == [0.0] * 8
    assert [s.limits for s in flat.robot.servos] == [s.limits for s in ramp.robot.servos]
    assert flat.robot.rest_speed == ramp.robot.rest_speed > 0  # resting still eases
    parser = LineParser(frozenset(int(i) for i in flat.map.ids))
    moves = 0
    for sk in frames:
        a, b = ramp.process(sk), flat.process(sk)
        np.testing.assert_array_equal(a.servo, b.servo)  # the same targets, only the ramp differs
        for line in parser.feed(b.data):
            assert all(m.speed == 0 for m in line.moves)
            moves += len(line.moves)
    assert moves > 0

"""The evaluated smoothing: the joint stage as the live pipeline runs it, then the angle filter."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from telearm.cli import main
from telearm.evaluation.noise import preset
from telearm.evaluation.runner import evaluate, run_scenario
from telearm.evaluation.scenarios import make_scenario
from telearm.evaluation.smoothing import smoothed
from telearm.filters import make_filter
from telearm.filters import smoothing_label as label
from telearm.filters.holt import HoltJointSmoother
from telearm.pipeline import Pipeline
from telearm.servo import load_robot
from telearm.vectorize import make_vectorizer

ROBOT = Path(__file__).resolve().parents[2] / "robots" / "telebot.toml"


def test_joint_stage_matches_the_live_pipeline():
    """The evaluation's joint stage + filter give the angles the live pipeline would send."""
    skel = preset("kinect-v1").apply(make_scenario("fig6", seed=100).skeleton, np.random.default_rng([100, 7]))
    va = make_vectorizer("paper")
    raw = va.sequence(skel)
    only_joints = smoothed(skel, raw, va, "none", {}, "holt:moderate")
    assert np.nanmax(np.abs(only_joints.values - raw.values)) > 1.0  # the joints were smoothed
    ours = smoothed(skel, raw, va, "telearm", {}, "holt:moderate")
    joints = HoltJointSmoother("moderate", joints=va.inputs)
    pipe = Pipeline(va, make_filter("telearm"), load_robot(ROBOT), joint_smoother=joints)
    live = pipe.run_batch(skel).filtered
    np.testing.assert_allclose(ours.values, live.values, atol=1e-9, equal_nan=True)
    run = run_scenario("fig6", "none", seed=100, joint_filter="holt")
    assert not np.allclose(run.filtered.values, run.raw.values, equal_nan=True)  # the scenario runner uses it


def test_without_a_joint_stage_the_filter_sees_the_raw_angles():
    """No joint stage: the angle filter runs on the raw VA angles themselves, as before the joint stage existed."""
    run = run_scenario("fig6", "paper-lkf", seed=100, noise="kinect-v1")
    direct = make_filter("paper-lkf").run(run.raw)
    np.testing.assert_array_equal(run.filtered.values, direct.values)
    assert evaluate("paper-lkf", scenario="fig6", seeds=[100]).joint_filter == "none"


def test_labels():
    assert label("paper-lkf") == "paper-lkf"
    assert label("none", "holt") == "holt on the joints"
    assert label("telearm", "holt:heavy") == "holt:heavy on the joints + telearm"


def test_eval_cli_joint_filter_alone_runs_no_angle_filter(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["eval", "scenario", "fig6", "--seed", "100", "--joint-filter", "holt", "--json", str(out)]) == 0
    assert "holt on the joints" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["filter"] == "none" and data["joint_filter"] == "holt"
    expected = evaluate("none", scenario="fig6", seeds=[100], joint_filter="holt")
    assert data["filtered"]["overall"]["rmse_deg"] == pytest.approx(expected.filtered.overall["rmse_deg"])
    with pytest.raises(ValueError, match="unknown joint smoother"):
        main(["eval", "scenario", "fig6", "--seed", "100", "--joint-filter", "bogus"])

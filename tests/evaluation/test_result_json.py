"""``telearm eval ... --json`` writes what it wrote before the results became dataclasses: each file
compared with one recorded by the dict-returning code (tests/evaluation/data/result_json), keys in order.
A change meant to move a file re-records them: ``TELEARM_RECORD_RESULT_JSON=1 .venv/bin/pytest
tests/evaluation/test_result_json.py``, and the diff shows what moved."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from result_json import mismatches, ordered
from telearm.cli import main

ROOT = Path(__file__).resolve().parents[2]
RECORDED = Path(__file__).parent / "data" / "result_json"
KINECT = "data/keraal/G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
VICON = "data/keraal/G3-Vicon-CTK-P1T1-Unknown-C-0.txt"

COMMANDS = {
    "scenario": ["eval", "scenario", "fig6", "--seed", "100"],
    "pair": ["eval", "pair", "--kinect", KINECT, "--mocap", VICON],
    "file": ["eval", "file", "--input", KINECT],
    "pose": ["eval", "pose", "--kinect", KINECT, "--mocap", VICON],
}


def _without_series(text: str) -> str:
    """The pair's angle series are 3 x 197 x 8 numbers: recorded are their channels, checked here their
    shape, and compared elsewhere (test_groundtruth) by what they mean."""
    data = json.loads(text)
    series = data["series"]
    frames, channels = data["frames"], series["channels"]
    for k in ("truth", "raw", "filtered"):
        assert len(series[k]) == frames and all(len(row) == len(channels) for row in series[k]), k
        series[k] = "dropped"
    return json.dumps(data, indent=2)


@pytest.mark.parametrize("name", COMMANDS)
def test_eval_json_is_what_the_dict_results_wrote(name: str, tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(ROOT)  # the files name their inputs as given on the command line
    out = tmp_path / "out.json"
    assert main([*COMMANDS[name], "--json", str(out)]) == 0
    capsys.readouterr()
    text = out.read_text()
    if name == "pair":
        text = _without_series(text)
    if os.environ.get("TELEARM_RECORD_RESULT_JSON"):
        (RECORDED / f"{name}.json").write_text(text)
    diff = mismatches(ordered(text), ordered((RECORDED / f"{name}.json").read_text()))
    assert not diff, f"{len(diff)} differences, first: {diff[:5]}"


def test_mismatches_see_a_moved_number_a_reordered_key_and_a_changed_text() -> None:
    want = ordered('{"a": [1.0, NaN], "b": {"c": "x", "d": 2}}')
    assert mismatches(ordered('{"a": [1.0, NaN], "b": {"c": "x", "d": 2}}'), want) == []
    assert mismatches(ordered('{"a": [1.000000001, NaN], "b": {"c": "x", "d": 2}}'), want) == [
        "/a[0]: 1.000000001 != 1.0"
    ]
    assert mismatches(ordered('{"a": [1.0, NaN], "b": {"d": 2, "c": "x"}}'), want) == [
        "/b: key 'd' where 'c' was recorded (entry 0)"
    ]
    assert mismatches(ordered('{"a": [1.0, NaN], "b": {"c": "y", "d": 2}}'), want) == ["/b/c: 'y' != 'x'"]
    assert mismatches(ordered('{"a": [1.0, NaN], "b": {"c": "x", "d": 2.0}}'), want) == ["/b/d: 2.0 != 2"]

"""The evaluation subcommands, through the telearm command."""

from __future__ import annotations

import json

import pytest

from telearm.cli import main
from telearm.cli.options import parse_params


def test_parse_params():
    assert parse_params(["ExpM=2", "Err=0.5", "output=blend"]) == {"ExpM": 2, "Err": 0.5, "output": "blend"}


def test_eval_scenario_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "eval",
                "scenario",
                "fig6",
                "--filter",
                "paper-lkf",
                "--param",
                "window=5",
                "--noise",
                "paper",
                "--seed",
                "100",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "paper_l1" in text and "raw" in text and "paper-lkf" in text
    data = json.loads(out.read_text())
    assert data["params"] == {"window": 5} and data["seeds"] == [100]
    assert 0.6 < data["raw"]["overall"]["paper_l1"] < 0.9


def test_eval_pair_and_file(project_data, tmp_path, capsys):
    folder = project_data / "keraal"
    kin, vic = sorted(folder.glob("G3-Kinect-*.txt")), sorted(folder.glob("G3-Vicon-*.txt"))
    if not kin:
        pytest.skip("KERAAL sample not in data/keraal")
    out = tmp_path / "pair.json"
    assert main(["eval", "pair", "--kinect", str(kin[0]), "--mocap", str(vic[0]), "--json", str(out)]) == 0
    assert "alignment" in capsys.readouterr().out
    assert len(json.loads(out.read_text())["series"]["truth"]) == len(json.loads(out.read_text())["series"]["raw"])
    assert main(["eval", "file", "--input", str(kin[0]), "--filter", "none"]) == 0
    assert "jitter_raw_deg" in capsys.readouterr().out

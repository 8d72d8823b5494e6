"""bench/calibration_walkthrough.py types the README's calibration steps into the real commands on a
pseudo-terminal (the live operator capture over UDP included) and ends with a file that drives the robot as
built; and the built robot it compares with is not the robot file it started from."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

_PATH = Path(__file__).resolve().parents[2] / "bench" / "calibration_walkthrough.py"
_spec = importlib.util.spec_from_file_location("bench_calibration_walkthrough", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_calibration_walkthrough"] = bench
_spec.loader.exec_module(bench)


def test_the_walkthrough_ends_with_the_robot_as_built(tmp_path: Path) -> None:
    out = tmp_path / "walk.json"
    assert bench.main(["--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert [r["exit"] for r in doc["rows"]] == [0, 0, 0, 0]
    assert doc["drive_error_deg"] <= 0.5
    asked = doc["rows"][2]["servos_asked"]
    assert sorted(asked) == list(range(1, 9))  # every servo's sign was checked, the reversed one among them


def test_the_fresh_file_is_far_from_the_robot_as_built(tmp_path: Path) -> None:
    """Without the walk-through the drive is off by more than the check's tolerance (it can fail)."""
    built = bench.built_robot_file(tmp_path / "built.toml")
    assert bench.drive_error(bench.TELEBOT, built) > 10.0
    assert bench.jog_keys(90.0, 94.0, 2.0) == ("++", 2.0)
    assert bench.jog_keys(94.0, 6.0, 2.0) == ("3--------2----", 2.0)
    assert np.isclose(bench.capture_sequence().duration, 299 / 30)


def test_the_results_section_is_replaced_in_place(tmp_path: Path) -> None:
    doc = tmp_path / "results.md"
    doc.write_text("# Results\n\nbefore\n")
    rows = [bench.Row("copy the robot file"), bench.Row("a", 3, 2, 1.0, 2.0), bench.Row("b"), bench.Row("c")]
    bench.write_results(doc, bench.markdown(rows, bench.Row("total", 3, 2, 1.0, 2.0), 0.0))
    bench.write_results(doc, bench.markdown(rows, bench.Row("total (again)", 3, 2, 1.0, 2.0), 0.0))
    text = doc.read_text()
    assert text.startswith("# Results\n\nbefore\n") and text.count("calibration_walkthrough.py: begin") == 1
    assert "total (again)" in text and "| total |" not in text

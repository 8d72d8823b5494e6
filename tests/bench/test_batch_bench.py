"""bench/batch.py: the recording it writes reads back as the demo repeated, and a run reports its figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from batch import run_angles, write_recording
from telearm.cli import DEMO_RECORDING
from telearm.formats import read_csv, read_skeletons


def test_written_recording_is_the_demo_repeated_with_time_going_on(tmp_path: Path) -> None:
    demo = read_skeletons(DEMO_RECORDING)
    path = tmp_path / "rec.csv"
    write_recording(path, 2 * len(demo) + 3)
    seq = read_csv(path)
    assert len(seq) == 2 * len(demo) + 3 and np.all(np.diff(seq.timestamps) > 0)
    np.testing.assert_allclose(seq.positions[len(demo) : 2 * len(demo)], seq.positions[: len(demo)])
    np.testing.assert_allclose(seq.positions[: len(demo)], demo.positions, atol=5e-6)


def test_run_reports_frames_time_and_memory(tmp_path: Path) -> None:
    path = tmp_path / "rec.csv"
    write_recording(path, 50)
    r = run_angles(path, tmp_path / "out.csv", ["--retarget", "paper"])
    assert r["frames"] == 50 and r["peak_rss_mb"] > 0 and r["wall_s"] >= r["command_s"] > 0
    assert (tmp_path / "out.csv").read_text().count("\n") == 51

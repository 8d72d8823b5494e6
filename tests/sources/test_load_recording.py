"""A directory, a binary or an unreadable file given as a recording (or a robot file): a clear error naming
the path, from the library and from the `telearm` command, never a traceback (issue 13)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from telearm.formats import FormatError
from telearm.sources import load_recording

ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
UNREADABLE = Path("/proc/self/mem")  # exists, and reading it fails even for root


def _bad_inputs(tmp_path: Path) -> list[tuple[Path, str | None, str]]:
    """(path, format, what the message must say)"""
    cases: list[tuple[Path, str | None, str]] = []
    for name in ("G3-Kinect-take.txt", "take.csv", "session.mcap"):  # named like a recording, but folders
        d = tmp_path / name
        d.mkdir()
        cases.append((d, None, "found a directory"))
    binary = tmp_path / "G3-Kinect-binary.txt"
    binary.write_bytes(b"\xff\xfe\x00\x81 not text")
    cases.append((binary, None, "UTF-8"))
    if UNREADABLE.exists():
        cases.append((UNREADABLE, "csv", "expected a readable file"))
    return cases


def test_load_recording_names_the_path(tmp_path: Path) -> None:
    for path, fmt, needle in _bad_inputs(tmp_path):
        with pytest.raises(FormatError) as e:
            load_recording(path, fmt)
        assert str(path) in str(e.value) and needle in str(e.value), str(e.value)
    with pytest.raises(FileNotFoundError, match="no such recording"):
        load_recording(tmp_path / "missing-Kinect-x.txt")


def _telearm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", "import sys; from telearm.cli import main; sys.exit(main())", *args],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip


def test_the_command_reports_bad_inputs_without_a_traceback(tmp_path: Path) -> None:
    out = str(tmp_path / "out.csv")
    for path, fmt, needle in _bad_inputs(tmp_path):
        fmt_args = ["--format", fmt] if fmt else []
        proc = _telearm("angles", "--input", str(path), *fmt_args, "--out", out)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        assert str(path) in proc.stderr and needle in proc.stderr, proc.stderr
    robot_dir = tmp_path / "robots.toml"
    robot_dir.mkdir()
    for robot, needle in ((robot_dir, "is a directory"), (UNREADABLE, "cannot read the robot file")):
        proc = _telearm("angles", "--input", str(RECORDING), "--robot", str(robot), "--out", out)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        assert str(robot) in proc.stderr and needle in proc.stderr, proc.stderr

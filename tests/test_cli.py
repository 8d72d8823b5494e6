"""The telearm command end to end: the demo (fast), batch angles, a live run to a pty, and its errors."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import pytest

from telearm.cli import DEMO_RECORDING, main
from telearm.links.emulator import emulated_controller
from telearm.servo import load_robot

ROBOT = load_robot(Path(__file__).parents[1] / "robots" / "telebot.toml")


def test_demo_runs_end_to_end_and_its_summary_is_sane(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "summary.json"
    plot = tmp_path / "angles.png"
    rc = main(
        ["demo", "--speed", "0", "--quiet", "--controller", "emulator", "--json", str(out), "--plot", str(plot)]
    )
    assert rc == 0
    s = json.loads(out.read_text())
    assert s["frames"] == 197 and s["tracked_frames"] == 197
    assert s["bad_frames"] == 0
    # Every line was accepted, none refused: one OK per frame the link sent (at --speed 0 the pipeline outruns
    # the link, so it drops all but the newest), plus the watchdog on, the rest pose and the watchdog off.
    link = s["link"]
    assert link["frames_sent"] + link["frames_dropped"] == s["frames"] and link["frames_sent"] > 0
    assert s["replies"].get("OK") == link["frames_sent"] + 3
    assert not any(k.startswith("ERR") for k in s["replies"])
    assert link["watchdog"] == "400 ms" and link["handshake"].startswith("ok (8 channels")
    assert s["rest_sent"] and s["stopped_by"] == ""
    for (lo, hi), smin, smax in zip(s["limits"], s["servo_min"], s["servo_max"], strict=True):
        assert lo <= smin and smax <= hi  # nothing out of range was sent
        assert smax - smin > 20.0  # every servo moved
    # The controller ended at the rest pose.
    rest = {str(sv.id): sv.rest for sv in ROBOT.servos}
    assert {k: round(v[0], 1) for k, v in s["final_positions"].items()} == rest
    assert plot.stat().st_size > 10_000
    assert "summary" in capsys.readouterr().out


def test_angles_writes_one_row_per_frame(tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    paper = ["--retarget", "paper"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(out), "--filter", "none", *paper]) == 0
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 197
    assert float(rows[0]["raw.right.alpha"]) == pytest.approx(float(rows[0]["filtered.right.alpha"]))
    assert rows[10]["bytes"].startswith("<1,") and rows[10]["state"].split() == ["tracking"] * 8


def _sent_and_dropped(out: str) -> tuple[int, int]:
    m = re.search(r"(\d+) frames sent, (\d+) dropped", out)
    assert m, out
    return int(m.group(1)), int(m.group(2))


def test_run_replays_to_a_serial_port(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    with emulated_controller() as (port, ctl):
        rc = main(["run", "--input", str(DEMO_RECORDING), "--port", port, "--speed", "0", "--quiet"])
        assert rc == 0
        out = capsys.readouterr().out
        sent, dropped = _sent_and_dropped(out)
        # every frame the link sent, plus the watchdog on, the rest pose and the watchdog off
        assert ctl.lines_ok == sent + 3 and sent + dropped == 197 and not ctl.lines_err
    assert "summary" in out and "rest pose sent" in out


def test_filter_parameters_from_the_command_line(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    lkf = ["--filter", "paper-lkf", "--retarget", "paper"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(a), *lkf]) == 0
    extra = ["--param", "ExpM=5", "--param", "window=3"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(b), *lkf, *extra]) == 0
    assert a.read_text() != b.read_text()


def test_joint_filter_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(a)]) == 0
    extra = ["--joint-filter", "holt:moderate", "--joint-param", "smoothing=0.6"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(b), *extra]) == 0
    assert a.read_text() != b.read_text()
    rc = main(["angles", "--input", str(DEMO_RECORDING), "--out", str(b), "--joint-filter", "holt:silky"])
    assert rc == 2 and "unknown Holt preset 'silky'" in capsys.readouterr().err


def test_unknown_filter_parameter_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = str(tmp_path / "a.csv")
    rc = main(["angles", "--input", str(DEMO_RECORDING), "--out", out, "--filter", "telearm", "--param", "ExpM=5"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "'telearm' has no parameter 'ExpM'" in err and "gate" in err


def test_bad_robot_file_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    robot = tmp_path / "bad.toml"
    robot.write_text('[[servo]]\nid = 1\nangle = "right.alpha"\nlimits = [0, 200]\n')
    rc = main(["angles", "--input", str(DEMO_RECORDING), "--out", str(tmp_path / "x.csv"), "--robot", str(robot)])
    assert rc == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "servo #1" in err and "limits" in err


def test_malformed_recording_is_a_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    bad = tmp_path / "a01_s01_e01_skeleton3D.txt"
    bad.write_text("0.1 0.2 2.0 1\n" * 19 + "0.1 0.2\n")
    rc = main(["angles", "--input", str(bad), "--out", str(tmp_path / "x.csv")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "a01_s01_e01_skeleton3D.txt" in err and "line 20" in err


def test_unknown_filter_is_refused() -> None:
    with pytest.raises(SystemExit):
        main(["angles", "--input", str(DEMO_RECORDING), "--out", "x.csv", "--filter", "nope"])


def test_live_run_refuses_an_offline_smoother(capsys: pytest.CaptureFixture) -> None:
    with emulated_controller() as (port, _ctl):
        rc = main(["run", "--input", str(DEMO_RECORDING), "--port", port, "--speed", "0", "--filter", "rts"])
    assert rc == 2 and "offline" in capsys.readouterr().err


def test_run_from_a_live_source_spec(capsys: pytest.CaptureFixture) -> None:
    with emulated_controller() as (port, ctl):
        rc = main(["run", "--source", f"file:{DEMO_RECORDING}", "--port", port, "--speed", "0", "--quiet"])
        out = capsys.readouterr().out
        sent, dropped = _sent_and_dropped(out)
        assert rc == 0 and ctl.lines_ok == sent + 3 and sent + dropped == 197
    assert "summary" in out


def test_every_subcommand_is_registered() -> None:
    from telearm.cli import make_parser

    sub = next(a for a in make_parser()._actions if a.dest == "command")
    assert {"demo", "angles", "run", "eval", "report", "record", "replay", "convert"} <= set(sub.choices)

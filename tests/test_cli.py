"""The telearm command end to end: the demo (fast), batch angles, a live run to a pty, and its errors."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.cli import DEMO_RECORDING, main
from telearm.filters import make_filter, make_joint_smoother
from telearm.formats import read_skeletons
from telearm.links.emulator import emulated_controller
from telearm.servo import load_robot
from telearm.vectorize import PaperVectorizer

ROBOT = load_robot(Path(__file__).parents[1] / "robots" / "telebot.toml")


def test_demo_runs_end_to_end_and_its_summary_is_sane(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "summary.json"
    plot = tmp_path / "angles.png"
    rc = main(
        ["demo", "--speed", "20", "--quiet", "--controller", "emulator", "--json", str(out), "--plot", str(plot)]
    )  # 20x: 0.33 s. At --speed 0 the pipeline can finish every frame before the link's first write, and the
    # rest pose then replaces the last one (by design), so no frame need be sent.
    assert rc == 0
    printed = capsys.readouterr().out
    header = printed.splitlines()[0]
    assert "retarget kinematic, smoothing telearm" in header  # the defaults on Telebot, named
    s = json.loads(out.read_text())
    assert s["frames"] == 197 and s["tracked_frames"] == 197
    assert s["bad_frames"] == 0
    # Every line was accepted, none refused: one OK per frame the link sent (the pipeline may outrun the link,
    # which then drops all but the newest), plus the watchdog on, the rest pose and the watchdog off.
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
    assert "summary" in printed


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


def _columns(path: Path, prefix: str) -> np.ndarray:
    """The CSV's ``prefix.*`` columns as floats (empty cells NaN)."""
    rows = list(csv.DictReader(path.open()))
    names = [k for k in rows[0] if k.startswith(prefix)]
    return np.array([[float(r[k]) if r[k] else np.nan for k in names] for r in rows])


def _demo_angles():  # type: ignore[no-untyped-def]
    return PaperVectorizer().sequence(read_skeletons(DEMO_RECORDING))


def test_filter_parameters_from_the_command_line(tmp_path: Path) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    lkf = ["--filter", "paper-lkf", "--retarget", "paper"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(a), *lkf]) == 0
    extra = ["--param", "ExpM=5", "--param", "window=3"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(b), *extra, *lkf]) == 0
    # The filtered columns are the paper LKF with exactly those parameters (written to 3 decimals) ...
    angles = _demo_angles()
    for out, params in ((a, {}), (b, {"ExpM": 5, "window": 3})):
        expected = make_filter("paper-lkf", **params).run(angles).values
        np.testing.assert_allclose(_columns(out, "filtered."), expected, rtol=0, atol=5.1e-4)
    # ... which is not the default filter: the parameters changed the output.
    assert np.nanmax(np.abs(_columns(a, "filtered.") - _columns(b, "filtered."))) > 1.0


def test_joint_filter_from_the_command_line(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    paper = ["--retarget", "paper"]  # the paper's VA: its raw angles are the skeleton's, frame by frame
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(a), *paper]) == 0
    extra = ["--joint-filter", "holt:moderate", "--joint-param", "smoothing=0.6"]
    assert main(["angles", "--input", str(DEMO_RECORDING), "--out", str(b), *paper, *extra]) == 0
    # The raw angles are the unsmoothed skeleton's either way; with only a joint filter given, the filtered
    # angles are the VA of the Holt-smoothed skeleton (preset moderate, smoothing 0.6) and no angle filter.
    np.testing.assert_array_equal(_columns(b, "raw."), _columns(a, "raw."))
    np.testing.assert_allclose(_columns(b, "raw."), _demo_angles().values, rtol=0, atol=5.1e-4)
    smoother = make_joint_smoother("holt:moderate", smoothing=0.6)
    assert smoother is not None
    expected = PaperVectorizer().sequence(smoother.run(read_skeletons(DEMO_RECORDING))).values
    np.testing.assert_allclose(_columns(b, "filtered."), expected, rtol=0, atol=5.1e-4)
    assert np.nanmax(np.abs(_columns(b, "filtered.") - _columns(b, "raw."))) > 1.0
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


def test_session_and_evaluation_subcommands_do_their_job_through_main(
    tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    """The one entry point reaches every subcommand: each does what it says on the bundled recording."""
    from telearm.sources.mcap_io import read_session

    seq = read_skeletons(DEMO_RECORDING)
    out_csv, rec, rep = tmp_path / "a.csv", tmp_path / "rec.mcap", tmp_path / "rep.mcap"
    assert main(["convert", "--input", str(DEMO_RECORDING), "--out", str(out_csv)]) == 0
    back = read_skeletons(out_csv)
    np.testing.assert_array_equal(back.positions, seq.positions)
    np.testing.assert_array_equal(back.timestamps, seq.timestamps)
    record = ["record", "--source", f"file:{DEMO_RECORDING}", "--speed", "0", "--out", str(rec), "--quiet"]
    assert main(record) == 0
    assert main(["replay", str(rec), "--speed", "0", "--out", str(rep), "--quiet"]) == 0
    recorded, replayed = read_session(rec), read_session(rep)
    np.testing.assert_array_equal(recorded.skeletons.positions, seq.positions)
    assert [c.line for c in replayed.commands] == [c.line for c in recorded.commands]
    assert len(recorded.commands) == len(seq) + 1  # every frame, then the rest pose
    capsys.readouterr()
    assert main(["eval", "file", "--input", str(DEMO_RECORDING), "--filter", "none"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert "197 frames" in table[0]
    header = table[1].split()
    rows = {line.split()[0]: line.split()[1:] for line in table[2:] if line.strip()}
    assert set(rows) == set(PAPER_CHANNELS)
    # With no filter the output is the raw angles: its jitter is the raw jitter, channel by channel.
    j, jr = header.index("jitter_deg"), header.index("jitter_raw_deg")
    assert all(float(r[j]) == float(r[jr]) > 0 for r in rows.values())


@pytest.mark.parametrize("latency", ["default", "low"])
def test_latency_low_reaches_the_controller_without_a_ramp(
    latency: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    from telearm.links.emulator import EmulatedController

    speeds: list[set[int]] = []  # per move line the controller took (the link drops many), its speeds
    apply = EmulatedController._apply

    def noting(self: EmulatedController, line):  # type: ignore[no-untyped-def]
        if line.moves and not line.error:
            speeds.append({m.speed for m in line.moves})
        return apply(self, line)

    monkeypatch.setattr(EmulatedController, "_apply", noting)
    robot = load_robot("robots/telebot.toml")
    with emulated_controller() as (port, ctl):
        # 20x (0.33 s), not --speed 0: as fast as possible the pipeline can finish before the link's first frame
        argv = ["run", "--input", str(DEMO_RECORDING), "--port", port, "--speed", "20", "--quiet"]
        assert main([*argv, "--latency", latency]) == 0
        assert not ctl.lines_err
    capsys.readouterr()
    *frames, rest = speeds
    assert len(frames) >= 3 and rest == {round(robot.rest_speed)}  # the rest pose keeps its easing speed
    moving = set().union(*frames)
    assert moving == ({0} if latency == "low" else {round(s.speed) for s in robot.servos})

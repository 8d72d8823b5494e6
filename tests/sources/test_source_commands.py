"""record / replay / convert end to end: identical frames and timing, all channels, Ctrl-C finalizes."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from telearm.cli import main
from telearm.formats import read_skeletons
from telearm.sources import load_recording, open_source
from telearm.sources.mcap_io import read_session

ROOT = Path(__file__).resolve().parents[2]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
SENDER = ROOT / "examples" / "udp_sender.py"


def _same_frames(a, b) -> None:  # type: ignore[no-untyped-def]
    np.testing.assert_array_equal(a.timestamps, b.timestamps)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.confidence, b.confidence)


def test_record_then_replay_gives_identical_frames_timing_and_bytes(tmp_path: Path) -> None:
    seq = read_skeletons(RECORDING)
    rec, rep = tmp_path / "rec.mcap", tmp_path / "rep.mcap"
    assert main(["record", "--source", f"file:{RECORDING}", "--speed", "0", "--out", str(rec), "--quiet"]) == 0
    assert main(["replay", str(rec), "--speed", "0", "--out", str(rep), "--quiet"]) == 0
    first, second = read_session(rec), read_session(rep)
    _same_frames(seq, first.skeletons)
    _same_frames(first.skeletons, second.skeletons)
    # The pipeline is deterministic: the replay drives the servos exactly as the live run did.
    assert first.raw is not None and second.raw is not None and first.filtered is not None
    np.testing.assert_array_equal(first.raw.values, second.raw.values)
    np.testing.assert_array_equal(first.raw.timestamps, seq.timestamps)
    assert [c.line for c in first.commands] == [c.line for c in second.commands]
    assert len(first.commands) == len(seq) + 1  # every frame, then the rest pose on shutdown
    assert set(first.commands[-1].states) == {"rest"}
    assert any(c.commands for c in first.commands[:-1])
    # The same numbers as the batch pipeline computes.
    from telearm.cli.options import PipelineSpec, build_pipeline

    batch = build_pipeline(PipelineSpec()).run_batch(seq)
    np.testing.assert_allclose(first.filtered.values, batch.filtered.values, rtol=1e-12, atol=1e-9)
    assert [c.line for c in first.commands[:-1]] == batch.data


def test_convert_to_mcap_and_csv(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    seq = read_skeletons(RECORDING)
    assert main(["convert", "--input", str(RECORDING), "--out", str(tmp_path / "a.mcap")]) == 0
    assert main(["convert", "--input", str(tmp_path / "a.mcap"), "--out", str(tmp_path / "a.csv")]) == 0
    _same_frames(seq, load_recording(tmp_path / "a.mcap"))
    _same_frames(seq, read_skeletons(tmp_path / "a.csv"))
    capsys.readouterr()
    assert main(["convert", "--input", str(RECORDING), "--out", str(tmp_path / "a.txt")]) == 2
    assert "--out must end in .mcap or .csv" in capsys.readouterr().err
    assert not (tmp_path / "a.txt").exists()


def test_open_source_specs(tmp_path: Path) -> None:
    frames = list(open_source(f"file:{RECORDING}", speed=0))
    assert len(frames) == len(read_skeletons(RECORDING))
    with open_source("udp://127.0.0.1:0") as src:  # type: ignore[attr-defined]
        assert src.address[0] == "127.0.0.1"
    with pytest.raises(ValueError, match="webcam:N"):
        open_source("webcam:front")
    with pytest.raises(ImportError, match="OpenNI2/NiTE2"):  # no bindings, or no runtime behind them
        open_source("openni:")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_record_from_udp_and_ctrl_c_finalizes_the_file(tmp_path: Path) -> None:
    seq = read_skeletons(RECORDING)
    port = _free_port()
    out = tmp_path / "udp.mcap"
    rec = subprocess.Popen(
        [sys.executable, "-m", "telearm.cli", "record", "--source", f"udp://127.0.0.1:{port}",
         "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT,
    )  # fmt: skip
    try:
        line = rec.stdout.readline() if rec.stdout else ""  # printed once the source is listening
        assert "udp://" in line, line
        sender = subprocess.run(
            [sys.executable, str(SENDER), str(RECORDING), "--to", f"127.0.0.1:{port}", "--speed", "8"],
            capture_output=True, text=True, timeout=60,
        )  # fmt: skip
        assert sender.returncode == 0, sender.stderr
        time.sleep(1.0)  # the last datagrams reach the recorder; silence then yields untracked frames
        rec.send_signal(signal.SIGINT)
        stdout, stderr = rec.communicate(timeout=30)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, stderr
    assert "stopped by Ctrl-C" in stdout
    s = read_session(out)
    got = s.skeletons
    # The UDP source stamps frames on the receiver's clock and, when the loop falls behind, hands over the
    # newest (issue 13): the recorded frames are the recording's, in order, bit-exact, possibly with gaps.
    tracked = [i for i in range(len(got)) if got[i].tracked]
    n = len(tracked)
    index = {np.nan_to_num(seq.positions[i], nan=-999.0).tobytes(): i for i in range(len(seq))}
    picked = [index[np.nan_to_num(got.positions[i], nan=-999.0).tobytes()] for i in tracked]
    assert tracked == list(range(n)) and picked == sorted(set(picked)) and picked[-1] == len(seq) - 1
    np.testing.assert_array_equal(got.confidence[:n], seq.confidence[picked])
    assert np.all(np.diff(got.timestamps) > 0)
    assert len(got) > n  # tracking loss was seen
    assert s.commands and set(s.commands[-1].states) == {"rest"}

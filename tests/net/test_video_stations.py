"""The robot's camera to the operator over WebRTC, signalled over the stations' Zenoh session: two real
processes on loopback, the emulated controller on a pty, the arm frames running alongside.

Order is judged from the picture: each frame carries its camera counter drawn as blocks (telearm.video.stamp),
read back after VP8, the network and the decoder.
"""

from __future__ import annotations

import io
import itertools
import re
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("aiortc", reason="the camera channel needs the [video] extra (aiortc)")

import av

from telearm.net.rig import StationRig, outside_limits, read_trace, recording_controller, wait_until
from telearm.servo import Robot

RECORDING = Path(__file__).resolve().parents[2] / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
SHARED_VIDEO = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "video" / "dumbells.mp4"


def _video_run(rig: StationRig, robot: Robot, camera: str, *operator: str) -> tuple[list[dict], str]:
    """Robot with ``camera`` and operator replaying the recording twice with the video on; (video trace,
    operator output). Checks the control stream as it ran beside the video."""
    trace = rig.folder / "video.trace"
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot_proc, robot_out = rig.start_robot(port, "--camera", camera)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, op_out = rig.start_operator(
            rig.robot_port, RECORDING, "--loop", "2", "--video-trace", str(trace), *operator
        )
        assert op.wait(timeout=90) == 0, op_out.read_text() + robot_out.read_text()
        robot_proc.terminate()
        assert robot_proc.wait(timeout=20) == 0, robot_out.read_text()
    assert outside_limits(robot, ctl.moves) == []
    sent = read_trace(rig.folder / "operator.trace")
    used = [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    assert len(sent) == 2 * 197 and len(used) >= 0.9 * len(sent)  # control kept going beside the video
    assert "video answered 1 offers" in robot_out.read_text(), robot_out.read_text()
    return read_trace(trace), op_out.read_text()


def _in_order(frames: list[dict]) -> None:
    counters = [f["counter"] for f in frames]
    assert None not in counters, f"{counters.count(None)} frames with an unreadable stamp"
    assert all(b > a for a, b in itertools.pairwise(counters)), counters
    assert [f["n"] for f in frames] == list(range(len(frames)))
    assert all(0 < f["latency_ms"] < 5000 for f in frames)


def test_the_camera_reaches_the_operator_in_order_beside_the_arm_frames(
    rig: StationRig, narrow_robot: Robot
) -> None:
    frames, out = _video_run(rig, narrow_robot, "pattern:320x240@30", "--video-http", "127.0.0.1:0")
    assert len(frames) >= 60, out  # ~13 s of recording at 30 frames/s; the first second goes to ICE and DTLS
    _in_order(frames)
    assert {(f["width"], f["height"]) for f in frames} == {(320, 240)}
    # most camera frames made it: counters skip little (a loaded machine may drop some at the encoder)
    assert len(frames) >= 0.8 * (frames[-1]["counter"] - frames[0]["counter"] + 1)
    assert re.search(r"operator: the robot's camera at http://127\.0\.0\.1:\d+/", out), out
    assert f"video {len(frames)} frames received, {len(frames)} with a readable stamp" in out


def test_a_browser_gets_the_camera_as_jpeg_frames_while_it_runs(rig: StationRig, narrow_robot: Robot) -> None:
    with recording_controller(timeout_action="detach") as (port, _ctl):
        robot_proc, robot_out = rig.start_robot(port, "--camera", "pattern:320x240@30")
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, op_out = rig.start_operator(rig.robot_port, RECORDING, "--loop", "3", "--video-http", "127.0.0.1:0")
        found: list[str] = []

        def url() -> bool:
            found[:] = re.findall(r"camera at (http://127\.0\.0\.1:\d+/)", op_out.read_text())
            return bool(found)

        assert wait_until(url, 30), op_out.read_text()
        page = urllib.request.urlopen(found[0], timeout=10).read().decode()
        assert '<video id="robot-camera"' in page
        jpeg = b""
        for _ in range(20):  # the first frame comes once ICE and DTLS are through
            with urllib.request.urlopen(found[0] + "frame.jpg", timeout=10) as r:
                if r.status == 200:
                    jpeg = r.read()
                    break
        with av.open(io.BytesIO(jpeg), format="image2pipe") as c:
            picture = next(c.decode(video=0))
        assert (picture.width, picture.height) == (320, 240)
        op.terminate()
        op.wait(timeout=20)
        robot_proc.terminate()
        assert robot_proc.wait(timeout=20) == 0, robot_out.read_text()


@pytest.mark.skipif(not SHARED_VIDEO.is_file(), reason="needs ../shared/data/video/dumbells.mp4 (not shipped)")
def test_a_video_file_as_the_robots_camera(rig: StationRig, narrow_robot: Robot) -> None:
    frames, out = _video_run(rig, narrow_robot, f"video:{SHARED_VIDEO.resolve()}")
    assert len(frames) >= 30, out
    _in_order(frames)
    assert {(f["width"], f["height"]) for f in frames} == {(270, 480)}  # 720x1280 fitted into 640x480

"""The robot station's view (`telearm robot --view`): the robot posed by the commands the station sends."""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from telearm.cli import make_parser
from telearm.pipeline import TRACKING

ROOT = Path(__file__).resolve().parents[2]
TELEBOT = ROOT / "robots" / "telebot.toml"
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
FRAMES = 150  # more records than the view's pipe holds (64 KiB / 936 bytes): a stalled view must drop some


def test_the_robot_station_takes_view_options():
    args = make_parser().parse_args(["robot", "--port", "/dev/null", "--view", "--view-port", "8124"])
    assert args.view and args.view_port == 8124
    assert not make_parser().parse_args(["robot", "--port", "/dev/null"]).view


class _Lines:
    """The station's link, keeping every line it is handed (the station's output, byte for byte)."""

    def __init__(self) -> None:
        self.lines: list[bytes] = []

    def write_frame(self, data: bytes) -> None:
        self.lines.append(data)

    def finish(self, final: bytes, timeout: float = 2.0) -> bool:
        self.lines.append(final)
        return True


def _drive(tmp_path: Path, on_sent: Any) -> list[bytes]:
    """One robot station on a real Zenoh session fed the same arm frames, one at a time (each waited for, so
    every run applies the same frames in the same order); the lines it sent."""
    from telearm.net.keys import make_keys
    from telearm.net.messages import ArmFrame, encode_arm, new_id
    from telearm.net.rig import free_udp_port, wait_until
    from telearm.net.robot_station import RobotStation
    from telearm.net.transport import NetConfig, arm_key, open_session
    from telearm.servo import load_robot

    keys = tmp_path / "keys"
    if not keys.exists():
        make_keys(keys)
    robot = load_robot(TELEBOT)
    session = open_session(NetConfig("robot", keys, (f"127.0.0.1:{free_udp_port()}",)))
    link = _Lines()
    try:
        station = RobotStation(robot, link, session, "viewtest", log=lambda _m: None, on_sent=on_sent)
        channels = robot.channels
        operator = new_id()
        phase = np.arange(len(channels))
        for k in range(FRAMES):
            values = 40.0 * np.sin(0.07 * k + phase) + 10.0
            frame = ArmFrame(operator, station.boot, k, time.time_ns(), k / 30.0, channels, values,
                             np.ones(len(channels)), time.monotonic_ns())  # fmt: skip
            session.put(arm_key("viewtest"), encode_arm(frame))
            assert wait_until(lambda k=k: station.frames_used == k + 1, 10.0), f"frame {k} never applied"
        station.shutdown()
    finally:
        session.close()
    return link.lines


def test_the_hook_is_told_every_line_the_station_sends(tmp_path):
    pytest.importorskip("zenoh", reason="the net extra (eclipse-zenoh) is not installed")
    told: list[tuple[float, np.ndarray, tuple[str, ...]]] = []
    lines = _drive(tmp_path, lambda t, targets, states: told.append((t, targets.copy(), states)))
    assert len(told) == FRAMES == len(lines) - 1  # one per frame; the rest line at shutdown is not a frame
    assert all(states == (TRACKING,) * len(states) for _, _, states in told)
    assert all(b < a for (a, _, _), (b, _, _) in zip(told[1:], told[:-1], strict=True))  # in order, no repeats
    from telearm.servo import load_robot

    robot = load_robot(TELEBOT)
    lo = np.array([s.limits[0] for s in robot.servos])
    hi = np.array([s.limits[1] for s in robot.servos])
    for _, targets, _ in told:  # what it is told is after the station's own limits
        assert np.all((targets >= lo) & (targets <= hi))


def test_a_stalled_or_dead_robot_view_costs_the_station_nothing(tmp_path):
    pytest.importorskip("zenoh", reason="the net extra (eclipse-zenoh) is not installed")
    pytest.importorskip("viser", reason="the view extra is not installed")
    from telearm.servo import load_robot
    from telearm.skeleton import CANONICAL
    from telearm.view.frame import ViewLayout
    from telearm.view.live import LiveView

    robot = load_robot(TELEBOT)
    layout = ViewLayout(CANONICAL.name, (), tuple(int(s.id) for s in robot.servos), str(TELEBOT))
    plain = _drive(tmp_path, None)
    with LiveView(layout) as stalled:
        os.kill(stalled.process.pid, signal.SIGSTOP)  # the view process stops reading altogether
        try:
            with_stalled = _drive(tmp_path, stalled.publish_sent)
        finally:
            os.kill(stalled.process.pid, signal.SIGCONT)
        stalled_counts = stalled.counts
    with LiveView(layout) as dead:
        dead.process.kill()
        dead.process.wait()
        with_dead = _drive(tmp_path, dead.publish_sent)
        dead_counts = dead.counts
    assert with_stalled == plain and with_dead == plain  # the same commands, byte for byte
    assert stalled_counts.dropped > 0 and stalled_counts.sent + stalled_counts.dropped == FRAMES
    assert dead_counts.sent == 0 and dead_counts.dropped == FRAMES and dead_counts.closed


def test_the_robot_page_shows_the_robot_as_the_station_commands_it(tmp_path):
    """Two real stations over Zenoh, the robot with --view: its page's robot is where forward kinematics of
    a command line the station sent puts it (its trace), away from the zero pose."""
    from test_browser import PATIENCE_S, _need_browser  # tests/view is on the path (no package)

    _need_browser()
    pytest.importorskip("zenoh", reason="the net extra (eclipse-zenoh) is not installed")
    from telearm.kinematics import load_robot_model
    from telearm.net.keys import make_keys
    from telearm.net.rig import StationRig, read_trace, recording_controller, wait_until
    from telearm.view.browser import find_markers, open_page, view_frame
    from telearm.view.robot_pose import marker_positions, marker_radii

    keys = tmp_path / "keys"
    make_keys(keys)
    model = load_robot_model(TELEBOT)
    wrist = "/robot/right/wrist"
    zero = marker_positions(model, np.full(8, np.nan))[wrist]
    with StationRig(tmp_path, keys, TELEBOT) as rig, recording_controller() as (port, _ctl):
        _robot, robot_out = rig.start_robot(port, "--view")
        assert wait_until(lambda: b"live view at" in robot_out.read_bytes(), PATIENCE_S), robot_out.read_text()
        assert rig.wait_robot_ready(robot_out, PATIENCE_S), robot_out.read_text()
        url = re.search(r"live view at (http://127\.0\.0\.1:\d+/)", robot_out.read_text()).group(1)
        rig.start_operator(rig.robot_port, RECORDING, "--loop", "20")
        radii = marker_radii(model)
        best, moved = np.inf, 0.0
        with open_page(url) as page:
            frame = view_frame(page, PATIENCE_S)
            deadline = time.monotonic() + PATIENCE_S
            while time.monotonic() < deadline and not (best < 1e-4 and moved >= 0.05):
                got = find_markers(frame, radii).get(wrist)
                sent = [r["targets"] for r in read_trace(rig.robot_trace) if "targets" in r]
                if got is not None and sent:
                    poses = [marker_positions(model, np.array([np.nan if v is None else v for v in t]))[wrist]
                             for t in sent[-400:]]  # fmt: skip
                    dist = min(float(np.linalg.norm(got - p)) for p in poses)
                    if dist < 1e-4:  # the trace rounds to 1e-3 degrees
                        best, moved = dist, max(moved, float(np.linalg.norm(got - zero)))
                time.sleep(0.3)
            page.screenshot(path=str(tmp_path / "robot-view.png"))
    assert best < 1e-4, "the robot page never showed a pose the station sent"
    assert moved >= 0.05, "the robot page never showed the robot away from its zero pose"

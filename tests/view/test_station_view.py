"""The operator station's view: its own skeleton, and the robot as the robot station reports it."""

from __future__ import annotations

import math

from telearm.cli import make_parser
from telearm.cli.view import reported_servos
from telearm.net.messages import RobotState
from telearm.pipeline import HOLDING, IDLE, TRACKING


def test_the_reported_servos_land_in_the_drawn_robots_order():
    state = RobotState(
        "boot", 3, 0, servo_ids=(5, 1, 9), targets=(10.0, 20.0, 30.0), servo_states=(HOLDING, TRACKING, TRACKING)
    )
    servo, states = reported_servos(state, (1, 2, 5, 6))
    assert servo[0] == 20.0 and servo[2] == 10.0 and math.isnan(servo[1]) and math.isnan(servo[3])
    assert states == (TRACKING, IDLE, HOLDING, IDLE)  # servo 9 is not on the drawn robot: left out


def test_before_the_robot_reports_nothing_is_drawn_as_sent():
    servo, states = reported_servos(None, (1, 2))
    assert all(math.isnan(v) for v in servo) and states == (IDLE, IDLE)


def test_the_operator_station_takes_view_options():
    args = make_parser().parse_args(
        ["operator", "--source", "udp://127.0.0.1:9000", "--view", "--view-port", "8123", "--view-robot", "r.toml"]
    )
    assert args.view and args.view_port == 8123 and args.view_robot == "r.toml"
    assert not make_parser().parse_args(["operator", "--source", "udp://127.0.0.1:9000"]).view


def test_the_operator_page_shows_the_robot_as_the_robot_station_reports_it(tmp_path):
    """Two real stations over Zenoh; the operator with --view: its page's robot leaves the zero pose once the
    robot station reports the commands it sent."""
    import re
    import time
    from pathlib import Path

    import numpy as np
    import pytest
    from test_browser import PATIENCE_S, _need_browser  # tests/view is on the path (no package)

    _need_browser()
    pytest.importorskip("zenoh", reason="the net extra (eclipse-zenoh) is not installed")
    from telearm.kinematics import load_robot_model
    from telearm.net.keys import make_keys
    from telearm.net.rig import StationRig, recording_controller, wait_until
    from telearm.view.browser import find_markers, open_page, view_frame
    from telearm.view.robot_pose import marker_positions, marker_radii

    root = Path(__file__).resolve().parents[2]
    robot_file = root / "robots" / "telebot.toml"
    recording = root / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
    keys = tmp_path / "keys"
    make_keys(keys)
    model = load_robot_model(robot_file)
    zero = marker_positions(model, np.full(8, np.nan))
    with StationRig(tmp_path, keys, robot_file) as rig, recording_controller() as (port, _ctl):
        _robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, op_out = rig.start_operator(rig.robot_port, recording, "--loop", "20", "--view",
                                        "--view-robot", str(robot_file))  # fmt: skip
        assert wait_until(lambda: b"live view at" in op_out.read_bytes(), PATIENCE_S), op_out.read_text()
        url = re.search(r"live view at (http://127\.0\.0\.1:\d+/)", op_out.read_text()).group(1)
        with open_page(url) as page:
            frame = view_frame(page, PATIENCE_S)
            radii = marker_radii(model)
            deadline = time.monotonic() + PATIENCE_S
            moved = 0.0
            while time.monotonic() < deadline and moved < 0.05:
                got = find_markers(frame, radii)
                if "/robot/right/wrist" in got:
                    moved = float(np.linalg.norm(got["/robot/right/wrist"] - zero["/robot/right/wrist"]))
                time.sleep(0.3)
            page.screenshot(path=str(tmp_path / "operator-view.png"))
        op.terminate()
        op.wait(timeout=30)
    assert moved >= 0.05, "the operator's page never showed the robot away from its zero pose"

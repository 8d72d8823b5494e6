"""JointState written by us (rosbags' CDR) read back by another library (mcap-ros2-support's decoder)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags", reason="the ros2 extra is not installed")
mcap_ros2_decoder = pytest.importorskip(
    "mcap_ros2.decoder", reason="mcap-ros2-support (dev extra) is not installed"
)

from mcap.reader import make_reader  # noqa: E402

from telearm.cli import DEMO_RECORDING  # noqa: E402
from telearm.formats import read_skeletons  # noqa: E402
from telearm.sources.mcap_io import JOINT_STATES, SessionWriter, read_session  # noqa: E402
from telearm.sources.ros2_messages import encode_joint_state  # noqa: E402


def _stamp(state: object) -> float:
    return state.header.stamp.sec + state.header.stamp.nanosec * 1e-9  # type: ignore[attr-defined]


NAMES = ["r_shoulder_y", "r_shoulder_x", "r_arm_z", "r_elbow_y"]


def test_joint_states_are_ros2_messages_any_ros2_reader_decodes(tmp_path: Path) -> None:
    out = tmp_path / "s.mcap"
    frames = [(0.0, [0.0, 0.1, -0.2, -1.0]), (1.25, [0.5, 0.1, -0.2, -1.5]), (12.999999999, [1.0, 0, 0, 0])]
    skeletons = read_skeletons(DEMO_RECORDING)
    with SessionWriter(out, {"robot": "poppy"}) as w:
        for (t, q), sk in zip(frames, skeletons, strict=False):
            w.write_skeleton(sk)
            w.write_joint_state(t, NAMES, q)
    with open(out, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        got = [(s, c, m, d) for s, c, m, d in reader.iter_decoded_messages(topics=[JOINT_STATES])]
    assert len(got) == 3
    schema, channel, message, decoded = got[1]
    assert (schema.name, schema.encoding, channel.message_encoding) == (
        "sensor_msgs/msg/JointState",
        "ros2msg",
        "cdr",
    )
    assert list(decoded.name) == NAMES and list(decoded.position) == frames[1][1]
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (1, 250_000_000)
    assert message.log_time == 1_250_000_000 and message.sequence == 2
    last = got[2][3].header.stamp
    assert last.sec == 12 and last.nanosec == 999_999_999
    # The session's own reader ignores the ROS channel and still reads the file.
    assert len(read_session(out).skeletons) == 3


def test_names_and_positions_must_pair() -> None:
    with pytest.raises(ValueError, match="4 joint names for 3 positions"):
        encode_joint_state(0.0, NAMES, [0.0, 0.0, 0.0])
    assert math.isfinite(len(encode_joint_state(0.0, NAMES, [0.0] * 4)))


def test_a_recorded_session_carries_the_robots_joints(tmp_path: Path) -> None:
    """``telearm record`` on a robot with arm chains writes /joint_states: the joints of the servo angles
    actually sent, under the URDF's joint names for Poppy."""
    pytest.importorskip("urchin", reason="the urdf extra is not installed")
    from telearm.cli import main
    from telearm.kinematics import load_robot_model
    from telearm.servo import load_robot

    poppy = Path(__file__).resolve().parents[2] / "robots" / "poppy_humanoid" / "poppy.toml"
    out = tmp_path / "poppy.mcap"
    rc = main(["record", "--source", f"file:{DEMO_RECORDING}", "--speed", "0", "--robot", str(poppy),
               "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    with open(out, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        states = [d for _s, _c, _m, d in reader.iter_decoded_messages(topics=[JOINT_STATES])]
    session = read_session(out)
    assert len(states) >= len(session.skeletons) - 5  # every frame that sent something
    assert set(states[-1].name) == {
        "r_shoulder_y", "r_shoulder_x", "r_arm_z", "r_elbow_y", "l_shoulder_y", "l_shoulder_x", "l_arm_z",
        "l_elbow_y",
    }  # fmt: skip
    # The joints are those of the commands sent, through the robot's own servo -> joint drive.
    robot = load_robot(poppy)
    model = load_robot_model(robot)
    last_sent = [f for f in session.commands if len(f.commands) == len(robot.servos)][-2]
    by_id = {c.servo_id: c.angle for c in last_sent.commands}
    names, radians = model.joint_state(np.array([by_id[s.id] for s in robot.servos]))
    match = [s for s in states if abs(_stamp(s) - last_sent.timestamp) < 1e-6]
    assert match and dict(zip(match[0].name, match[0].position, strict=True)) == pytest.approx(
        dict(zip(names, radians, strict=True)), abs=1e-9
    )

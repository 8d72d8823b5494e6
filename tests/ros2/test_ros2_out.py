"""``--ros2-out``: /joint_states the way rmw_zenoh carries it, received by a second real process over Zenoh on
the loopback interface and decoded there by mcap-ros2-support (rosbags wrote it).

What this shows: the key expressions, the liveliness tokens, the attachment and the CDR payload are as
rmw_zenoh's sources define them, and another CDR library decodes the bytes. What it does not: no ROS 2 is
installed here, so no rmw_zenoh node has read them."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

pytest.importorskip("zenoh", reason="--ros2-out needs the ros2-zenoh extra (eclipse-zenoh)")
pytest.importorskip("rosbags", reason="--ros2-out needs the ros2-zenoh extra (rosbags)")
pytest.importorskip("mcap_ros2.decoder", reason="mcap-ros2-support (dev extra) decodes on the other side")

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from telearm.cli import DEMO_RECORDING
from telearm.ros2_zenoh import JointStatePublisher, Ros2OutError
from telearm.sources.mcap_io import JOINT_STATES
from telearm.sources.ros2_messages import joint_state_schema, type_hash

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
HASH = "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"  # `ros2 topic info -v`, Jazzy
KEY = f"0/joint_states/sensor_msgs::msg::dds_::JointState_/{HASH}"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextmanager
def listener(tmp_path: Path, messages: int, timeout_s: float = 60.0) -> Iterator[tuple[str, list[dict]]]:
    """The subscriber process, listening; yields its endpoint and, after the block, everything it saw."""
    schema = tmp_path / "JointState.msg"
    schema.write_bytes(joint_state_schema()[1])
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, str(HERE / "listener.py"), str(port), "0", str(schema), str(messages), str(timeout_s)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    first = proc.stdout.readline()
    assert json.loads(first) == {"ready": True}, first + proc.stderr.read() if proc.stderr else ""
    events: list[dict] = []
    try:
        yield f"tcp/127.0.0.1:{port}", events
    finally:
        out, err = proc.communicate(timeout=timeout_s + 30)
        events.extend(json.loads(line) for line in out.splitlines() if line.strip())
        assert proc.returncode == 0, err


def test_rosbags_hash_is_the_one_ros2_prints() -> None:
    assert type_hash() == HASH


def test_joint_states_reach_another_process_as_rmw_zenoh_carries_them(tmp_path: Path) -> None:
    names = ["r_shoulder_y", "r_shoulder_x", "r_arm_z", "r_elbow_y"]
    sent = [[0.1 * i, -0.2, 0.3, -1.0 + 0.01 * i] for i in range(5)]
    with listener(tmp_path, len(sent)) as (endpoint, events), JointStatePublisher(endpoint, wait_s=20.0) as pub:
        assert pub.matched and pub.key == KEY
        for i, q in enumerate(sent):
            pub.publish(names, q, stamp=1700000000.0 + i * 0.25)
        zid = str(pub.session.info.zid())
        gid = pub.gid.hex()
    samples = [e for e in events if "key" in e]
    assert [e["key"] for e in samples] == [KEY] * 5
    assert [e["position"] for e in samples] == sent and all(e["name"] == names for e in samples)
    assert [e["seq"] for e in samples] == [1, 2, 3, 4, 5]
    assert [e["stamp"] for e in samples] == pytest.approx([1700000000.0 + i * 0.25 for i in range(5)], abs=1e-6)
    assert samples[1]["source_timestamp"] == 1700000000250000000 and {e["gid"] for e in samples} == {gid}
    tokens = {e["token"] for e in events if "token" in e}
    node = f"@ros2_lv/0/{zid}/0/0/NN/%/%/telearm"
    pub_token = f"{node}/%joint_states/sensor_msgs::msg::dds_::JointState_/{HASH}/::,:,:,:,,".replace(
        "/0/0/NN/", "/0/1/MP/"
    )
    assert {node, pub_token} <= tokens
    parts = pub_token.split("/")
    assert len(parts) == 13 and parts[5] == "MP" and parts[12].count(":") == 5  # rmw_zenoh's 13 parts, 6 QoS


def test_bad_settings_are_refused_before_anything_is_sent() -> None:
    with pytest.raises(Ros2OutError, match=r"domain id must be 0\.\.232"):
        JointStatePublisher("tcp/127.0.0.1:1", domain=300)
    with pytest.raises(Ros2OutError, match="absolute ROS name"):
        JointStatePublisher("tcp/127.0.0.1:1", topic="joint_states")
    with pytest.raises(Ros2OutError, match="cannot open the Zenoh session"):
        JointStatePublisher("carrier-pigeon/127.0.0.1:1")


def test_replay_publishes_what_the_session_records(tmp_path: Path) -> None:
    """``telearm replay --ros2-out`` on the bundled KERAAL take: the live messages are the session MCAP's."""
    session = tmp_path / "s.mcap"
    with listener(tmp_path, messages=10_000, timeout_s=90.0) as (endpoint, events):
        proc = subprocess.run(
            [sys.executable, "-m", "telearm.cli", "replay", str(DEMO_RECORDING), "--speed", "0", "--quiet",
             "--out", str(session), "--ros2-out", endpoint, "--ros2-wait", "20"],
            capture_output=True, text=True, timeout=180, cwd=ROOT,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
    with open(session, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        recorded = [d for _, _, _, d in reader.iter_decoded_messages(topics=[JOINT_STATES])]
    live = [e for e in events if "key" in e]
    assert recorded and f"/joint_states: {len(recorded)} messages published" in proc.stdout
    assert len(live) == len(recorded)  # reliable, after a subscriber matched: none lost
    assert [e["name"] for e in live] == [list(r.name) for r in recorded]
    assert [e["position"] for e in live] == [list(r.position) for r in recorded]
    assert live[0]["name"][:4] == ["right_shoulder_pitch", "right_shoulder_roll", "right_arm_rotation",
                                   "right_elbow"]  # fmt: skip

"""A Dynamixel robot end to end: the pipeline's packets on a real pty into an emulated bus that checks them."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("dynamixel_sdk", reason="the dynamixel extra is not installed")

from telearm.cli import DEMO_RECORDING, main
from telearm.filters import make_filter
from telearm.formats import read_skeletons
from telearm.links.dynamixel_bus import emulated_dynamixel_bus
from telearm.links.dynamixel_link import DynamixelLink
from telearm.pipeline import Pipeline, run_live
from telearm.servo import load_robot
from telearm.sources.replay import replay
from telearm.vectorize import make_vectorizer


def wait_for(pred: Callable[[], bool], timeout: float = 10.0) -> bool:
    """The emulated bus runs on its own thread: on a loaded machine it may be some way behind the writes."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return pred()


CHANNELS = [f"{s}.{a}" for s in ("right", "left") for a in ("alpha", "beta", "gamma", "delta")]


def _robot_file(tmp_path: Path, protocol: str, model: str) -> Path:
    """Eight servos centred on the dial (180 deg = position 2048), the paper's map onto 90..270."""
    lines = [
        f'[robot]\nname = "dxl-test"\nprotocol = "{protocol}"\nmodel = "{model}"\n',
        "[safety]\nrest_after_s = 1.0\n",
    ]
    for k, ch in enumerate(CHANNELS, start=1):
        lines.append(
            f'[[servo]]\nid = {k}\nangle = "{ch}"\ninput_range = [0, 180]\nservo_range = [90, 270]\n'
            f"limits = [100, 260]\nrest = 180\nspeed = 120\n"
        )
    path = tmp_path / f"{protocol}.toml"
    path.write_text("\n".join(lines))
    return path


@pytest.mark.parametrize(("protocol", "model"), [("dynamixel1", "MX-28"), ("dynamixel2", "XM430-W350")])
def test_the_demo_recording_drives_the_bus_with_valid_packets(tmp_path: Path, protocol: str, model: str) -> None:
    robot = load_robot(_robot_file(tmp_path, protocol, model))
    pipe = Pipeline(make_vectorizer("paper"), make_filter("telearm"), robot)
    seq = read_skeletons(DEMO_RECORDING)
    with emulated_dynamixel_bus(model, tuple(range(1, 9))) as (port, bus):
        link = DynamixelLink(port, 1_000_000, pipe.protocol, ids=range(1, 9))  # type: ignore[arg-type]
        summary = run_live(pipe, replay(seq, 0), link)
        time.sleep(0.2)
        state = link.request(b"", "POS")
        link.close()
        assert wait_for(lambda: not any(bus.torque(i) for i in range(1, 9)))  # the last packet: limp
        assert bus.malformed == []
        units = np.array([g for _, _, g in bus.goals])
        dial = pipe.protocol.angle  # type: ignore[attr-defined]
        lo, hi = min(dial(int(u)) for u in units), max(dial(int(u)) for u in units)
        assert lo >= 100 - 0.1 and hi <= 260 + 0.1, (lo, hi)
        assert len({i for _, i, _ in bus.goals}) == 8 and summary.frames == len(seq)
        # The last goals are the rest pose, and the servos were made limp when the link closed.
        assert [round(c.current) for c in state.channels] == [180] * 8
        assert not any(bus.torque(i) for i in range(1, 9))


def test_a_silent_servo_and_an_overload_are_reported_and_the_loop_goes_on(tmp_path: Path) -> None:
    robot = load_robot(_robot_file(tmp_path, "dynamixel2", "XM430-W350"))
    pipe = Pipeline(make_vectorizer("paper"), make_filter("telearm"), robot)
    seq = read_skeletons(DEMO_RECORDING)
    with emulated_dynamixel_bus("XM430-W350", tuple(range(1, 9))) as (port, bus):
        bus.set_fault(3, silent=True)
        bus.set_fault(5, overload=True)
        with DynamixelLink(port, 1_000_000, pipe.protocol, ids=range(1, 9)) as link:  # type: ignore[arg-type]
            summary = run_live(pipe, replay(seq, 0), link)
            state = link.request(b"", "POS")
        assert summary.frames == len(seq) and bus.malformed == []
        assert [c.servo_id for c in state.channels] == [1, 2, 4, 5, 6, 7, 8]
        assert link.faults == {3: "no answer", 5: "OVERLOAD"}
        assert link.counts["ERR TIMEOUT"] == 1 and link.counts["ERR OVERLOAD"] == 1 and link.counts["OK"] == 6


@pytest.mark.parametrize("lost, retries, answered", [(2, 2, True), (3, 2, False), (1, 0, False)])
def test_a_lost_status_packet_is_asked_again(tmp_path: Path, lost: int, retries: int, answered: bool) -> None:
    robot = load_robot(_robot_file(tmp_path, "dynamixel2", "XM430-W350"))
    pipe = Pipeline(make_vectorizer("paper"), make_filter("none"), robot)
    with emulated_dynamixel_bus("XM430-W350", tuple(range(1, 9))) as (port, bus):
        link = DynamixelLink(port, 1_000_000, pipe.protocol, ids=range(1, 9), read_retries=retries)  # type: ignore[arg-type]
        with link:
            bus.set_fault(4, lose=lost)
            state = link.request(b"", "POS")
        ids = [c.servo_id for c in state.channels]
        assert ids == ([1, 2, 3, 4, 5, 6, 7, 8] if answered else [1, 2, 3, 5, 6, 7, 8])
        assert link.retries == min(lost, retries)
        assert link.counts["OK"] == (8 if answered else 7) and link.counts["ERR TIMEOUT"] == (0 if answered else 1)
        assert (4 in link.faults) is not answered


def test_a_negative_retry_count_is_refused() -> None:
    with pytest.raises(ValueError, match="read_retries"):
        DynamixelLink("/nonexistent", 1_000_000, None, read_retries=-1)  # type: ignore[arg-type]


def test_the_bus_flags_a_corrupted_packet(tmp_path: Path) -> None:
    robot = load_robot(_robot_file(tmp_path, "dynamixel2", "XM430-W350"))
    pipe = Pipeline(make_vectorizer("paper"), make_filter("none"), robot)
    with emulated_dynamixel_bus("XM430-W350", tuple(range(1, 9))) as (port, bus):
        with DynamixelLink(port, 1_000_000, pipe.protocol, ids=range(1, 9)) as link:  # type: ignore[arg-type]
            good = pipe.shutdown_bytes()  # sync writes of speed, goal position and torque enable
            starts = [i for i in range(len(good)) if good[i : i + 4] == b"\xff\xff\xfd\x00"]
            bad = bytearray(good)
            for i in starts:
                bad[i + 12] ^= 0x01  # one bit of each packet's first servo data: its CRC no longer matches
            link.write(bytes(bad))
            assert wait_for(lambda: len(bus.malformed) >= len(starts))
            assert bus.malformed == ["CRC mismatch"] * len(starts) == ["CRC mismatch"] * 3
            assert bus.goals == [] and not bus.torque(1)
            link.write(good)
            assert wait_for(lambda: len(bus.goals) >= 8)
        assert len(bus.goals) == 8


def test_demo_command_on_a_dynamixel_robot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _robot_file(tmp_path, "dynamixel1", "MX-28")
    rc = main(["demo", "--robot", str(path), "--speed", "0", "--quiet", "--plot", "", "--settle", "1"])
    out = capsys.readouterr().out
    assert rc == 0 and "emulated Dynamixel bus (MX-28)" in out
    assert "'OK': 8" in out  # every servo answered the final state read


def test_the_demo_recording_drives_poppy_inside_its_urdf_limits() -> None:
    """Issue 16's goal: the bundled recording through Poppy Humanoid's robot file onto an emulated MX-28 bus:
    zero malformed packets, and every goal sent, read back as a joint angle, inside the URDF's own limits
    (read by the URDF library, not by our chain model)."""
    urchin = pytest.importorskip("urchin", reason="the urdf extra is not installed")
    from telearm.cli.options import PipelineSpec, build_pipeline
    from telearm.kinematics import load_robot_model

    poppy = Path(__file__).resolve().parents[2] / "robots" / "poppy_humanoid"
    urdf = urchin.URDF.load(str(poppy / "Poppy_Humanoid.URDF"), lazy_load_meshes=True)
    urdf_limits = {j.name: (j.limit.lower, j.limit.upper) for j in urdf.joints if j.limit is not None}
    pipe = build_pipeline(PipelineSpec(robot=str(poppy / "poppy.toml")))
    robot = pipe.robot
    model = load_robot_model(robot)
    ids = tuple(s.id for s in robot.servos)
    seq = read_skeletons(DEMO_RECORDING)
    with emulated_dynamixel_bus("MX-28", ids) as (port, bus):
        with DynamixelLink(port, 1_000_000, pipe.protocol, ids=ids) as link:  # type: ignore[arg-type]
            summary = run_live(pipe, replay(seq, 0), link)
        assert wait_for(lambda: not any(bus.torque(i) for i in ids))  # closing made them limp: all read
    assert summary.frames == len(seq) and bus.malformed == []
    assert len(bus.goals) >= len(seq)
    rest = np.array([s.rest for s in robot.servos])
    dial = pipe.protocol.angle  # type: ignore[attr-defined]
    checked = 0
    for _, servo_id, units in bus.goals:
        k = ids.index(servo_id)
        degrees = rest.copy()
        degrees[k] = dial(units)
        joints = model.servo_to_joints(degrees)
        side, name = robot.servos[k].joint.split(".")  # type: ignore[union-attr]
        arm = model.arms[side]
        q = joints[side][arm.joint_names.index(f"{side}.{name}")]
        lo, hi = urdf_limits[arm.native_names[arm.joint_names.index(f"{side}.{name}")]]
        assert lo - 1e-3 <= q <= hi + 1e-3, (servo_id, q, lo, hi)
        checked += 1
    assert checked == len(bus.goals)

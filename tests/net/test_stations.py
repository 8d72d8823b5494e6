"""Operator -> robot -> emulated controller, as two real processes over Zenoh (QUIC, mutual TLS) on loopback.

Every test judges what the controller received (its own record of each line), and every one checks that no
command outside the robot file's limits reached it.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path
from typing import Any

import pytest

from telearm.net.fault_proxy import FaultProxy, Faults
from telearm.net.rig import Cable, StationRig, outside_limits, read_trace, recording_controller, wait_until
from telearm.servo import Robot

RECORDING = Path(__file__).resolve().parents[2] / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"


def _modes(rig: StationRig) -> list[str]:
    return [e["mode"] for e in rig.robot_events("mode")]


def _in_order(expected: list[str], modes: list[str]) -> bool:
    """``expected`` appears in ``modes`` in this order (a loaded machine may add a short hold in between)."""
    it = iter(modes)
    return all(any(m == e for m in it) for e in expected)


def _wait_for_session(rig: StationRig, robot_out: Path) -> None:
    assert wait_until(lambda: bool(rig.robot_events("session")), 30), robot_out.read_text()


def test_the_operator_drives_the_robot_and_the_robot_rests_when_it_stops(
    rig: StationRig, narrow_robot: Robot
) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, op_out = rig.start_operator(rig.robot_port, RECORDING)
        assert op.wait(timeout=60) == 0, op_out.read_text()
        assert wait_until(lambda: _modes(rig)[-1:] == ["resting"], 10), _modes(rig)  # the rest after the end
        robot.send_signal(signal.SIGTERM)
        assert robot.wait(timeout=20) == 0, robot_out.read_text()
    assert _modes(rig)[0] == "tracking" and _modes(rig)[-2:] == ["holding", "resting"]
    assert {m.servo_id for m in ctl.moves} == {s.id for s in narrow_robot.servos}
    assert outside_limits(narrow_robot, ctl.moves) == []
    assert ctl.watchdog_set and ctl.watchdog_set[0][1] == 300  # switched on with the first move
    assert "clamped 0" not in robot_out.read_text()  # the motion went past 20..160 and was clamped
    sent = read_trace(rig.folder / "operator.trace")
    frames_used = [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    assert len(sent) == 197 and len(frames_used) >= 0.9 * len(sent)  # best effort, but a clean loopback
    assert "rtt median" in op_out.read_text()


def _summary(rig: StationRig) -> dict[str, Any]:
    found = rig.robot_events("summary")
    assert found, "the robot station wrote no summary"
    return found[-1]


FAULTS = {
    "loss-10": Faults(loss=0.10),
    "loss-30": Faults(loss=0.30),
    "delay-100ms-jitter": Faults(delay_s=0.1, jitter_s=0.04),
    "reorder": Faults(reorder=0.2, reorder_s=0.05),
}


@pytest.mark.parametrize("name", list(FAULTS))
def test_faults_on_the_network_never_take_a_servo_past_its_limits(
    name: str, rig: StationRig, narrow_robot: Robot
) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        with FaultProxy(rig.robot_port, seed=13) as proxy:
            op, op_out = rig.start_operator(proxy.port, RECORDING)
            _wait_for_session(rig, robot_out)
            proxy.set_faults(FAULTS[name])  # after the handshake: the fault is on the frames
            assert op.wait(timeout=60) == 0, op_out.read_text()
            assert wait_until(lambda: _modes(rig)[-1:] == ["resting"], 10), _modes(rig)  # the rest after the end
        robot.send_signal(signal.SIGTERM)
        assert robot.wait(timeout=20) == 0, robot_out.read_text()
    summary = _summary(rig)
    sent = len(read_trace(rig.folder / "operator.trace"))
    assert outside_limits(narrow_robot, ctl.moves) == []
    assert _modes(rig)[-2:] == ["holding", "resting"]
    assert 0 < summary["frames_used"] <= sent
    if name.startswith("loss"):
        assert summary["frames_used"] < sent  # frames were lost, and the robot went on with the next one
    used = [r["seq"] for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    assert used == sorted(set(used))  # never a frame older than one already applied
    if name == "reorder":
        # Zenoh's best-effort channel drops what arrives behind a newer sample; the gate would refuse it too
        assert proxy.counters.reordered > 0 and summary["frames_used"] < sent


def test_a_five_second_partition_holds_rests_and_rejoins(rig: StationRig, narrow_robot: Robot) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        with FaultProxy(rig.robot_port) as proxy:
            op, op_out = rig.start_operator(proxy.port, RECORDING, "--loop", "2")
            _wait_for_session(rig, robot_out)
            wait_until(lambda: False, 1.5)
            proxy.partition(5.0)
            assert op.wait(timeout=60) == 0, op_out.read_text()
            assert wait_until(lambda: _modes(rig).count("resting") >= 2, 10), _modes(rig)
        robot.send_signal(signal.SIGTERM)
        assert robot.wait(timeout=20) == 0, robot_out.read_text()
    assert _in_order(["tracking", "holding", "resting", "tracking", "holding", "resting"], _modes(rig))
    assert outside_limits(narrow_robot, ctl.moves) == []
    assert proxy.counters.partitioned > 0
    # Frames the link held back through the outage and delivered in a burst afterwards were refused as
    # late (or never came): none older than the hold horizon (same host: one clock) drove a servo.
    used = [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    assert max(r["recv_wall_ns"] - r["sent_ns"] for r in used) < 0.2e9 + 0.05e9


def test_a_restarted_operator_takes_over_and_the_takeover_is_logged(rig: StationRig, narrow_robot: Robot) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        first, _ = rig.start_operator(rig.robot_port, RECORDING, trace="first")
        _wait_for_session(rig, robot_out)
        wait_until(lambda: False, 1.0)
        first.kill()  # the operator's machine crashed
        first.wait(timeout=10)
        second, second_out = rig.start_operator(rig.robot_port, RECORDING, trace="second")
        assert second.wait(timeout=60) == 0, second_out.read_text()
        assert wait_until(lambda: _modes(rig)[-1:] == ["resting"], 10), _modes(rig)  # the rest after the end
        robot.send_signal(signal.SIGTERM)
        assert robot.wait(timeout=20) == 0, robot_out.read_text()
    first_session = rig.robot_events("session")[0]["session"]
    takeover = rig.robot_events("takeover")
    assert len(takeover) == 1 and takeover[0]["previous"] == first_session
    assert "took over from" in robot_out.read_text()
    used = [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    assert used[-1]["session"] == takeover[0]["session"] and used[-1]["seq"] > 100  # followed the new one
    assert outside_limits(narrow_robot, ctl.moves) == []


def test_a_killed_robot_station_leaves_the_controller_to_detach_by_itself(
    rig: StationRig, narrow_robot: Robot
) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, _ = rig.start_operator(rig.robot_port, RECORDING)
        _wait_for_session(rig, robot_out)
        assert wait_until(lambda: len(ctl.moves) > 8 * 30, 20)
        killed_at = time.monotonic()
        robot.send_signal(signal.SIGKILL)  # no rest line, no goodbye
        robot.wait(timeout=10)
        fired = lambda: [t for t in ctl.timeout_at if t > killed_at]  # noqa: E731
        assert wait_until(lambda: bool(fired()), 5), "the controller's watchdog never fired"
        snapshot = ctl.snapshot()
        op.terminate()
        op.wait(timeout=20)
    assert not any(ch.attached for ch in snapshot.values())  # every servo let go
    assert fired()[0] > ctl.moves[-1].mono
    assert outside_limits(narrow_robot, ctl.moves) == []


def test_an_unplugged_serial_cable_holds_and_the_replugged_controller_gets_the_rest_pose_first(
    rig: StationRig, narrow_robot: Robot
) -> None:
    cable = Cable(rig.folder / "ttyUSB-robot", timeout_action="detach")
    first = cable.plug()
    try:
        robot, robot_out = rig.start_robot(str(cable.path))
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, op_out = rig.start_operator(rig.robot_port, RECORDING, "--loop", "2")
        _wait_for_session(rig, robot_out)
        assert wait_until(lambda: len(first.moves) > 8 * 20, 20)
        cable.unplug()
        assert wait_until(lambda: any(e["state"] == "lost" for e in rig.robot_events("link")), 10)
        wait_until(lambda: False, 1.0)
        second = cable.plug()
        assert wait_until(
            lambda: any(e["state"] == "connected" and e["previous"] == "lost" for e in rig.robot_events("link")),
            10,
        ), robot_out.read_text()
        assert wait_until(lambda: len(second.moves) > 8 * 20, 20)  # following the operator again
        assert op.wait(timeout=60) == 0, op_out.read_text()
        robot.send_signal(signal.SIGTERM)
        assert robot.wait(timeout=20) == 0, robot_out.read_text()
    finally:
        cable.unplug()
    rest = {s.id: s.rest for s in narrow_robot.servos}
    first_line = second.moves[:8]
    assert {m.servo_id for m in first_line} == set(rest) and all(m.angle == rest[m.servo_id] for m in first_line)
    assert second.watchdog_set  # switched on again on the new connection
    assert outside_limits(narrow_robot, first.moves + second.moves) == []
    assert "serial link lost" in robot_out.read_text()

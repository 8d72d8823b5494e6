"""Hostile senders move no servo: no credentials, a certificate from another CA, replayed frames."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

from telearm.net.fault_proxy import FaultProxy
from telearm.net.rig import StationRig, free_udp_port, outside_limits, read_trace, recording_controller, wait_until
from telearm.servo import Robot

RECORDING = Path(__file__).resolve().parents[2] / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
ATTACKER = Path(__file__).with_name("attacker.py")


def _attacker(mode: str, keys: Path, port: int, out: Path, *spy: int) -> subprocess.Popen[bytes]:
    args = [sys.executable, str(ATTACKER), mode, str(keys), str(port), str(out), *map(str, spy)]
    return subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def _stop_robot(rig: StationRig, robot: subprocess.Popen[bytes], out: Path) -> None:
    robot.send_signal(signal.SIGTERM)
    assert robot.wait(timeout=20) == 0, out.read_text()


def test_a_sender_without_a_certificate_moves_nothing(rig: StationRig, keys: Path) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        attacker = _attacker("nocert", keys, rig.robot_port, rig.folder / "unused")
        out, _ = attacker.communicate(timeout=60)
        assert attacker.returncode == 0, out
        assert b"peers 0" in out  # the TLS handshake never completed
        _stop_robot(rig, robot, robot_out)
    assert ctl.moves == []
    assert rig.robot_events("session") == []


def test_a_certificate_from_another_ca_moves_nothing(rig: StationRig, other_keys: Path) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        op, op_out = rig.start_operator(rig.robot_port, RECORDING, "--wait-robot", "3", keys=other_keys)
        assert op.wait(timeout=30) == 2, op_out.read_text()  # it never hears the robot, and says so
        assert "no robot 'robot' heard" in op_out.read_text()
        _stop_robot(rig, robot, robot_out)
    assert ctl.moves == []
    assert rig.robot_events("session") == []


def test_replayed_frames_move_nothing(rig: StationRig, keys: Path, narrow_robot: Robot) -> None:
    """Frames captured by a peer with valid credentials (one the operator also sends to), sent again after
    the operator stopped."""
    capture = rig.folder / "captured.hex"
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        spy_port = free_udp_port()
        spy = _attacker("capture", keys, rig.robot_port, capture, spy_port)
        assert spy.stdout is not None and spy.stdout.readline().startswith(b"capturing")
        op, op_out = rig.start_operator(rig.robot_port, RECORDING, "--connect", f"127.0.0.1:{spy_port}")
        assert op.wait(timeout=60) == 0, op_out.read_text()
        assert wait_until(lambda: any(e["mode"] == "resting" for e in rig.robot_events("mode")), 10)
        spy.terminate()
        spy.wait(timeout=10)
        assert wait_until(
            lambda: len(ctl.moves) > 0 and all(abs(c.current - c.target) < 0.05 for c in ctl.snapshot().values()),
            15,
        )
        moves_before = len(ctl.moves)
        captured = len(capture.read_text().split())
        assert captured > 150
        attacker = _attacker("replay", keys, rig.robot_port, capture)
        out, _ = attacker.communicate(timeout=60)
        assert attacker.returncode == 0 and b"peers 1" in out, out
        _stop_robot(rig, robot, robot_out)
    replayed = ctl.moves[moves_before:]
    rest = {s.id: s.rest for s in narrow_robot.servos}
    assert replayed and all(abs(m.angle - rest[m.servo_id]) < 0.05 for m in replayed)  # only rest keep-alives
    summary = rig.robot_events("summary")[-1]
    assert summary["refused"].get("stale", 0) == 2 * captured  # every replayed frame, in order or reversed
    used = [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    assert len(used) == summary["frames_used"] and outside_limits(narrow_robot, ctl.moves) == []


def test_replayed_network_traffic_moves_nothing(rig: StationRig, narrow_robot: Robot) -> None:
    """The operator's encrypted datagrams, captured on the wire and sent again on the same path."""
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        with FaultProxy(rig.robot_port, record=True) as proxy:
            op, op_out = rig.start_operator(proxy.port, RECORDING)
            assert op.wait(timeout=60) == 0, op_out.read_text()
            assert wait_until(lambda: any(e["mode"] == "resting" for e in rig.robot_events("mode")), 10)
            used_before = len([r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"])
            moves_before = len(ctl.moves)
            assert proxy.replay() > 150
            wait_until(lambda: False, 1.0)
        _stop_robot(rig, robot, robot_out)
    rest = {s.id: s.rest for s in narrow_robot.servos}
    assert all(abs(m.angle - rest[m.servo_id]) < 0.05 for m in ctl.moves[moves_before:])
    assert len([r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]) == used_before


def test_an_authenticated_operator_sending_absurd_angles_stays_inside_the_limits(
    rig: StationRig, keys: Path, narrow_robot: Robot
) -> None:
    with recording_controller(timeout_action="detach") as (port, ctl):
        robot, robot_out = rig.start_robot(port)
        assert rig.wait_robot_ready(robot_out), robot_out.read_text()
        attacker = _attacker("extreme", keys, rig.robot_port, rig.folder / "unused")
        out, _ = attacker.communicate(timeout=60)
        assert attacker.returncode == 0 and b"sent 90 extreme frames" in out, out
        _stop_robot(rig, robot, robot_out)
    summary = rig.robot_events("summary")[-1]
    assert summary["frames_used"] > 0 and summary["clamped"] > 0  # it drove the robot, only to its limits
    assert ctl.moves and outside_limits(narrow_robot, ctl.moves) == []
    limits = {s.id: s.limits for s in narrow_robot.servos}
    assert {m.angle for m in ctl.moves} <= {v for lo_hi in limits.values() for v in lo_hi} | {
        s.rest for s in narrow_robot.servos
    }  # every move is a limit (clamped) or the rest pose

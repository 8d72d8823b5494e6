"""Endpoints, station configuration errors, the fault proxy and the operator's status line (one process)."""

from __future__ import annotations

import socket
import sys
import threading
import time
from pathlib import Path

import pytest

from telearm.cli import main
from telearm.net.fault_proxy import FaultProxy, Faults
from telearm.net.messages import RobotState, new_id
from telearm.net.operator_station import LinkFigures, OperatorSummary
from telearm.net.operator_status import status_line
from telearm.net.transport import NetConfig, NetSetupError, endpoint, zenoh_config


def test_endpoints_are_quic_with_datagrams() -> None:
    assert endpoint("127.0.0.1:7447") == "quic/127.0.0.1:7447?mixed_rel=1"
    assert endpoint("quic/[::1]:9000") == "quic/[::1]:9000?mixed_rel=1"
    assert endpoint("quic/robot.local:7447?mixed_rel=0;mtu=1200") == "quic/robot.local:7447?mixed_rel=1;mtu=1200"
    for bad in ("tcp/127.0.0.1:7447", "udp/127.0.0.1:7447", "127.0.0.1", "robot:port", "h:70000"):
        with pytest.raises(NetSetupError):
            endpoint(bad)


def test_a_station_without_its_keys_or_endpoints_is_a_clear_error(tmp_path: Path, keys: Path) -> None:
    with pytest.raises(NetSetupError, match="telearm keys"):
        zenoh_config(NetConfig("robot", tmp_path, listen=("127.0.0.1:7447",)))
    with pytest.raises(NetSetupError, match="--listen or --connect"):
        zenoh_config(NetConfig("robot", keys))


def test_the_robot_command_names_the_missing_key_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["robot", "--keys", str(tmp_path), "--listen", "127.0.0.1:7447", "--port", "loop://"])
    err = capsys.readouterr().err
    assert code == 2 and f"{tmp_path / 'ca.pem'}: missing" in err, err


def test_without_the_net_extra_the_commands_say_how_to_install_it(
    keys: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "zenoh", None)  # import zenoh now raises ImportError
    assert main(["robot", "--keys", str(keys), "--listen", "127.0.0.1:7447", "--port", "loop://"]) == 2
    assert "pip install 'telearm[net]'" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "cryptography", None)
    monkeypatch.delitem(sys.modules, "telearm.net.keys", raising=False)
    assert main(["keys", "--out", str(tmp_path / "k")]) == 2
    assert "pip install 'telearm[net]'" in capsys.readouterr().err


def test_the_fault_proxy_drops_about_the_share_it_is_told_and_only_on_loopback() -> None:
    with pytest.raises(ValueError, match="loopback"):
        FaultProxy(9, host="192.0.2.1")
    with (
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as target,
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as client,
    ):
        target.bind(("127.0.0.1", 0))
        target.settimeout(0.5)
        got: list[int] = []

        def receive() -> None:
            try:
                while True:
                    got.append(int(target.recvfrom(64)[0]))
            except TimeoutError:
                pass

        reader = threading.Thread(target=receive)
        reader.start()
        with FaultProxy(target.getsockname()[1], Faults(loss=0.3), seed=3) as proxy:
            for i in range(400):
                client.sendto(b"%d" % i, ("127.0.0.1", proxy.port))
                time.sleep(0.0005)
            reader.join(timeout=5)
    c = proxy.counters
    assert len(got) == c.forwarded and c.forwarded + c.dropped > 350  # the kernel may drop a few before it
    assert 0.2 < c.dropped / (c.forwarded + c.dropped) < 0.4


def test_the_status_line_shows_what_the_robot_did() -> None:
    figures = LinkFigures()
    assert "not heard yet" in status_line(OperatorSummary(frames=3, waiting=3), figures, 30.0, time.monotonic())
    figures.robot = RobotState(
        robot=new_id(), seq=1, sent_ns=1, mode="holding", one_way_ms=0.4, servo_ids=(1, 2),
        targets=(90.0, float("nan")), servo_states=("holding", "idle"), dropped={"stale": 2},
        link="link connected, dropped 0", replies={"OK": 9}, link_drops=1,
    )  # fmt: skip
    figures.rtt_ms = [0.8, 1.0]
    figures.last_state_mono = time.monotonic()
    line = status_line(OperatorSummary(frames=10, sent=10), figures, 30.0, time.monotonic())
    for part in ("robot holding", "rtt   0.9 ms", "one-way   0.4 ms", "servos 90/-", "refused stale 2",
                 "link link connected", "drops 1", "replies OK 9"):  # fmt: skip
        assert part in line, (part, line)
    figures.last_state_mono -= 5.0
    assert "not heard" in status_line(OperatorSummary(frames=10, sent=10), figures, 30.0, time.monotonic())

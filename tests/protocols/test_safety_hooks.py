"""What the link and the robot-file check take from each protocol object: the command watchdog, the
speed and pulse ceilings, and whether the controller answers every line."""

from __future__ import annotations

import argparse

import pytest

from telearm.cli.options import build_pipeline, open_live_link, spec_from_args
from telearm.links.emulator import emulated_controller
from telearm.protocols import PROTOCOLS, make_protocol
from telearm.protocols.maestro import SET_SPEED
from telearm.protocols.telearm_ascii import LineParser, checksum


def test_only_telearm_ascii_has_a_command_watchdog() -> None:
    ta = make_protocol("telearm-ascii")
    assert ta.watchdog_command(500) == b"<W,500>\n"
    assert ta.watchdog_command(0) == b"<W,0>\n"
    assert ta.watchdog_command(300, checksum=True) == b"<W,300*" + f"{checksum(b'W,300'):02X}".encode() + b">\n"
    (line,) = LineParser(frozenset({1})).feed(ta.watchdog_command(250) or b"")
    assert line.watchdog_ms == 250 and line.error is None
    with pytest.raises(ValueError):
        ta.watchdog_command(60001)
    for name in ("ssc32", "maestro"):
        assert make_protocol(name).watchdog_command(500) is None


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
def test_every_protocol_states_its_ceilings(name: str) -> None:
    p = make_protocol(name)
    lo, hi = p.pulse_range_us
    assert 0 <= lo < hi and p.max_speed > 0 and p.max_id >= 0
    assert p.answers_every_line == (p.status_query() is not None)


def test_the_reconnect_safe_state_sets_the_maestro_speeds_again(tmp_path: object) -> None:
    """A replugged Maestro forgot its speeds; the pipeline's encoder remembers having sent them."""
    robot = tmp_path / "maestro.toml"  # type: ignore[operator]
    robot.write_text(
        '[robot]\nprotocol = "maestro"\n'
        + "".join(f'[[servo]]\nid = {i - 1}\nangle = "{c}"\n' for i, c in enumerate(
            ["right.alpha", "right.beta", "right.gamma", "right.delta",
             "left.alpha", "left.beta", "left.gamma", "left.delta"], start=1))
    )  # fmt: skip
    args = argparse.Namespace(robot=str(robot), filter=None, param=[], joint_filter=None, joint_param=[])
    pipe = build_pipeline(spec_from_args(args))
    pipe.shutdown_bytes()  # the pipeline's encoder has now sent every speed once
    assert SET_SPEED not in pipe.shutdown_bytes()
    link_args = argparse.Namespace(baud=115200, handshake=1.0, watchdog_ms=500)
    with emulated_controller() as (port, _ctl):
        link = open_live_link(port, link_args, pipe)
        try:
            assert link.safe_state is not None
            safe = link.safe_state()
            assert safe.count(bytes([SET_SPEED])) == 8
            st = link.status()
            assert st.watchdog == "none (maestro has no command watchdog)"
            assert st.handshake == "none (maestro has no status query)"
        finally:
            link.close()

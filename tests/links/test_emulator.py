"""The host's serial link and the emulated controller, talking over a real pseudo-terminal."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from telearm.links.emulator import emulated_controller
from telearm.links.serial_link import SerialLink
from telearm.protocols.telearm_ascii import encode_batch, encode_status, encode_watchdog
from telearm.servo_command import ServoCommand

VECTORS = json.loads((Path(__file__).parents[1] / "vectors" / "protocol.json").read_text())


def wait_for(pred, timeout: float = 3.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_ends_at_the_commanded_positions() -> None:
    targets = {1: 10.0, 2: 170.0, 3: 45.5, 4: 90.0, 5: 0.0, 6: 180.0, 7: 33.3, 8: 120.0}
    with emulated_controller() as (port, ctl), SerialLink(port) as link:
        cmds = [ServoCommand(i, a, 0.0, 0) for i, a in targets.items()]
        link.write(encode_batch(cmds))
        assert wait_for(lambda: link.counts["OK"] == 1)
        # Now ramp every servo to 90 at 50 deg/s: the farthest (90 degrees away) takes ~1.8 s, and servo 1 is
        # seen on its way (polled, not slept on: a loaded machine may stall a sleep for a good part of a second).
        link.write(encode_batch([ServoCommand(i, 90.0, 0.0, 50) for i in targets]))
        assert wait_for(lambda: 10.0 < ctl.snapshot()[1].current < 90.0)  # ramping, not jumping
        assert wait_for(lambda: all(abs(c.current - 90.0) < 1e-9 for c in ctl.snapshot().values()), 10.0)
        pos = link.request(encode_status(), "POS")
        assert [(c.servo_id, c.current, c.target, c.attached) for c in pos.channels] == [
            (i, 90.0, 90.0, True) for i in targets
        ]


def test_every_controller_vector_over_the_pty() -> None:
    with emulated_controller() as (port, _ctl), SerialLink(port) as link:
        for vec in VECTORS["controller"]:
            link.write(vec["input"].encode("ascii"))
            want = vec["replies"]
            got: list[str] = []

            def enough(got=got, want=want) -> bool:
                got.extend(r.text for r in link.replies())
                return len(got) >= len(want)

            assert wait_for(enough), vec["name"]
            if not want:
                time.sleep(0.05)  # nothing may arrive for an empty line
                enough()
            assert got == want, vec["name"]
            if vec["input"].startswith("<W,") and want == ["OK 0"]:
                # the vector armed the command watchdog: disarm it, or a loaded machine's slow round trips
                # through the next vectors let it fire into their replies (its own test is below)
                link.write(encode_watchdog(0))
                rest: list[str] = []

                def disarmed(rest: list[str] = rest) -> bool:
                    rest.extend(r.text for r in link.replies())
                    return "OK 0" in rest

                assert wait_for(disarmed)
                assert set(rest) <= {"OK 0", "EVT TIMEOUT"}, rest


def test_channels_stay_detached_until_their_first_move() -> None:
    with emulated_controller() as (port, ctl), SerialLink(port) as link:
        link.write(encode_batch([ServoCommand(3, 20.0, 0.0, 0)]))
        assert wait_for(lambda: link.counts["OK"] == 1)
        snap = ctl.snapshot()
        assert snap[3].attached and not snap[1].attached


@pytest.mark.parametrize("action", ["hold", "detach"])
def test_watchdog_fires_once_and_applies_its_action(action: str) -> None:
    with emulated_controller(timeout_action=action) as (port, ctl), SerialLink(port) as link:
        link.write(encode_watchdog(150))
        link.write(encode_batch([ServoCommand(1, 30.0, 0.0, 0)]))
        assert wait_for(lambda: link.counts["EVT TIMEOUT"] == 1)
        time.sleep(0.3)
        assert link.counts["EVT TIMEOUT"] == 1
        assert ctl.snapshot()[1].attached == (action == "hold")
        assert ctl.snapshot()[1].current == 30.0

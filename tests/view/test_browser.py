"""The page in a real headless browser (Debian's chromium through Playwright): the robot in the page moves
with the commands sent, during a replay and in a recorded session's scrubber.

Positions are read from the page's own three.js scene graph and compared with forward kinematics of the
commands sent. Skipped with the reason where the browser or the view extra is missing; under CI that is a
failure (scripts/install-system-deps.sh installs chromium there).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

from telearm.cli.live import DEMO_RECORDING
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.kinematics import load_robot_model
from telearm.pipeline import run_live
from telearm.sources import load_recording
from telearm.sources.replay import replay
from telearm.view.robot_pose import marker_positions, marker_radii

ROOT = Path(__file__).resolve().parents[2]
TELEBOT = ROOT / "robots" / "telebot.toml"
POPPY = ROOT / "robots" / "poppy_humanoid" / "poppy.toml"
#: How long the page may take to show a frame (software WebGL on a busy machine); a wait, not a measurement.
PATIENCE_S = 120.0


def _ci() -> bool:
    return os.environ.get("CI", "") not in ("", "0", "false", "False", "FALSE")


def _need_browser() -> None:
    from importlib.util import find_spec

    why = None
    if find_spec("viser") is None or find_spec("yourdfpy") is None:
        why = "the view extra is not installed (pip install 'telearm[view]')"
    else:
        from telearm.view.browser import chromium_available

        why = chromium_available()
    if why is not None:
        if _ci():
            pytest.fail(f"CI: the browser test must run: {why}")
        pytest.skip(why)


def _wait_for_pose(frame, model, servo: np.ndarray) -> dict[str, np.ndarray]:
    """The page's robot markers once they show the pose of ``servo`` (or the last ones read, on time-out)."""
    from telearm.view.browser import find_markers

    want = marker_positions(model, servo)
    radii = marker_radii(model)
    got: dict[str, np.ndarray] = {}
    deadline = time.monotonic() + PATIENCE_S
    while time.monotonic() < deadline:
        try:
            got = find_markers(frame, radii)
        except LookupError:  # the reference points are not drawn yet
            got = {}
        if set(got) == set(want) and all(np.linalg.norm(got[n] - want[n]) < 1e-6 for n in want):
            break
        time.sleep(0.2)
    return got


@pytest.mark.parametrize("robot", [TELEBOT, POPPY], ids=["telebot", "poppy"])
def test_the_robot_in_the_page_moves_with_the_commands_sent_during_a_replay(tmp_path: Path, robot: Path):
    _need_browser()
    from telearm.view.browser import open_page, view_frame
    from telearm.view.live import LiveView, ViewTap, layout_for

    pipe = build_pipeline(PipelineSpec(robot=str(robot)))
    model = load_robot_model(pipe.robot)
    seq = load_recording(str(DEMO_RECORDING), None)
    checkpoints = {40: None, 170: None}  # hands up by the head, then arms down (frames of the take)
    seen: dict[int, dict[str, np.ndarray]] = {}

    class Sink:
        def write(self, data: bytes) -> None:
            pass

    layout = layout_for(pipe.vectorizer.channels, tuple(pipe.map.ids), str(robot))
    with LiveView(layout) as view, open_page(view.url) as page:
        frame = view_frame(page, PATIENCE_S)
        tap = ViewTap(view)
        count = [0]
        # The replay's clock stops while the page is read, so the replay goes on at its pace afterwards
        # instead of catching up in a burst that would fill the view's pipe (and drop the next checkpoint).
        paused = [0.0]

        def clock() -> float:
            return time.monotonic() - paused[0]

        def on_frame(r, _s):
            dropped = view.counts.dropped
            tap.on_frame(r)
            # A checkpoint is the first frame from its index on that the view took: a view process slowed
            # down by a loaded machine may drop some (by design), and a dropped frame never reaches the page.
            due = [k for k, v in checkpoints.items() if v is None and k <= count[0]]
            if due and view.counts.dropped == dropped:  # the replay waits here while the page is read
                checkpoints[due[0]] = r.servo.copy()
                t0 = time.monotonic()
                seen[due[0]] = _wait_for_pose(frame, model, r.servo)
                if due[0] == 170:
                    page.screenshot(path=str(tmp_path / f"view-{robot.stem}.png"))
                paused[0] += time.monotonic() - t0
            count[0] += 1

        run_live(pipe, tap.frames(replay(seq, speed=4.0, clock=clock)), Sink(), on_frame)
        assert view.counts.sent + view.counts.dropped == len(seq) and view.counts.sent >= len(seq) // 2

    for k, servo in checkpoints.items():
        assert servo is not None
        want = marker_positions(model, servo)
        assert set(seen[k]) == set(want), f"frame {k}: markers missing from the page"
        for name, p in want.items():
            np.testing.assert_allclose(seen[k][name], p, atol=1e-6, err_msg=f"frame {k}: {name}")
    # the two checkpoints are different poses, and the page showed both
    moved = np.linalg.norm(seen[40]["/robot/right/wrist"] - seen[170]["/robot/right/wrist"])
    assert moved > 0.05
    assert (tmp_path / f"view-{robot.stem}.png").stat().st_size > 10_000


def test_the_scrubber_steps_a_recorded_session_frame_by_frame(tmp_path: Path):
    _need_browser()
    from telearm.cli import main
    from telearm.view.browser import open_page, view_frame
    from telearm.view.session import SessionView

    session = tmp_path / "take.mcap"
    assert main(["replay", str(DEMO_RECORDING), "--speed", "0", "--out", str(session), "--quiet"]) == 0
    model = load_robot_model(TELEBOT)
    with SessionView(session, TELEBOT) as view, open_page(view.url) as page:
        frame = view_frame(page, PATIENCE_S)
        first = _wait_for_pose(frame, model, view.frames[0].servo)
        slider = frame.get_by_role("slider").first
        slider.focus()
        slider.press("End")  # the scrubber to the last frame, as a user would with the keyboard
        last = len(view.frames) - 1
        frame.get_by_text(f"frame {last} of {last}").wait_for(timeout=PATIENCE_S * 1e3)
        end = _wait_for_pose(frame, model, view.frames[last].servo)
        for _ in range(3):
            slider.press("ArrowLeft")
        frame.get_by_text(f"frame {last - 3} of {last}").wait_for(timeout=PATIENCE_S * 1e3)
        back = _wait_for_pose(frame, model, view.frames[last - 3].servo)
        page.screenshot(path=str(tmp_path / "scrubber.png"))
    for got, k in ((first, 0), (end, last), (back, last - 3)):
        want = marker_positions(model, view.frames[k].servo)
        for name, p in want.items():
            np.testing.assert_allclose(got[name], p, atol=1e-6, err_msg=f"frame {k}: {name}")

"""A recorded session (MCAP) in the view, with a scrubber to step through it frame by frame.

Each frame shows the skeleton as recorded, the robot posed by the commands the session sent at that time, and
the raw vs filtered plots up to it. Runs in the calling process: nothing real-time shares it.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

import numpy as np

from telearm.kinematics import load_robot_model
from telearm.pipeline import IDLE
from telearm.sources.mcap_io import Session, read_session
from telearm.view.frame import ViewFrame, ViewLayout
from telearm.view.page import CameraOffer, PageServer


def session_frames(session: Session, robot_servo_ids: tuple[int, ...]) -> tuple[ViewLayout, list[ViewFrame]]:
    """The session's frames for the view: angles and commands matched to each skeleton by time."""
    seq = session.skeletons
    n = len(seq)
    channels = session.raw.channels if session.raw is not None else ()
    k, s = len(channels), len(robot_servo_ids)

    def at(times: np.ndarray, t: float) -> int:  # the last entry at or before t, or -1
        return int(np.searchsorted(times, t + 1e-9, side="right")) - 1

    column = {sid: i for i, sid in enumerate(robot_servo_ids)}
    cmd_t = np.array([c.timestamp for c in session.commands])
    frames = []
    servo = np.full(s, np.nan)
    states: tuple[str, ...] = (IDLE,) * s
    for i in range(n):
        t = float(seq.timestamps[i])
        raw = filt = np.full(k, np.nan)
        if session.raw is not None and (j := at(session.raw.timestamps, t)) >= 0:
            raw = session.raw.values[j]
        if session.filtered is not None and (j := at(session.filtered.timestamps, t)) >= 0:
            filt = session.filtered.values[j]
        if len(cmd_t) and (j := at(cmd_t, t)) >= 0 and abs(cmd_t[j] - t) < 1e-6:
            c = session.commands[j]
            servo = servo.copy()
            for cmd in c.commands:
                if cmd.servo_id in column:
                    servo[column[cmd.servo_id]] = cmd.angle
            if len(c.states) == s:
                states = c.states
        frames.append(ViewFrame(t, seq.positions[i], seq.confidence[i], raw, filt, servo, states))
    layout = ViewLayout(seq.joint_set.name, channels, robot_servo_ids, "")
    return layout, frames


class SessionView:
    """A session on a viser server with a frame scrubber, and the page that shows it."""

    def __init__(
        self, path: str | Path, robot_file: str | Path, *, port: int = 0, camera: CameraOffer | None = None
    ) -> None:
        from telearm.view.scene import Scene, make_server

        self.path = Path(path)
        model = load_robot_model(robot_file)
        assert model.robot is not None
        ids = tuple(int(sp.id) for sp in model.robot.servos)
        layout, self.frames = session_frames(read_session(self.path), ids)
        self.layout = ViewLayout(layout.joint_set, layout.channels, ids, str(robot_file))
        if not self.frames:
            raise ValueError(f"{self.path}: no frames")
        self.server = make_server(0)
        self.scene = Scene(self.server, self.layout, model)
        gui = self.server.gui
        self.slider = gui.add_slider("frame", min=0, max=len(self.frames) - 1, step=1, initial_value=0, order=-2)
        self.playing = gui.add_checkbox("play", initial_value=False, order=-1)
        self.slider.on_update(lambda _event: self.show(int(self.slider.value)))
        self._stop = threading.Event()
        self._player = threading.Thread(target=self._play, name="telearm-view-play", daemon=True)
        self._player.start()
        self.show(0)
        self.page = PageServer(f"http://127.0.0.1:{self.server.get_port()}/", title=self.path.name, port=port,
                               camera=camera)  # fmt: skip
        self.url = self.page.url

    def show(self, i: int) -> None:
        """Draw frame ``i`` and the plots of the seconds before it."""
        i = min(max(i, 0), len(self.frames) - 1)
        f = self.frames[i]
        t = np.array([x.t for x in self.frames[: i + 1]])
        raw = np.array([x.raw for x in self.frames[: i + 1]])
        filt = np.array([x.filtered for x in self.frames[: i + 1]])
        self.scene.plots.set_history(t, raw, filt)
        self.scene.plots.redraw()
        self.scene.show(f, f" · frame {i} of {len(self.frames) - 1}")

    def _play(self) -> None:
        """While 'play' is ticked, step the scrubber with the recording's own timing."""
        while not self._stop.is_set():
            if not self.playing.value:
                self._stop.wait(0.1)
                continue
            i = int(self.slider.value)
            if i >= len(self.frames) - 1:
                self.playing.value = False
                continue
            dt = self.frames[i + 1].t - self.frames[i].t
            self._stop.wait(min(max(dt, 0.0), 1.0))
            self.slider.value = i + 1  # its on_update draws the frame

    def close(self) -> None:
        self._stop.set()
        self._player.join(timeout=2.0)
        self.page.close()
        self.server.stop()

    def __enter__(self) -> SessionView:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def serve_session(view: SessionView, stop: threading.Event | None = None) -> None:
    """Keep the session view up until ``stop`` is set (or Ctrl-C)."""
    stop = stop or threading.Event()
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass

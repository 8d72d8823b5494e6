"""The live view of a running pipeline: a view process, the page, and the loop's side of the hand-off.

``LiveView.publish`` is what the loop calls once per frame: it turns the frame into one record and hands it
to the view without waiting (:mod:`telearm.view.handoff`). Skeletons are put on the canonical joints so the
view is told one layout at start, whatever the source turns out to send.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import select
import subprocess
import sys
from collections.abc import Iterable, Iterator

import numpy as np

from telearm.errors import ExtraMissingError, TelearmError
from telearm.pipeline import FrameResult
from telearm.skeleton import CANONICAL, Skeleton
from telearm.view.frame import CanonicalRecords, ViewLayout
from telearm.view.handoff import FrameSender, HandoffCounts
from telearm.view.page import CameraOffer, PageServer

#: How long the view process may take to come up (importing viser and loading meshes on a busy machine).
START_TIMEOUT_S = 120.0
VIEW_HINT = "the live view needs the 'view' extra: pip install 'telearm[view]'"


class ViewError(TelearmError, RuntimeError):
    """The live view could not be started."""


def layout_for(channels: tuple[str, ...], servo_ids: tuple[int, ...], robot_file: str) -> ViewLayout:
    """The layout of a live run's records (canonical joints)."""
    return ViewLayout(CANONICAL.name, tuple(channels), tuple(int(i) for i in servo_ids), str(robot_file))


def require_view_extra() -> None:
    for module in ("viser", "yourdfpy"):
        if importlib.util.find_spec(module) is None:
            raise ExtraMissingError(f"{VIEW_HINT} (no module named {module!r})")


class LiveView:
    """A view process and the page that shows it; ``publish`` hands it frames, ``close`` ends both."""

    def __init__(
        self, layout: ViewLayout, *, port: int = 0, camera: CameraOffer | None = None, title: str = "live view"
    ) -> None:
        require_view_extra()
        self.layout = layout
        self._records = CanonicalRecords(layout)
        n = len(layout.joints)
        self._no_skeleton = Skeleton(0.0, np.full((n, 3), np.nan), np.zeros(n), layout.joints)
        read_fd, write_fd = os.pipe()
        ready_r, ready_w = os.pipe()
        cmd = [sys.executable, "-m", "telearm.view.process", "--fd", str(read_fd), "--ready-fd", str(ready_w),
               "--layout", layout.to_json()]  # fmt: skip
        try:
            self.process = subprocess.Popen(
                cmd, pass_fds=(read_fd, ready_w), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL
            )
        finally:
            os.close(read_fd)
            os.close(ready_w)
        try:
            view_port = self._wait_ready(ready_r)
        except BaseException:
            os.close(write_fd)
            self._stop_process()
            raise
        finally:
            os.close(ready_r)
        self.sender = FrameSender(write_fd, layout)
        self.page = PageServer(f"http://127.0.0.1:{view_port}/", title=title, port=port, camera=camera)
        self.url = self.page.url

    def _wait_ready(self, fd: int) -> int:
        readable, _, _ = select.select([fd], [], [], START_TIMEOUT_S)
        line = os.read(fd, 64).decode().strip() if readable else ""
        if not line.isdigit():
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout=5.0 if readable else 0.0)
            code = self.process.poll()
            why = f"it exited with status {code}" if code is not None else f"no answer in {START_TIMEOUT_S:.0f} s"
            raise ViewError(f"the live view did not start: {why} (its errors are above)")
        return int(line)

    @property
    def counts(self) -> HandoffCounts:
        return self.sender.counts

    def publish(self, skeleton: Skeleton, result: FrameResult) -> bool:
        """Hand one frame to the view; never waits. False when the view could not take it (counted)."""
        return self.sender.send(self._records.fill(skeleton, result))

    def publish_values(self, skeleton: Skeleton, t: float, servo: np.ndarray, states: tuple[str, ...]) -> bool:
        """``publish`` for a layout without channels (the operator station: a skeleton and the servo angles
        the robot reports)."""
        empty = np.zeros(0)
        return self.sender.send(self._records.fill_values(skeleton, t, empty, empty, servo, states))

    def publish_sent(self, t: float, servo: np.ndarray, states: tuple[str, ...]) -> bool:
        """``publish`` for the robot station: the servo angles it sent and their states, no skeleton (the
        operator's is not on the robot's side). Its signature is the station's ``on_sent`` hook."""
        empty = np.zeros(0)
        return self.sender.send(self._records.fill_values(self._no_skeleton, t, empty, empty, servo, states))

    def _stop_process(self) -> None:
        try:
            self.process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            self.process.terminate()
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()

    def close(self) -> None:
        """End the view: closing the pipe tells the view process to stop."""
        self.sender.close()
        self._stop_process()
        self.page.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ViewTap:
    """Between a frame source and the loop: remembers each skeleton so the loop's ``on_frame`` can hand it,
    with what the pipeline made of it, to the view."""

    def __init__(self, view: LiveView | None) -> None:
        self.view = view
        self.last: Skeleton | None = None

    def frames(self, frames: Iterable[Skeleton]) -> Iterator[Skeleton]:
        for sk in frames:
            self.last = sk
            yield sk

    def on_frame(self, result: FrameResult) -> None:
        if self.view is not None and self.last is not None:
            self.view.publish(self.last, result)


@contextlib.contextmanager
def optional_view(
    enabled: bool,
    layout: ViewLayout,
    *,
    port: int = 0,
    camera: CameraOffer | None = None,
    title: str = "live view",
) -> Iterator[LiveView | None]:
    """A live view when ``enabled`` (its URL printed), else None."""
    if not enabled:
        yield None
        return
    view = LiveView(layout, port=port, camera=camera, title=title)
    print(f"telearm: live view at {view.url}", flush=True)
    try:
        yield view
    finally:
        view.close()

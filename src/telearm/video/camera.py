"""The robot's camera as a WebRTC track: a video file, a webcam or a test pattern, each frame stamped.

Files and webcams are read by aiortc's ``MediaPlayer`` (FFmpeg through PyAV, paced to real time, a file
looped); the pattern is drawn here, for tests and benches with no camera. Every frame is scaled to fit
``box`` (software VP8 on a small machine) and gets its counter and capture time drawn into the picture
(:mod:`telearm.video.stamp`) at the moment the track hands it on, which is where capture ends for the
sender.

Specs: ``pattern`` or ``pattern:WxH@FPS``, ``video:PATH`` (looped), ``webcam:N`` (``/dev/videoN``, V4L2).
"""

from __future__ import annotations

import asyncio
import fractions
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from telearm.errors import ParameterError, SourceError, SourceNotFoundError
from telearm.video import stamp
from telearm.video.extra import require

CLOCK_RATE = 90_000  # RTP's video clock
TIME_BASE = fractions.Fraction(1, CLOCK_RATE)
CAMERA_SPECS = "pattern[:WxH@FPS], video:PATH, webcam:N"


@dataclass(frozen=True)
class CameraSpec:
    kind: str  # "pattern", "video" or "webcam"
    target: str = ""  # the file, or the device
    width: int = 640
    height: int = 480
    fps: float = 30.0


def parse_camera(spec: str) -> CameraSpec:
    """A :class:`CameraSpec` from the ``--camera`` text (see the module's docstring)."""
    kind, _, rest = spec.partition(":")
    if kind == "pattern":
        if not rest:
            return CameraSpec("pattern")
        m = re.fullmatch(r"(\d+)x(\d+)(?:@(\d+(?:\.\d+)?))?", rest)
        if not m:
            raise ParameterError(f"camera {spec!r}: expected pattern:WxH@FPS, e.g. pattern:640x480@30")
        w, h, fps = int(m[1]), int(m[2]), float(m[3] or 30)
        sh, sw = stamp.size()
        if not (sw <= w <= 4096 and sh <= h <= 4096 and w % 2 == 0 and h % 2 == 0 and 0 < fps <= 120):
            raise ParameterError(
                f"camera {spec!r}: even width {sw}..4096, even height {sh}..4096 and 0 < fps <= 120"
            )
        return CameraSpec("pattern", "", w, h, fps)
    if kind == "video" and rest:
        if not Path(rest).is_file():
            raise SourceNotFoundError(f"camera {spec!r}: no such video file")
        return CameraSpec("video", rest)
    if kind == "webcam" and rest.isdigit():
        return CameraSpec("webcam", f"/dev/video{rest}")
    raise ParameterError(f"camera {spec!r}: expected one of {CAMERA_SPECS}")


def fit(width: int, height: int, box: tuple[int, int]) -> tuple[int, int]:
    """``width`` x ``height`` scaled down (never up) to fit ``box``, both even, aspect kept."""
    s = min(1.0, box[0] / width, box[1] / height)
    return max(2, int(width * s) // 2 * 2), max(2, int(height * s) // 2 * 2)


def pattern_luma(width: int, height: int, n: int) -> np.ndarray:
    """A moving test picture: diagonal bands drifting right and a bar sweeping down, frame ``n``."""
    x = np.arange(width, dtype=np.int32)[None, :]
    y = np.arange(height, dtype=np.int32)[:, None]
    luma = ((x + y // 2 - 6 * n) % 160 + 48).astype(np.uint8)
    bar = (4 * n) % height
    luma[bar : bar + max(2, height // 30)] = 235
    return luma


def _make_track() -> type:
    aiortc = require()
    av = require("av")

    class StampedCamera(aiortc.MediaStreamTrack):  # type: ignore[misc,name-defined]
        """Frames of ``source`` (or the pattern when None), fitted into ``box`` and stamped."""

        kind = "video"

        def __init__(
            self, spec: CameraSpec, source: Any, box: tuple[int, int], clock_ns: Callable[[], int] = time.time_ns
        ) -> None:
            super().__init__()
            self.spec = spec
            self.source = source
            self.box = box
            self.clock_ns = clock_ns
            self.count = 0
            self._start = 0.0

        async def _pattern(self) -> Any:
            spec = self.spec
            if self.count == 0:
                self._start = time.monotonic()
            else:
                wait = self._start + self.count / spec.fps - time.monotonic()
                if wait > 0:
                    await asyncio.sleep(wait)
            yuv = np.full((spec.height * 3 // 2, spec.width), 128, dtype=np.uint8)
            yuv[: spec.height] = pattern_luma(spec.width, spec.height, self.count)
            frame = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
            frame.pts = round(self.count * CLOCK_RATE / spec.fps)
            frame.time_base = TIME_BASE
            return frame

        async def recv(self) -> Any:
            if self.readyState != "live":
                raise aiortc.mediastreams.MediaStreamError
            frame = await (self._pattern() if self.source is None else self.source.recv())
            w, h = fit(frame.width, frame.height, self.box)
            yuv = frame.to_ndarray(format="yuv420p", width=w, height=h)
            captured_us = self.clock_ns() // 1000
            stamp.draw(yuv[:h], stamp.Stamp(self.count, captured_us))
            out = av.VideoFrame.from_ndarray(yuv, format="yuv420p")
            out.pts, out.time_base = frame.pts, frame.time_base
            self.count += 1
            return out

        def stop(self) -> None:
            super().stop()
            if self.source is not None:
                self.source.stop()

    return StampedCamera


def open_camera(spec: CameraSpec, box: tuple[int, int] = (640, 480)) -> Any:
    """The stamped camera track of ``spec`` (an ``aiortc.MediaStreamTrack``); stop() it when done."""
    sh, sw = stamp.size()
    if box[0] < sw or box[1] < sh:
        raise ParameterError(f"camera size {box[0]}x{box[1]}: at least {sw}x{sh} (the frame stamp)")
    track_type = _make_track()
    if spec.kind == "pattern":
        return track_type(spec, None, box)
    media = require("aiortc.contrib.media")
    av = require("av")
    try:
        if spec.kind == "video":
            player = media.MediaPlayer(spec.target, loop=True)
        else:
            player = media.MediaPlayer(spec.target, format="v4l2")
    except (av.FFmpegError, OSError) as e:
        raise SourceError(f"camera {spec.kind}:{spec.target}: cannot open: {e}") from None
    if player.video is None:
        raise SourceError(f"camera {spec.kind}:{spec.target}: has no video stream")
    return track_type(spec, player.video, box)

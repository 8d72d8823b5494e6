"""The operator station's camera receiver: offers WebRTC to the robot, decodes its track, feeds sinks.

It runs its own asyncio loop on its own thread (the operator's arm frames never wait for it). It sends a
receive-only offer over the stations' Zenoh session and waits for the robot's answer; with no answer, no
first frame, or no frame for ``stall_s``, it closes that connection and offers again, so a robot station
that starts later or restarts is picked up by itself. Each decoded frame goes to every sink as a
:class:`ReceivedFrame` with its arrival time and the stamp read from its picture; sinks run on the
receiver's loop and must be quick (keep a reference, write a line).
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Callable, Coroutine, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from telearm.net.messages import MessageError, new_id
from telearm.video import ice, stamp
from telearm.video.extra import require
from telearm.video.loop_thread import LoopThread
from telearm.video.signalling import (
    Answer,
    Offer,
    answer_key,
    decode_answer,
    encode_offer,
    offer_key,
    signal_publisher,
)


@dataclass(frozen=True)
class ReceivedFrame:
    image: Any  # av.VideoFrame, yuv420p
    index: int  # frames received before this one, over every connection of this receiver
    arrived_ns: int  # operator's wall clock when the frame came out of the decoder
    stamp: stamp.Stamp | None  # read from the picture; None when there is none or it was misread

    @property
    def capture_ns(self) -> int | None:
        """The robot's wall clock when the frame was captured (from its stamp)."""
        if self.stamp is None:
            return None
        return stamp.unwrap_us(self.stamp.capture_us, self.arrived_ns // 1000) * 1000

    @property
    def latency_ms(self) -> float | None:
        """Glass to glass: decoded here minus captured there (meaningful with one clock, or NTP)."""
        c = self.capture_ns
        return None if c is None else (self.arrived_ns - c) / 1e6


FrameSink = Callable[[ReceivedFrame], None]
T = TypeVar("T")


def luma(image: Any) -> np.ndarray:
    """The luma plane of a decoded frame as an ``(H, W)`` array (no copy for yuv420p)."""
    if image.format.name not in ("yuv420p", "yuvj420p"):
        image = image.reformat(format="yuv420p")
    plane = image.planes[0]
    return np.frombuffer(memoryview(plane), np.uint8).reshape(image.height, plane.line_size)[:, : image.width]


class VideoReceiver:
    """Receives the camera of robot ``name`` over ``session`` and hands every frame to ``sinks``."""

    def __init__(
        self,
        session: Any,
        name: str,
        sinks: Sequence[FrameSink],
        log: Callable[[str], None] = print,
        answer_timeout_s: float = 5.0,
        stall_s: float = 5.0,
        ice_servers: tuple[str, ...] = (),
    ) -> None:
        self._aiortc = require()
        self.name = name
        self.sinks = list(sinks)
        self.log = log
        self.answer_timeout_s = answer_timeout_s
        self.stall_s = stall_s
        self.ice_servers = ice_servers
        self.session_id = new_id()
        self.frames = 0
        self.stamped = 0
        self.offers = 0
        self.bad_answers = 0
        self.connected = threading.Event()  # set while frames are arriving
        self._answer: asyncio.Future[Answer] | None = None
        self._pub = signal_publisher(session, offer_key(name))
        self._sub = session.declare_subscriber(answer_key(name), self._on_answer)
        self._runner = LoopThread()
        self._loop = self._runner.loop
        self._task: asyncio.Task[None] | None = None
        self._closing = False
        self._at_close: list[Callable[[], Coroutine[Any, Any, None]]] = []

    def call(self, coro: Coroutine[Any, Any, T], timeout: float = 10.0) -> T:
        """Run ``coro`` on the receiver's loop (where its connections live) and wait for its result."""
        return self._runner.call(coro, timeout)

    def at_close(self, closer: Callable[[], Coroutine[Any, Any, None]]) -> None:
        """Await ``closer()`` on the receiver's loop when it closes (e.g. to close connections made on it)."""
        self._at_close.append(closer)

    def start(self) -> VideoReceiver:
        """Start asking the robot for its camera (in the background)."""
        self._task = self._runner.call(self._spawn())
        return self

    async def _spawn(self) -> asyncio.Task[None]:
        return asyncio.get_running_loop().create_task(self._run())

    # -- Zenoh's thread --------------------------------------------------------------------------------

    def _on_answer(self, sample: Any) -> None:
        try:
            answer = decode_answer(sample.payload.to_bytes())
        except MessageError:
            self.bad_answers += 1
            return
        if answer.session != self.session_id:
            return  # another operator's
        with contextlib.suppress(RuntimeError):
            self._loop.call_soon_threadsafe(self._deliver_answer, answer)

    def _deliver_answer(self, answer: Answer) -> None:
        fut = self._answer
        if fut is not None and not fut.done() and answer.offer == self.offers:
            fut.set_result(answer)

    # -- the receiver's loop ---------------------------------------------------------------------------

    async def _run(self) -> None:
        said = ""
        while not self._closing:
            try:
                await self._connect_once()
            except asyncio.CancelledError:
                raise
            except Exception as e:  # no robot yet, a refused offer, a stall: offer again
                self.connected.clear()
                if not self._closing:
                    if str(e) != said:  # once per kind of trouble, not once per retry
                        self.log(f"operator: video: {e}; asking again")
                        said = str(e)
                    await asyncio.sleep(1.0)

    async def _connect_once(self) -> None:
        aiortc = self._aiortc
        pc = aiortc.RTCPeerConnection(ice.configuration(self.ice_servers))
        try:
            track_fut: asyncio.Future[Any] = self._loop.create_future()

            @pc.on("track")  # type: ignore[untyped-decorator]
            def on_track(track: Any) -> None:
                if track.kind == "video" and not track_fut.done():
                    track_fut.set_result(track)

            pc.addTransceiver("video", direction="recvonly")
            await pc.setLocalDescription(await pc.createOffer())
            self.offers += 1
            self._answer = self._loop.create_future()
            self._pub.put(encode_offer(Offer(self.session_id, self.offers, pc.localDescription.sdp)))
            try:
                answer = await asyncio.wait_for(self._answer, self.answer_timeout_s)
            except TimeoutError:
                wait = self.answer_timeout_s
                raise TimeoutError(f"no answer from robot {self.name!r} within {wait} s") from None
            if answer.error:
                raise ConnectionError(f"robot {self.name!r}: {answer.error}")
            await pc.setRemoteDescription(aiortc.RTCSessionDescription(sdp=answer.sdp, type="answer"))
            track = await asyncio.wait_for(track_fut, self.answer_timeout_s)
            await self._receive(track)
        finally:
            self.connected.clear()
            await pc.close()

    async def _receive(self, track: Any) -> None:
        first = True
        while not self._closing:
            try:
                image = await asyncio.wait_for(track.recv(), self.stall_s if not first else 3 * self.stall_s)
            except TimeoutError:
                raise TimeoutError(f"no video frame for {self.stall_s} s") from None
            except self._aiortc.mediastreams.MediaStreamError:
                raise ConnectionError("the robot ended the video") from None
            arrived = time.time_ns()
            if first:
                self.log(f"operator: video from robot {self.name} ({image.width}x{image.height})")
                first = False
            self.connected.set()
            got = stamp.read(luma(image))
            frame = ReceivedFrame(image, self.frames, arrived, got)
            self.frames += 1
            self.stamped += got is not None
            for sink in self.sinks:
                sink(frame)

    def close(self) -> None:
        """Stop receiving, close the connection, end the loop."""
        self._closing = True
        with contextlib.suppress(Exception):
            self._sub.undeclare()
        self._runner.stop(self._stop())
        with contextlib.suppress(Exception):
            self._pub.undeclare()

    async def _stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            await asyncio.gather(self._task, return_exceptions=True)
        for closer in self._at_close:
            await closer()

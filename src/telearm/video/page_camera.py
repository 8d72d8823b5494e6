"""The robot's camera for the operator's web page: a WebRTC answer to the page's own offer.

The operator station already decodes the robot's track (:class:`~telearm.video.receiver.VideoReceiver`);
a page in a browser gets those frames over a second, local WebRTC connection: the page POSTs its offer,
:meth:`PageCamera.answer` returns the answer, and the newest decoded frame is what is sent (one frame
kept, never a queue), re-encoded by aiortc on the receiver's loop. A browser's mDNS candidate names are
dropped (see :func:`without_mdns_candidates`). It never holds up the frames to the
receiver's other sinks, and a closed page only closes its own connection.
"""

from __future__ import annotations

import asyncio
from typing import Any

from telearm.video import ice
from telearm.video.extra import require
from telearm.video.receiver import ReceivedFrame, VideoReceiver

MAX_PAGES = 4


def _frame_track_type() -> type:
    aiortc = require()

    class NewestFrameTrack(aiortc.MediaStreamTrack):  # type: ignore[misc,name-defined]
        """Hands on the newest frame pushed to it; older ones not yet taken are dropped."""

        kind = "video"

        def __init__(self) -> None:
            super().__init__()
            self.queue: asyncio.Queue[Any] = asyncio.Queue(maxsize=1)

        def push(self, image: Any) -> None:
            if self.queue.full():
                self.queue.get_nowait()
            self.queue.put_nowait(image)

        async def recv(self) -> Any:
            if self.readyState != "live":
                raise aiortc.mediastreams.MediaStreamError
            return await self.queue.get()

    return NewestFrameTrack


def without_mdns_candidates(sdp: str) -> str:
    """``sdp`` without candidates named ``*.local``: resolving one would be a multicast query on the LAN.
    The browser's connectivity checks still reach the answer's own candidates, and ICE learns the
    browser's address from them (a peer-reflexive candidate)."""
    lines = sdp.split("\r\n")
    kept = [ln for ln in lines if not (ln.startswith("a=candidate:") and ".local " in ln)]
    return "\r\n".join(kept)


class PageCamera:
    """Answers a page's offer with ``receiver``'s frames (before or after ``receiver.start()``)."""

    def __init__(self, receiver: VideoReceiver) -> None:
        self._aiortc = require()
        self._receiver = receiver
        self._track: Any = receiver.call(self._make_track())
        self._relay = require("aiortc.contrib.media").MediaRelay()
        self._pages: list[Any] = []
        receiver.sinks.append(self._push)
        receiver.at_close(self._close)

    async def _close(self) -> None:
        pages, self._pages = self._pages, []
        for pc in pages:
            await pc.close()
        self._track.stop()

    async def _make_track(self) -> Any:
        return _frame_track_type()()

    def _push(self, frame: ReceivedFrame) -> None:  # on the receiver's loop, as every sink
        self._track.push(frame.image)

    def answer(self, offer: dict[str, str], timeout: float = 10.0) -> dict[str, str]:
        """The answer (``{"sdp", "type": "answer"}``) to a page's ``{"sdp", "type": "offer"}``; from any thread
        but the receiver's loop. A malformed offer is a ValueError."""
        if not isinstance(offer, dict) or offer.get("type") != "offer" or not isinstance(offer.get("sdp"), str):
            raise ValueError('expected {"sdp": "...", "type": "offer"}')
        answer: dict[str, str] = self._receiver.call(self._answer(offer["sdp"]), timeout)
        return answer

    async def _answer(self, sdp: str) -> dict[str, str]:
        aiortc = self._aiortc
        sdp = without_mdns_candidates(sdp)
        while len(self._pages) >= MAX_PAGES:
            await self._pages.pop(0).close()
        pc = aiortc.RTCPeerConnection(ice.configuration())
        try:
            await pc.setRemoteDescription(aiortc.RTCSessionDescription(sdp=sdp, type="offer"))
            pc.addTrack(self._relay.subscribe(self._track, buffered=False))
            await pc.setLocalDescription(await pc.createAnswer())
        except Exception as e:
            await pc.close()
            raise ValueError(f"the page's offer: {e}") from None
        self._pages.append(pc)

        @pc.on("connectionstatechange")  # type: ignore[untyped-decorator]
        async def on_state() -> None:
            if pc.connectionState in ("failed", "closed") and pc in self._pages:
                self._pages.remove(pc)
                await pc.close()

        return {"sdp": pc.localDescription.sdp, "type": pc.localDescription.type}

    @property
    def pages(self) -> int:
        return len(self._pages)

"""The robot station's camera server: answers an operator's WebRTC offer with the camera's track.

It runs its own asyncio loop on its own thread, so nothing it does (ICE, DTLS, encoding, RTP) runs on
the threads that carry arm frames to the servos; it only meets them in Zenoh, where its signalling has a
lower priority than the arm frames. One peer connection per operator session: a new offer from a session
replaces that session's connection, and at most ``max_peers`` operators watch at once (the oldest is
closed for a new one). The camera is opened once and shared by every peer through aiortc's
``MediaRelay``, newest frame only, so a slow peer never makes the camera queue frames.
"""

from __future__ import annotations

import contextlib
from collections import Counter
from collections.abc import Callable
from typing import Any

from telearm.net.messages import MessageError
from telearm.video import ice
from telearm.video.extra import require
from telearm.video.loop_thread import LoopThread
from telearm.video.signalling import (
    Answer,
    Offer,
    answer_key,
    decode_offer,
    encode_answer,
    offer_key,
    signal_publisher,
)


class VideoServer:
    """Serves ``camera`` (a track, made on the server's loop by ``open_camera``) to operators of ``name``."""

    def __init__(
        self,
        session: Any,
        name: str,
        boot: str,
        open_camera: Callable[[], Any],
        log: Callable[[str], None] = print,
        max_peers: int = 2,
        ice_servers: tuple[str, ...] = (),
    ) -> None:
        self._aiortc = require()
        self._media = require("aiortc.contrib.media")
        self.name = name
        self.boot = boot
        self.log = log
        self.max_peers = max_peers
        self.ice_servers = ice_servers
        self.refused: Counter[str] = Counter()
        self.answered = 0
        self._peers: dict[str, Any] = {}  # operator session -> RTCPeerConnection, oldest first
        self._runner = LoopThread()
        try:
            self.camera = self._runner.call(self._open(open_camera))
        except BaseException:
            self._runner.stop()
            raise
        self._relay = self._media.MediaRelay()
        self._pub = signal_publisher(session, answer_key(name))
        self._sub = session.declare_subscriber(offer_key(name), self._on_offer)

    async def _open(self, open_camera: Callable[[], Any]) -> Any:
        return open_camera()

    # -- Zenoh's thread --------------------------------------------------------------------------------

    def _on_offer(self, sample: Any) -> None:
        try:
            offer = decode_offer(sample.payload.to_bytes())
        except MessageError as e:
            self.refused[e.reason] += 1
            return
        self._runner.submit(self._answer(offer))

    # -- the server's loop -----------------------------------------------------------------------------

    async def _answer(self, offer: Offer) -> None:
        aiortc = self._aiortc
        old = self._peers.pop(offer.session, None)
        if old is not None:
            await old.close()
        while len(self._peers) >= self.max_peers:
            session, oldest = next(iter(self._peers.items()))
            del self._peers[session]
            self.log(f"robot {self.name}: video to operator {session[:8]} closed for a newer one")
            await oldest.close()
        pc = aiortc.RTCPeerConnection(ice.configuration(self.ice_servers))
        try:
            await pc.setRemoteDescription(aiortc.RTCSessionDescription(sdp=offer.sdp, type="offer"))
            pc.addTrack(self._relay.subscribe(self.camera, buffered=False))
            await pc.setLocalDescription(await pc.createAnswer())
        except Exception as e:  # a bad offer costs its sender an error answer, never the station
            self.refused["bad_offer"] += 1
            await pc.close()
            self._publish(Answer(offer.session, offer.offer, self.boot, "", f"offer refused: {e}"))
            return
        self._peers[offer.session] = pc

        @pc.on("connectionstatechange")  # type: ignore[untyped-decorator]
        async def on_state() -> None:
            ours = offer.session in self._peers and self._peers[offer.session] is pc
            if pc.connectionState in ("failed", "closed") and ours:
                del self._peers[offer.session]
                await pc.close()

        self.answered += 1
        self._publish(Answer(offer.session, offer.offer, self.boot, pc.localDescription.sdp))
        self.log(f"robot {self.name}: video to operator {offer.session[:8]}")

    def _publish(self, answer: Answer) -> None:
        try:
            self._pub.put(encode_answer(answer))
        except Exception as e:  # a network hiccup: the operator asks again
            self.refused["answer_failed"] += 1
            self.log(f"robot {self.name}: video answer not sent: {e}")

    @property
    def peers(self) -> int:
        return len(self._peers)

    async def _close_all(self) -> None:
        peers, self._peers = list(self._peers.values()), {}
        for pc in peers:
            await pc.close()
        self.camera.stop()

    def close(self) -> None:
        """Stop answering, close every peer and the camera, end the loop."""
        with contextlib.suppress(Exception):
            self._sub.undeclare()
        self._runner.stop(self._close_all())
        with contextlib.suppress(Exception):
            self._pub.undeclare()

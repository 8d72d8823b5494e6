"""The operator's web page gets the robot's camera: robot camera server -> Zenoh -> operator receiver ->
PageCamera -> a page's own WebRTC connection (aiortc plays the browser here), all on loopback.

Also the MJPEG page the operator serves without a 3D view, over real HTTP.
"""

from __future__ import annotations

import asyncio
import io
import urllib.error
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("aiortc", reason="the camera channel needs the [video] extra (aiortc)")

import aiortc
import av

from telearm.net.rig import free_udp_port, wait_until
from telearm.net.transport import NetConfig, open_session
from telearm.video import ice, stamp
from telearm.video.camera import open_camera, parse_camera
from telearm.video.loop_thread import LoopThread
from telearm.video.page_camera import PageCamera
from telearm.video.receiver import ReceivedFrame, VideoReceiver, luma
from telearm.video.server import VideoServer
from telearm.video.signalling import Offer, answer_key, decode_answer, encode_offer, offer_key, signal_publisher
from telearm.video.sinks import CameraPage, LatestFrame


@dataclass
class Chain:
    server: VideoServer
    receiver: VideoReceiver
    got: list[ReceivedFrame]
    latest: LatestFrame
    operator: Any  # the operator's Zenoh session


@pytest.fixture
def chain(keys: Path) -> Iterator[Chain]:
    ice.use_addresses(("127.0.0.1",))
    port = free_udp_port()
    robot = open_session(NetConfig("robot", keys, (f"127.0.0.1:{port}",)))
    operator = open_session(NetConfig("operator", keys, (), (f"127.0.0.1:{port}",)))
    camera = parse_camera("pattern:320x240@30")
    server = VideoServer(robot, "robot", "b" * 32, lambda: open_camera(camera), log=print)
    got: list[ReceivedFrame] = []
    latest = LatestFrame()
    receiver = VideoReceiver(operator, "robot", [got.append, latest], log=print)
    try:
        yield Chain(server, receiver, got, latest, operator)
    finally:
        receiver.close()
        server.close()
        operator.close()
        robot.close()
        ice.use_addresses(None)


async def _page(camera: PageCamera, frames: list[Any], n: int) -> None:
    pc = aiortc.RTCPeerConnection(ice.configuration())
    track: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
    pc.on("track", lambda t: track.done() or track.set_result(t))
    pc.addTransceiver("video", direction="recvonly")
    await pc.setLocalDescription(await pc.createOffer())
    offer = {"sdp": pc.localDescription.sdp, "type": "offer"}
    answer = await asyncio.to_thread(camera.answer, offer)  # the page server's HTTP thread
    await pc.setRemoteDescription(aiortc.RTCSessionDescription(**answer))
    t = await asyncio.wait_for(track, 20)
    while len(frames) < n:
        frames.append(await asyncio.wait_for(t.recv(), 20))
    await pc.close()


def test_a_page_gets_the_robots_camera_over_its_own_webrtc_connection(chain: Chain) -> None:
    server, receiver = chain.server, chain.receiver
    camera = PageCamera(receiver)
    receiver.start()
    with pytest.raises(ValueError, match="expected"):
        camera.answer({"sdp": "v=0", "type": "answer"})
    page_loop = LoopThread("page")
    frames: list[Any] = []
    try:
        page_loop.call(_page(camera, frames, 30), timeout=60)
    finally:
        page_loop.stop()
    counters = [s.counter for s in (stamp.read(luma(f)) for f in frames) if s is not None]
    assert len(counters) >= 25 and counters == sorted(set(counters))  # the robot's stamps, in order
    assert server.answered == 1 and receiver.frames >= 30


def test_the_operator_serves_the_camera_as_mjpeg_to_a_browser(chain: Chain) -> None:
    receiver, got, latest = chain.receiver, chain.got, chain.latest
    receiver.start()
    http = CameraPage(latest)
    try:
        assert wait_until(lambda: len(got) >= 5, 30)
        with urllib.request.urlopen(http.url + "video.mjpeg", timeout=10) as r:
            assert r.headers["Content-Type"].startswith("multipart/x-mixed-replace; boundary=")
            head = b""
            while not head.endswith(b"\r\n\r\n"):
                head += r.read(1)
            size = int(head.decode().split("Content-Length: ")[1].split("\r\n")[0])
            body = r.read(size)
        with av.open(io.BytesIO(body), format="image2pipe") as c:
            picture = next(c.decode(video=0))
        assert stamp.read(luma(picture)) is not None  # the robot's stamp survived VP8 and JPEG
        with urllib.request.urlopen(http.url + "stats.json", timeout=10) as r:
            assert b'"frames"' in r.read()
        with pytest.raises(urllib.error.HTTPError, match="404"):
            urllib.request.urlopen(http.url + "nothing", timeout=10)
    finally:
        http.close()


CHROMIUM = Path("/usr/bin/chromium")


def test_a_real_browser_plays_the_robots_camera_over_webrtc(chain: Chain, tmp_path: Path) -> None:
    """Headless Chromium opens the operator's camera page, which negotiates WebRTC with PageCamera; the
    robot's stamps are read back from screenshots of the page's <video>, in order."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="needs Playwright (the viewer's test extra)")
    if not CHROMIUM.is_file():
        pytest.skip("needs Debian's chromium at /usr/bin/chromium")
    receiver, latest = chain.receiver, chain.latest
    page_server = CameraPage(latest, camera=PageCamera(receiver))
    receiver.start()
    counters: list[int] = []
    try:
        with sync_api.sync_playwright() as p:
            # Chromium's default: its host candidates as mDNS names, which PageCamera drops (no multicast);
            # ICE learns the browser's loopback address from its checks
            browser = p.chromium.launch(executable_path=str(CHROMIUM))
            page = browser.new_page(viewport={"width": 800, "height": 600}, device_scale_factor=1)
            page.goto(page_server.url)
            page.wait_for_function(
                "() => { const v = document.getElementById('robot-camera');"
                " return v && v.readyState >= 2 && v.videoWidth === 320; }",
                timeout=60_000,
            )
            assert page.evaluate("() => window.telearmCamera.state") == "connected"
            for i in range(3):
                shot = tmp_path / f"camera-{i}.png"
                page.locator("#robot-camera").screenshot(path=str(shot))
                with av.open(str(shot)) as c:
                    picture = next(c.decode(video=0))
                s = stamp.read(luma(picture.reformat(width=320, height=240)))
                if s is not None:
                    counters.append(s.counter)
                page.wait_for_timeout(300)
            browser.close()
    finally:
        page_server.close()
    assert len(counters) >= 2 and counters == sorted(set(counters)), counters


def test_hostile_offers_are_refused_and_the_camera_keeps_serving(chain: Chain) -> None:
    server, receiver, got = chain.server, chain.receiver, chain.got
    operator = signal_publisher(chain.operator, offer_key("robot"))  # authenticated, but hostile
    answers: list[bytes] = []
    sub = chain.operator.declare_subscriber(answer_key("robot"), lambda s: answers.append(s.payload.to_bytes()))
    try:
        # Zenoh drops a put that has no known route yet: wait until each side knows the other's subscriber
        assert wait_until(lambda: operator.matching_status.matching and server._pub.matching_status.matching, 20)
        operator.put(b"not json")
        operator.put(b'{"v": 1, "kind": "video-offer", "session": "' + b"c" * 32 + b'", "offer": 1, "sdp": 5}')
        operator.put(encode_offer(Offer("d" * 32, 1, "v=0\r\nthis is no session description\r\n")))
        assert wait_until(lambda: server.refused["bad_offer"] == 1, 20), server.refused
        assert server.refused["bad_json"] == 1 and server.refused["bad_value"] == 1
        refused = [decode_answer(a) for a in answers]
        assert [(a.session, a.error.startswith("offer refused")) for a in refused] == [("d" * 32, True)]
        receiver.start()
        assert wait_until(lambda: len(got) >= 10, 30)  # a real operator still gets the camera
    finally:
        sub.undeclare()
        operator.undeclare()


def test_the_operator_asks_again_when_the_robots_camera_restarts(keys: Path) -> None:
    ice.use_addresses(("127.0.0.1",))
    port = free_udp_port()
    robot = open_session(NetConfig("robot", keys, (f"127.0.0.1:{port}",)))
    operator = open_session(NetConfig("operator", keys, (), (f"127.0.0.1:{port}",)))
    camera = parse_camera("pattern:320x240@30")
    got: list[ReceivedFrame] = []
    receiver = VideoReceiver(operator, "robot", [got.append], log=print, answer_timeout_s=2.0, stall_s=1.0)
    first = VideoServer(robot, "robot", "b" * 32, lambda: open_camera(camera), log=print)
    second = None
    try:
        receiver.start()
        assert wait_until(lambda: len(got) >= 10, 30)
        first.close()
        assert wait_until(lambda: not receiver.connected.is_set(), 30)  # it saw the old camera go
        before = len(got)
        second = VideoServer(robot, "robot", "e" * 32, lambda: open_camera(camera), log=print)
        assert wait_until(lambda: second.answered == 1 and len(got) >= before + 10, 30), receiver.offers
        restarted = [f.stamp.counter for f in got[before:] if f.stamp is not None]
        assert restarted[0] < 30 and restarted == sorted(restarted)  # the new camera counts from 0 again
        assert receiver.offers >= 2
    finally:
        receiver.close()
        if second is not None:
            second.close()
        operator.close()
        robot.close()
        ice.use_addresses(None)


def test_the_camera_page_refuses_bad_offers_with_400(chain: Chain) -> None:
    page = CameraPage(chain.latest, camera=PageCamera(chain.receiver))
    try:
        with urllib.request.urlopen(page.url + "camera", timeout=10) as r:
            assert r.read() == b'{"available": true, "webrtc": true}'
        for body, message in [
            (b"{nope", b"bad_json"),
            (b'{"sdp": "v=0", "type": "answer"}', b"expected"),
            (b'{"sdp": "v=0", "type": "offer"}', b"the page's offer"),
            (b" " * 70_000, b"at most"),
        ]:
            req = urllib.request.Request(page.url + "camera/offer", data=body, method="POST")
            with pytest.raises(urllib.error.HTTPError) as e:
                urllib.request.urlopen(req, timeout=20)
            assert e.value.code == 400 and message in e.value.read()
        assert page.camera is not None and page.camera.pages == 0  # no connection was left behind
    finally:
        page.close()

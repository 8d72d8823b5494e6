"""The operator's page: the 3D view's frame, the robot camera's slot and its offer/answer endpoint."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import pytest

from telearm.view.page import PageServer


def _get(url: str) -> tuple[int, bytes]:
    with urllib.request.urlopen(url, timeout=10) as r:
        return r.status, r.read()


def _post(url: str, body: bytes) -> tuple[int, bytes]:
    req = urllib.request.Request(url, data=body, headers={"Content-Type": "application/json"}, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


class _Camera:
    """Answers an offer the way a robot station would be asked to (the WebRTC work itself is the video
    channel's); records what it was given."""

    def __init__(self) -> None:
        self.offers: list[dict[str, str]] = []

    def answer(self, offer: dict[str, str]) -> dict[str, str]:
        self.offers.append(offer)
        return {"sdp": "v=0 answer-for:" + offer["sdp"], "type": "answer"}


def test_the_page_frames_the_view_and_has_the_camera_slot_on_loopback():
    page = PageServer("http://127.0.0.1:9/", title="a <b> test")
    try:
        assert page.url.startswith("http://127.0.0.1:")
        status, body = _get(page.url)
        text = body.decode()
        assert status == 200
        assert '<iframe id="view" title="3D view" src="http://127.0.0.1:9/">' in text
        assert '<video id="robot-camera" autoplay muted playsinline>' in text
        assert "a &lt;b&gt; test" in text  # the title is escaped
        assert json.loads(_get(page.url + "camera")[1]) == {"available": False}
        assert _post(page.url + "camera/offer", b'{"sdp": "x", "type": "offer"}')[0] == 404
        with pytest.raises(urllib.error.HTTPError):
            _get(page.url + "elsewhere")
    finally:
        page.close()


def test_an_offer_reaches_the_camera_and_its_answer_comes_back():
    camera = _Camera()
    page = PageServer("http://127.0.0.1:9/", camera=camera)
    try:
        assert json.loads(_get(page.url + "camera")[1]) == {"available": True}
        status, body = _post(page.url + "camera/offer", json.dumps({"sdp": "v=0 offer", "type": "offer"}).encode())
        assert status == 200 and json.loads(body) == {"sdp": "v=0 answer-for:v=0 offer", "type": "answer"}
        assert camera.offers == [{"sdp": "v=0 offer", "type": "offer"}]
    finally:
        page.close()


@pytest.mark.parametrize(
    ("body", "why"),
    [
        (b"not json", "camera offer refused"),
        (b'{"sdp": 3, "type": "offer"}', "expected {'sdp': str, 'type': 'offer'}"),
        (b'{"sdp": "x", "type": "answer"}', "expected {'sdp': str, 'type': 'offer'}"),
        (b'["sdp"]', "expected {'sdp': str, 'type': 'offer'}"),
    ],
)
def test_a_bad_offer_is_refused_with_a_reason_and_never_reaches_the_camera(body: bytes, why: str):
    camera = _Camera()
    page = PageServer("http://127.0.0.1:9/", camera=camera)
    try:
        status, text = _post(page.url + "camera/offer", body)
        assert status == 400 and why in text.decode()
        assert camera.offers == []
    finally:
        page.close()


def test_a_failing_camera_is_a_bad_gateway_not_a_dead_page():
    class Broken:
        def answer(self, offer: dict[str, str]) -> dict[str, str]:
            raise RuntimeError("no video device")

    page = PageServer("http://127.0.0.1:9/", camera=Broken())
    try:
        status, text = _post(page.url + "camera/offer", b'{"sdp": "x", "type": "offer"}')
        assert status == 502 and "no video device" in text.decode()
        assert _get(page.url)[0] == 200
    finally:
        page.close()

"""Where the operator's decoded camera frames go: a JSON-lines trace, and a local page for a browser.

:class:`LatestFrame` keeps only the newest frame (a sink never queues). :class:`CameraPage` serves a
minimal page at ``/`` that plays the camera over WebRTC (``POST /camera/offer``, answered by a
:class:`~telearm.video.page_camera.PageCamera`) or, without one, as ``multipart/x-mixed-replace`` JPEGs
(``/video.mjpeg``, which every browser plays in a plain ``<img>``); ``/frame.jpg`` is the newest frame and
``/stats.json`` the figures. JPEGs are encoded (PyAV's MJPEG encoder) in the HTTP server's threads, only
while someone watches.
"""

from __future__ import annotations

import fractions
import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import IO, Any

from telearm.strict_json import loads_object
from telearm.video.extra import require
from telearm.video.page_camera import PageCamera
from telearm.video.receiver import ReceivedFrame
from telearm.video.signalling import MAX_SIGNAL

BOUNDARY = "telearm-frame"
PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>telearm: the robot's camera</title>
<style>body{margin:0;background:#111;color:#ddd;font:14px sans-serif}
video,img{display:block;max-width:100%}</style>
</head><body><section id="robot-camera-panel">
<video id="robot-camera" autoplay muted playsinline></video><img id="robot-camera-mjpeg" alt="">
</section><p id="stats"></p>
<script>
// WebRTC from the operator station when it offers it (POST /camera/offer), MJPEG in an <img> otherwise.
window.telearmCamera = {state: "new", pc: null};
async function webrtc() {
  const pc = new RTCPeerConnection();
  window.telearmCamera.pc = pc;
  pc.addTransceiver("video", {direction: "recvonly"});
  pc.ontrack = (e) => {
    document.getElementById("robot-camera").srcObject = e.streams[0] || new MediaStream([e.track]);
  };
  pc.onconnectionstatechange = () => { window.telearmCamera.state = pc.connectionState; };
  await pc.setLocalDescription(await pc.createOffer());
  await new Promise((ok) => {
    if (pc.iceGatheringState === "complete") ok();
    pc.onicegatheringstatechange = () => pc.iceGatheringState === "complete" && ok();
    setTimeout(ok, 2000);
  });
  const r = await fetch("/camera/offer", {method: "POST", headers: {"Content-Type": "application/json"},
    body: JSON.stringify({sdp: pc.localDescription.sdp, type: pc.localDescription.type})});
  if (!r.ok) throw new Error(await r.text());
  await pc.setRemoteDescription(await r.json());
}
(async () => {
  const c = await (await fetch("/camera")).json();
  if (c.webrtc) {
    try { await webrtc(); return; } catch (e) { window.telearmCamera.state = "failed: " + e; }
  }
  document.getElementById("robot-camera").remove();
  document.getElementById("robot-camera-mjpeg").src = "/video.mjpeg";
  window.telearmCamera.state = "mjpeg";
})();
setInterval(async () => {
  const s = await (await fetch("/stats.json")).json();
  document.getElementById("stats").textContent =
    `frames ${s.frames}  glass-to-glass ${s.latency_ms === null ? "-" : s.latency_ms.toFixed(1)} ms`;
}, 1000);
</script></body></html>
"""


class TraceSink:
    """One JSON line per frame: its index, the stamp's counter and capture time, arrival, latency, size."""

    def __init__(self, out: IO[str]) -> None:
        self.out = out

    def __call__(self, f: ReceivedFrame) -> None:
        lat = f.latency_ms
        rec = {
            "n": f.index,
            "counter": None if f.stamp is None else f.stamp.counter,
            "capture_ns": f.capture_ns,
            "arrived_ns": f.arrived_ns,
            "latency_ms": None if lat is None else round(lat, 3),
            "width": f.image.width,
            "height": f.image.height,
        }
        self.out.write(json.dumps(rec) + "\n")


class LatestFrame:
    """The newest frame, and a condition to wait for the next one (for the HTTP threads)."""

    def __init__(self) -> None:
        self.frame: ReceivedFrame | None = None
        self._cond = threading.Condition()

    def __call__(self, f: ReceivedFrame) -> None:
        with self._cond:
            self.frame = f
            self._cond.notify_all()

    def wait_newer(self, index: int, timeout: float) -> ReceivedFrame | None:
        """The newest frame if it is newer than ``index`` (waiting up to ``timeout`` for one), else None."""
        with self._cond:
            self._cond.wait_for(lambda: self.frame is not None and self.frame.index > index, timeout)
            f = self.frame
        return f if f is not None and f.index > index else None


def jpeg(image: Any, quality: int = 5) -> bytes:
    """``image`` (an av.VideoFrame) as one JPEG; ``quality`` is FFmpeg's qscale (2 best .. 31 worst)."""
    av = require("av")
    ctx = av.CodecContext.create("mjpeg", "w")
    ctx.width, ctx.height = image.width, image.height
    ctx.pix_fmt = "yuvj420p"
    ctx.time_base = fractions.Fraction(1, 30)
    ctx.qscale = quality
    ctx.options = {"qmin": str(quality), "qmax": str(quality)}
    packets = ctx.encode(image.reformat(format="yuvj420p"))
    packets += ctx.encode(None)
    return b"".join(bytes(p) for p in packets)


class CameraPage:
    """Serves ``latest`` on ``host``:``port`` (0: any free port) until :meth:`close`; with ``camera`` (a
    :class:`~telearm.video.page_camera.PageCamera`) the page plays WebRTC, MJPEG otherwise."""

    def __init__(
        self, latest: LatestFrame, host: str = "127.0.0.1", port: int = 0, camera: PageCamera | None = None
    ) -> None:
        self.latest = latest
        self.camera = camera
        self._closing = threading.Event()
        self.httpd = ThreadingHTTPServer((host, port), self._handler())
        self.httpd.daemon_threads = True
        self._thread = threading.Thread(target=self.httpd.serve_forever, name="telearm-video-http", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        host, port = self.httpd.server_address[:2]
        return f"http://{host!s}:{port}/"

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:  # no log line per request
                pass

            def _send(self, body: bytes, kind: str, status: HTTPStatus = HTTPStatus.OK) -> None:
                self.send_response(status)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:
                path = self.path.partition("?")[0]
                if path == "/":
                    self._send(PAGE.encode(), "text/html; charset=utf-8")
                elif path == "/frame.jpg":
                    f = server.latest.wait_newer(-1, 5.0)
                    if f is None:
                        self._send(b"no frame yet\n", "text/plain", HTTPStatus.SERVICE_UNAVAILABLE)
                    else:
                        self._send(jpeg(f.image), "image/jpeg")
                elif path == "/stats.json":
                    f = server.latest.frame
                    lat = None if f is None else f.latency_ms
                    body = {"frames": 0 if f is None else f.index + 1, "latency_ms": lat}
                    self._send(json.dumps(body).encode(), "application/json")
                elif path == "/camera":
                    body = {"available": True, "webrtc": server.camera is not None}
                    self._send(json.dumps(body).encode(), "application/json")
                elif path == "/video.mjpeg":
                    self._stream()
                else:
                    self._send(b"not found\n", "text/plain", HTTPStatus.NOT_FOUND)

            def do_POST(self) -> None:
                if self.path.partition("?")[0] != "/camera/offer" or server.camera is None:
                    self._send(b"not found\n", "text/plain", HTTPStatus.NOT_FOUND)
                    return
                try:
                    size = int(self.headers.get("Content-Length", "0"))
                    if not 0 < size <= MAX_SIGNAL:
                        raise ValueError(f"an offer of {size} bytes (at most {MAX_SIGNAL})")
                    offer = loads_object(self.rfile.read(size), MAX_SIGNAL)
                    answer = server.camera.answer(offer)
                except (ValueError, TimeoutError) as e:  # StrictJsonError is a ValueError
                    self._send(f"{e}\n".encode(), "text/plain", HTTPStatus.BAD_REQUEST)
                    return
                self._send(json.dumps(answer).encode(), "application/json")

            def _stream(self) -> None:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", f"multipart/x-mixed-replace; boundary={BOUNDARY}")
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                index = -1
                try:
                    while not server._closing.is_set():
                        f = server.latest.wait_newer(index, 1.0)
                        if f is None:
                            continue
                        index = f.index
                        body = jpeg(f.image)
                        head = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {len(body)}\r\n\r\n"
                        self.wfile.write(head.encode() + body + b"\r\n")
                        self.wfile.flush()
                except (BrokenPipeError, ConnectionResetError):
                    return  # the browser went away

        return Handler

    def close(self) -> None:
        self._closing.set()
        self.httpd.shutdown()
        self.httpd.server_close()
        self._thread.join(timeout=5)

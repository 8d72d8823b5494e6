"""Where the operator's decoded camera frames go: a JSON-lines trace, and a local page for a browser.

:class:`LatestFrame` keeps only the newest frame (a sink never queues), and :class:`MjpegServer` serves it
on loopback as ``multipart/x-mixed-replace`` JPEGs, which every browser plays in a plain ``<img>``: at
``/`` a minimal page, ``/video.mjpeg`` the stream, ``/frame.jpg`` the newest frame, ``/stats.json`` the
figures. A web page of its own (the 3D view) embeds the stream with ``<img src=".../video.mjpeg">``. Frames
are encoded to JPEG (PyAV's MJPEG encoder) in the HTTP server's threads, only while someone watches.
"""

from __future__ import annotations

import fractions
import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import IO, Any

from telearm.video.extra import require
from telearm.video.receiver import ReceivedFrame

BOUNDARY = "telearm-frame"
PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>telearm: the robot's camera</title>
<style>body{margin:0;background:#111;color:#ddd;font:14px sans-serif}img{display:block;max-width:100%}</style>
</head><body><img id="camera" src="/video.mjpeg" alt="the robot's camera"><p id="stats"></p>
<script>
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


class MjpegServer:
    """Serves ``latest`` on ``host``:``port`` (0: any free port) until :meth:`close`."""

    def __init__(self, latest: LatestFrame, host: str = "127.0.0.1", port: int = 0) -> None:
        self.latest = latest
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
                elif path == "/video.mjpeg":
                    self._stream()
                else:
                    self._send(b"not found\n", "text/plain", HTTPStatus.NOT_FOUND)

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

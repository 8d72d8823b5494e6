"""The operator's page: the 3D view (viser, in a frame) beside the robot's camera, on loopback only.

The page is tiny and served by the standard library; viser serves the 3D view itself on its own port. The
robot's camera is a slot, ``<video id="robot-camera">``: a station with a camera passes ``camera=`` (any object
with ``answer(offer) -> answer``, WebRTC session descriptions as ``{"sdp", "type"}`` dicts); the page then
offers to receive video, POSTs its offer to ``/camera/offer`` and plays the stream it gets back.
"""

from __future__ import annotations

import html
import json
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Protocol

#: The only address the view listens on.
LOOPBACK = "127.0.0.1"
_MAX_OFFER_BYTES = 64 * 1024


class CameraOffer(Protocol):
    """A robot camera for the page: turns the browser's WebRTC offer into an answer (blocking is fine: it runs
    in the page server's request thread, never in the control loop)."""

    def answer(self, offer: dict[str, str]) -> dict[str, str]: ...


_PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>telearm: {title}</title>
<style>
 html, body {{ margin: 0; height: 100%; font-family: sans-serif; background: #f4f4f6; }}
 main {{ display: flex; height: 100%; }}
 #view {{ flex: 3; border: 0; height: 100%; }}
 #robot-camera-panel {{ flex: 1; min-width: 260px; padding: 8px; display: flex; flex-direction: column; }}
 #robot-camera {{ width: 100%; background: #222; aspect-ratio: 4 / 3; }}
 #robot-camera-status {{ font-size: 13px; color: #555; margin: 6px 0; }}
</style></head>
<body><main>
<iframe id="view" title="3D view" src="{view_url}"></iframe>
<section id="robot-camera-panel"><h3>robot camera</h3>
<video id="robot-camera" autoplay muted playsinline></video>
<div id="robot-camera-status">no robot camera</div></section>
</main>
<script>
window.telearmCamera = {{ state: "none", pc: null }};
async function startCamera() {{
  const status = document.getElementById("robot-camera-status");
  const info = await (await fetch("/camera")).json();
  if (!info.available) {{ return; }}
  const pc = new RTCPeerConnection();
  window.telearmCamera.pc = pc;
  window.telearmCamera.state = "connecting";
  status.textContent = "connecting";
  pc.addTransceiver("video", {{ direction: "recvonly" }});
  pc.ontrack = (e) => {{
    document.getElementById("robot-camera").srcObject = e.streams[0] || new MediaStream([e.track]);
    window.telearmCamera.state = "playing"; status.textContent = "live";
  }};
  const offer = await pc.createOffer();
  await pc.setLocalDescription(offer);
  const reply = await fetch("/camera/offer", {{ method: "POST", headers: {{ "Content-Type": "application/json" }},
    body: JSON.stringify({{ sdp: pc.localDescription.sdp, type: pc.localDescription.type }}) }});
  if (!reply.ok) {{ window.telearmCamera.state = "failed"; status.textContent = await reply.text(); return; }}
  await pc.setRemoteDescription(await reply.json());
}}
startCamera().catch((e) => {{ window.telearmCamera.state = "failed";
  document.getElementById("robot-camera-status").textContent = String(e); }});
</script></body></html>
"""


class PageServer:
    """Serves the page at ``url`` (a thread of its own) until ``close``."""

    def __init__(self, view_url: str, title: str = "live view", port: int = 0, camera: CameraOffer | None = None):
        self.camera = camera
        body = _PAGE.format(view_url=html.escape(view_url, quote=True), title=html.escape(title)).encode()
        owner = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:  # quiet: the status line is the terminal's
                pass

            def _send(self, status: int, data: bytes, kind: str) -> None:
                self.send_response(status)
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(data)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:
                if self.path in ("/", "/index.html"):
                    self._send(HTTPStatus.OK, body, "text/html; charset=utf-8")
                elif self.path == "/camera":
                    data = json.dumps({"available": owner.camera is not None}).encode()
                    self._send(HTTPStatus.OK, data, "application/json")
                else:
                    self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")

            def do_POST(self) -> None:
                if self.path != "/camera/offer":
                    self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
                    return
                if owner.camera is None:
                    self._send(HTTPStatus.NOT_FOUND, b"no robot camera", "text/plain")
                    return
                try:
                    n = int(self.headers.get("Content-Length", "0"))
                    if not 0 < n <= _MAX_OFFER_BYTES:
                        raise ValueError(f"an offer of {n} bytes (at most {_MAX_OFFER_BYTES})")
                    offer = json.loads(self.rfile.read(n))
                    if not (isinstance(offer, dict) and isinstance(offer.get("sdp"), str)
                            and offer.get("type") == "offer"):  # fmt: skip
                        raise ValueError("expected {'sdp': str, 'type': 'offer'}")
                    answer = owner.camera.answer({"sdp": offer["sdp"], "type": "offer"})
                except (ValueError, json.JSONDecodeError) as e:
                    self._send(HTTPStatus.BAD_REQUEST, f"camera offer refused: {e}".encode(), "text/plain")
                    return
                except Exception as e:  # the camera's own failure must not take the page down
                    self._send(HTTPStatus.BAD_GATEWAY, f"robot camera failed: {e}".encode(), "text/plain")
                    return
                self._send(HTTPStatus.OK, json.dumps(answer).encode(), "application/json")

        self._httpd = ThreadingHTTPServer((LOOPBACK, port), Handler)
        self._httpd.daemon_threads = True
        self.url = f"http://{LOOPBACK}:{self._httpd.server_address[1]}/"
        self._thread = threading.Thread(target=self._httpd.serve_forever, name="telearm-view-page", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()
        self._thread.join(timeout=5.0)

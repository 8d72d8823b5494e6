"""The view's own process: reads frames from the loop's pipe and draws them (``python -m telearm.view.process``).

Run apart from the loop so that drawing, encoding and the browser's websocket share nothing with it, not even
the interpreter lock. It draws the newest frame it has each time the pipe has news, feeds every frame to
the plots, and ends when the loop closes the pipe.
"""

from __future__ import annotations

import argparse
import os
import select
import time

from telearm.view.frame import ViewLayout
from telearm.view.handoff import FrameReceiver

#: How often the plots are redrawn at most (they carry the whole history; the 3D view follows every read).
PLOT_PERIOD_S = 0.2


def serve(fd: int, ready_fd: int, layout: ViewLayout, port: int) -> None:
    from telearm.view.scene import Scene, make_server

    server = make_server(port)
    scene = Scene(server, layout)
    os.write(ready_fd, f"{server.get_port()}\n".encode())
    os.close(ready_fd)
    rx = FrameReceiver(fd, layout)
    last_plot = 0.0
    try:
        while not rx.eof:
            readable, _, _ = select.select([fd], [], [], 0.5)
            if not readable:
                continue
            frames = rx.drain()
            if not frames:
                continue
            for f in frames:
                scene.plots.add(f)
            scene.show(frames[-1])
            now = time.monotonic()
            if now - last_plot >= PLOT_PERIOD_S:
                scene.plots.redraw()
                last_plot = now
    finally:
        server.stop()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m telearm.view.process")
    p.add_argument("--fd", type=int, required=True, help="read end of the frame pipe")
    p.add_argument("--ready-fd", type=int, required=True, help="where to write the 3D view's port once up")
    p.add_argument("--layout", required=True, help="the frame layout, JSON (telearm.view.frame.ViewLayout)")
    p.add_argument("--port", type=int, default=0)
    args = p.parse_args(argv)
    serve(args.fd, args.ready_fd, ViewLayout.from_json(args.layout), args.port)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

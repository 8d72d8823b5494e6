"""The view's own process: reads frames from the loop's pipe and draws them (``python -m telearm.view.process``).

Run apart from the loop so that drawing, encoding and the browser's websocket share nothing with it, not even
the interpreter lock. It draws the newest frame it has on its own clock (``DRAW_PERIOD_S``), feeds every
frame to the plots, and ends when the loop closes the pipe. It does not wait on the pipe: a write into a
pipe whose reader sleeps in select() wakes that reader inside the writer's system call, and on a machine
with few cores that wake-up is a cost the loop would pay on every frame.
"""

from __future__ import annotations

import argparse
import os
import time

from telearm.view.frame import ViewLayout
from telearm.view.handoff import FrameReceiver

#: How often the plots are redrawn at most (they carry the whole history; the 3D view follows every read).
PLOT_PERIOD_S = 0.2
#: How often the pipe is read and the newest frame drawn: twice the camera's 30 frames/s.
DRAW_PERIOD_S = 1.0 / 60.0


def serve(fd: int, ready_fd: int, layout: ViewLayout, port: int) -> None:
    from telearm.view.scene import Scene, make_server

    server = make_server(port)
    scene = Scene(server, layout)
    os.write(ready_fd, f"{server.get_port()}\n".encode())
    os.close(ready_fd)
    rx = FrameReceiver(fd, layout)
    os.set_blocking(fd, False)
    last_plot = 0.0
    next_read = time.monotonic()
    try:
        while not rx.eof:
            next_read += DRAW_PERIOD_S
            delay = next_read - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:  # drawing took longer than a period: read again at once, and keep the clock from running away
                next_read = time.monotonic()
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

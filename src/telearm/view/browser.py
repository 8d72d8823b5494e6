"""The page in a headless browser: Debian's Chromium driven by Playwright, for the tests, the bench and the
README's screenshot (never a downloaded browser).

The 3D view's scene graph is read back through three.js's devtools hook (``__THREE_DEVTOOLS__``: every
three.js scene announces itself to it). viser's nodes have no names in the page, so markers are found by
their radii (:func:`telearm.view.robot_pose.marker_radii`) and positions are turned back into the view's
world with the reference points (:data:`telearm.view.robot_pose.REFERENCE_POINTS`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
from numpy.typing import NDArray

from telearm.errors import ExtraMissingError
from telearm.view.robot_pose import REFERENCE_POINTS

FloatArray = NDArray[np.float64]

#: Where Debian's ``chromium`` package puts the browser (``CHROMIUM`` overrides it).
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")
#: Software WebGL: the machines here have no GPU.
CHROMIUM_ARGS = ["--no-sandbox", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]

_HOOK = """
window.__telearmScenes = [];
window.__THREE_DEVTOOLS__ = new EventTarget();
window.__THREE_DEVTOOLS__.addEventListener("observe", (e) => {
  if (e.detail && e.detail.isScene) window.__telearmScenes.push(e.detail);
});
window.__telearmSpheres = () => {
  const out = [];
  for (const scene of window.__telearmScenes) {
    scene.updateMatrixWorld(true);
    scene.traverse((o) => {
      if (o.isMesh && o.geometry && o.geometry.type === "IcosahedronGeometry" && o.visible) {
        const e = o.matrixWorld.elements;
        out.push([o.scale.x, e[12], e[13], e[14]]);
      }
    });
  }
  return out;
};
window.__telearmCount = (radius) => {
  // Every animation frame: count frames drawn, and the times at which the sphere of this radius moved.
  const state = { frames: 0, moves: [], last: null, start: performance.now() };
  window.__telearmCounting = state;
  const tick = () => {
    state.frames += 1;
    for (const [r, x, y, z] of window.__telearmSpheres()) {
      if (Math.abs(r - radius) < 2e-5) {
        const key = x.toFixed(6) + "," + y.toFixed(6) + "," + z.toFixed(6);
        if (key !== state.last) { state.last = key; state.moves.push(performance.now()); }
      }
    }
    if (window.__telearmCounting === state) requestAnimationFrame(tick);
  };
  requestAnimationFrame(tick);
};
"""


def chromium_available() -> str | None:
    """Why the browser cannot run here, or None when it can."""
    try:
        import playwright  # noqa: F401
    except ImportError:
        return "Playwright is not installed (pip install playwright; it is in the 'dev' extra)"
    if not (os.path.isfile(CHROMIUM) or shutil.which(CHROMIUM)):
        return f"no Chromium at {CHROMIUM} (apt-get install chromium; scripts/install-system-deps.sh does)"
    return None


@contextlib.contextmanager
def open_page(
    url: str, width: int = 1280, height: int = 720, before_goto: Callable[[Any], None] | None = None
) -> Iterator[Any]:
    """A Playwright page on ``url`` in headless Chromium, with the scene hook installed in every frame
    (``before_goto(page)`` runs first, e.g. to listen to the page's websockets)."""
    why = chromium_available()
    if why is not None:
        raise ExtraMissingError(why)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.add_init_script(_HOOK)
            if before_goto is not None:
                before_goto(page)
            page.goto(url)
            yield page
        finally:
            browser.close()


def view_frame(page: Any, timeout_s: float = 60.0) -> Any:
    """The frame holding the 3D view (the operator page's iframe, or the page itself when it is viser's own),
    once its scene exists."""
    if page.query_selector("iframe#view") is not None or "robot-camera" in page.content():
        frame = page.wait_for_selector("iframe#view", timeout=timeout_s * 1e3).content_frame()
    else:
        frame = page.main_frame
    frame.wait_for_function(
        "() => window.__telearmSpheres && window.__telearmSpheres().length >= 3", timeout=timeout_s * 1e3
    )
    return frame


def spheres(frame: Any) -> list[tuple[float, FloatArray]]:
    """Every sphere in the view's scene: (radius, position in the view's world)."""
    raw = [
        (float(r), np.array([x, y, z], dtype=np.float64)) for r, x, y, z in frame.evaluate("__telearmSpheres()")
    ]
    ref = {name: next((p for r, p in raw if abs(r - radius) < 2e-5), None)
           for name, (radius, _) in REFERENCE_POINTS.items()}  # fmt: skip
    if any(p is None for p in ref.values()):
        raise LookupError("the view's reference points are not in the page yet")
    o, ex, ey = ref["/reference/origin"], ref["/reference/x"], ref["/reference/y"]
    assert o is not None and ex is not None and ey is not None
    x, y = ex - o, ey - o
    R = np.stack([x, y, np.cross(x, y)], axis=1)  # the page's axes of the world's x, y, z
    return [(r, np.asarray(np.linalg.solve(R, p - o), dtype=np.float64)) for r, p in raw]


def find_markers(frame: Any, radii: dict[str, float]) -> dict[str, FloatArray]:
    """Named markers (by radius) in the view's world, for those the page shows."""
    out = {}
    for r, p in spheres(frame):
        for name, radius in radii.items():
            if abs(r - radius) < 2e-5:
                out[name] = p
    return out


def start_counting(frame: Any, radius: float) -> None:
    """Count the frames the page draws and the moves of the sphere of ``radius`` from now on."""
    frame.evaluate(f"__telearmCount({radius!r})")


def read_counts(frame: Any) -> dict[str, float]:
    """Since ``start_counting``: seconds, frames drawn, and moves seen (and their rate)."""
    c = frame.evaluate(
        "(() => { const s = window.__telearmCounting;"
        " return [performance.now() - s.start, s.frames, s.moves]; })()"
    )
    seconds = c[0] / 1e3
    moves = c[2]
    span = (moves[-1] - moves[0]) / 1e3 if len(moves) > 1 else float("nan")
    return {
        "seconds": seconds,
        "frames_drawn": float(c[1]),
        "moves": float(len(moves)),
        "draw_fps": c[1] / seconds if seconds > 0 else float("nan"),
        "move_fps": (len(moves) - 1) / span if len(moves) > 1 and span > 0 else float("nan"),
    }

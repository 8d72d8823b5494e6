"""The README's picture of the live view: the demo's recording through the pipeline, photographed in the page.

    .venv/bin/python scripts/view_screenshot.py [--frame 40] [--robot robots/telebot.toml] [--out PATH]

Runs the bundled KERAAL take through the pipeline frame by frame into a live view (as ``telearm demo --view``
does), stops at ``--frame``, waits until the page's robot shows forward kinematics of that frame's commands
(read from the page's scene graph), and saves the 3D view as a PNG (default docs/images/view-demo.png).
Needs the view extra, Playwright and Debian's chromium.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from telearm.cli.live import DEMO_RECORDING
from telearm.cli.options import PipelineSpec, build_pipeline, robot_path
from telearm.kinematics import load_robot_model
from telearm.sources import load_recording
from telearm.view.browser import find_markers, open_page, view_frame
from telearm.view.live import LiveView, layout_for
from telearm.view.robot_pose import marker_positions, marker_radii

ROOT = Path(__file__).resolve().parents[1]
#: Hides viser's notice that WebGL runs in software (true here, and not what the picture is about).
_HIDE_NOTICE = """() => {
  for (const el of document.querySelectorAll("div, p")) {
    if (el.childElementCount === 0 && el.textContent.includes("WebGL is running in software")) {
      let box = el;  // the smallest block around the text that holds the notice's close button
      while (box.parentElement && !box.querySelector("button")) box = box.parentElement;
      box.style.display = "none";
      return true;
    }
  }
  return false;
}"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frame", type=int, default=40, help="frame of the take to show (default: hands up)")
    p.add_argument("--robot", default="robots/telebot.toml")
    p.add_argument("--out", default=str(ROOT / "docs" / "images" / "view-demo.png"))
    p.add_argument("--timeout", type=float, default=180.0, help="seconds to wait for the page")
    args = p.parse_args(argv)
    pipe = build_pipeline(PipelineSpec(robot=args.robot))
    model = load_robot_model(pipe.robot)
    seq = load_recording(str(DEMO_RECORDING), None)
    layout = layout_for(pipe.vectorizer.channels, tuple(pipe.map.ids), str(robot_path(args.robot)))
    with LiveView(layout, title="demo") as view, open_page(view.url, width=1280, height=720) as page:
        frame = view_frame(page, args.timeout)
        result = None
        for k in range(args.frame + 1):
            result = pipe.process(seq[k])
            view.publish(seq[k], result)
            time.sleep(1.0 / 30.0)  # the take's own rate, so the plots fill as they would live
        assert result is not None
        want = marker_positions(model, result.servo)
        deadline = time.monotonic() + args.timeout
        while time.monotonic() < deadline:
            got = find_markers(frame, marker_radii(model))
            if set(got) == set(want) and all(np.linalg.norm(got[n] - want[n]) < 1e-6 for n in want):
                break
            time.sleep(0.5)
        else:
            print("the page did not show the frame in time", file=sys.stderr)
            return 1
        time.sleep(2.0)  # let the renderer catch up with the scene graph
        frame.evaluate(_HIDE_NOTICE)
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        page.query_selector("iframe#view").screenshot(path=str(out))
    print(f"{out}: frame {args.frame} of {Path(DEMO_RECORDING).name}, states {result.states}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

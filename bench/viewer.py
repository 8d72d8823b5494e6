"""The live view: viser against rerun-sdk, and what the view costs the pipeline.

    .venv/bin/python bench/viewer.py [--seconds 10] [--json out.json] [--results docs/view.md]

Needs the view extra (viser), Playwright with Debian's chromium, and for the comparison rerun-sdk
(``pip install rerun-sdk==0.41.0``; a row is left out when a library is missing). Printed:

1. install size: the files of each library and of every package it pulls in that telearm's core does not
   (from the installed distributions' records);
2. the view's frame rate: two skeletons and a robot fed at 30 frames/s for --seconds, after a few seconds'
   warm-up. viser: headless Chromium on viser's own page (640 x 360; it hardly runs animation frames in a
   cross-origin frame) counts the frames it draws and in how many the robot's wrist had moved in its scene
   graph (frames that showed a new pose); the drawing's CPU time per frame on the server. rerun: the SDK's
   CPU time per frame to log the same scene into a recording (its web viewer is not run: ``serve_grpc`` and
   ``serve_web_viewer`` take no address to bind to, and this machine allows loopback only);
3. the cost to the pipeline: the bundled KERAAL take replayed at its real rate through the live loop with
   no view, with ``--view`` (a browser on the page) and with rerun logging in the loop; per frame the
   pipeline's own cost (skeleton in, bytes out) and the hand-off's, as medians, and the hand-off as a share
   of the pipeline's cost.

Wall-clock figures on a shared machine: compare rows of one run, as ratios, not across runs.
"""

from __future__ import annotations

import argparse
import importlib.metadata as md
import json
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.kinematics import load_robot_model
from telearm.pipeline import FrameResult, run_live
from telearm.skeleton import Skeleton
from telearm.sources import load_recording
from telearm.sources.replay import replay

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
TELEBOT = ROOT / "robots" / "telebot.toml"
FPS = 30.0
#: Seconds of frames fed before the page is measured.
WARM_UP_S = 4.0


# -- 1. install size ----------------------------------------------------------------------------------------


def _requires(name: str) -> set[str]:
    """Names of the packages a distribution needs (no extras), lower-cased."""
    try:
        reqs = md.requires(name) or []
    except md.PackageNotFoundError:
        return set()
    out = set()
    for r in reqs:
        if "extra ==" in r:
            continue
        m = re.match(r"[A-Za-z0-9_.\-]+", r)
        if m:
            out.add(m.group(0).lower().replace("_", "-"))
    return out


def _closure(names: set[str]) -> set[str]:
    seen: set[str] = set()
    todo = list(names)
    while todo:
        n = todo.pop()
        if n in seen:
            continue
        try:
            md.distribution(n)
        except md.PackageNotFoundError:
            continue
        seen.add(n)
        todo += list(_requires(n))
    return seen


def _size(name: str) -> int:
    dist = md.distribution(name)
    total = 0
    for f in dist.files or []:
        p = Path(str(dist.locate_file(f)))
        if p.is_file():
            total += p.stat().st_size
    return total


def install_size(packages: list[str]) -> dict[str, Any]:
    """MB of the packages and of what they pull in beyond telearm's core dependencies."""
    core = _closure(_requires("telearm"))
    added = _closure({p.lower() for p in packages}) - core
    return {"packages": sorted(added), "mb": sum(_size(n) for n in added) / 1e6}


# -- 2. frame rate --------------------------------------------------------------------------------------------


def _frames(n: int) -> tuple[list[Skeleton], list[FrameResult]]:
    pipe = build_pipeline(PipelineSpec(robot=str(TELEBOT)))
    seq = load_recording(str(DEMO), None)
    skels = [seq[k % len(seq)] for k in range(n)]
    return skels, [pipe.process(sk) for sk in skels]


def _paced(n: int, step: Any) -> float:
    """Call ``step(k)`` n times at 30 frames/s; the CPU seconds the calls took (this thread)."""
    cpu = 0.0
    start = time.perf_counter()
    for k in range(n):
        wait = start + k / FPS - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        c0 = time.thread_time()
        step(k)
        cpu += time.thread_time() - c0
    return cpu


def viser_rate(seconds: float) -> dict[str, float]:
    from telearm.view.browser import open_page, read_counts, start_counting, view_frame
    from telearm.view.frame import ViewFrame
    from telearm.view.live import layout_for
    from telearm.view.page import PageServer
    from telearm.view.robot_pose import marker_radii
    from telearm.view.scene import OperatorDrawing, Scene, make_server

    n = int(seconds * FPS)
    skels, results = _frames(n)
    pipe = build_pipeline(PipelineSpec(robot=str(TELEBOT)))
    layout = layout_for(pipe.vectorizer.channels, tuple(pipe.map.ids), str(TELEBOT))
    server = make_server(0)
    model = load_robot_model(TELEBOT)
    scene = Scene(server, layout, model)
    second = OperatorDrawing(server, layout, "/operator2", offset=np.array([0.85, 0.0, 0.0]))
    page = PageServer(f"http://127.0.0.1:{server.get_port()}/")
    js = skels[0].joint_set
    cols = np.array([js.index(j) for j in layout.joints.names])  # KERAAL's Kinect v2 has every canonical joint

    def frame(k: int) -> ViewFrame:
        r = results[k]
        sk = skels[k]
        return ViewFrame(r.timestamp + k / FPS, sk.positions[cols], sk.confidence[cols], r.raw.values,
                         r.filtered, r.servo, r.states)  # fmt: skip

    def step(k: int) -> None:
        f = frame(k)
        scene.plots.add(f)
        scene.show(f)
        second.show(f, {})
        if k % 6 == 0:  # as the view process does: plots at 5 Hz
            scene.plots.redraw()

    try:
        # viser's own page: headless Chromium hardly runs animation frames in a cross-origin frame
        with open_page(f"http://127.0.0.1:{server.get_port()}/", width=640, height=360) as browser_page:
            vf = view_frame(browser_page)
            _paced(int(WARM_UP_S * FPS), step)  # the first seconds compile shaders (software WebGL): not counted
            start_counting(vf, marker_radii(model)["/robot/right/wrist"])
            cpu = _paced(n, step)
            counts = read_counts(vf)
    finally:
        page.close()
        server.stop()
    return {"feed_fps": FPS, "draw_fps": counts["draw_fps"], "move_fps": counts["moves"] / counts["seconds"],
            "server_cpu_ms_per_frame": 1e3 * cpu / n}  # fmt: skip


def _rerun_logger() -> Any:
    import rerun as rr

    rec = rr.RecordingStream("telearm-bench")
    rec.memory_recording()  # the SDK's whole logging path, into memory (no network)
    model = load_robot_model(TELEBOT)
    from telearm.view.frame import BONES
    from telearm.view.robot_pose import arm_points

    bones: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def log(k: int, sk: Skeleton, r: FrameResult) -> None:
        js = sk.joint_set
        if js.name not in bones:
            pairs = [(js.index(a), js.index(b)) for a, b in BONES if js.has(a) and js.has(b)]
            bones[js.name] = (np.array([a for a, _ in pairs]), np.array([b for _, b in pairs]))
        a, b = bones[js.name]
        strips = np.stack([sk.positions[a], sk.positions[b]], axis=1)  # (bones, 2, 3)
        rec.set_time("frame", sequence=k)
        rec.log("operator", rr.LineStrips3D(strips, radii=0.012))
        rec.log("operator2", rr.LineStrips3D(strips + [0.85, 0.0, 0.0], radii=0.012))
        for side, p in arm_points(model, r.servo).items():
            rec.log(f"robot/{side}", rr.LineStrips3D([[p.shoulder, p.elbow, p.wrist]], radii=0.035))
            rec.log(f"robot/{side}/joints", rr.Points3D(p.joints, radii=0.025))
        rec.log("plots/raw", rr.Scalars(r.raw.values))
        rec.log("plots/filtered", rr.Scalars(r.filtered))

    return log


def rerun_rate(seconds: float) -> dict[str, float]:
    n = int(seconds * FPS)
    skels, results = _frames(n)
    log = _rerun_logger()
    cpu = _paced(n, lambda k: log(k, skels[k], results[k]))
    return {"feed_fps": FPS, "sdk_cpu_ms_per_frame": 1e3 * cpu / n}


# -- 3. cost to the pipeline ----------------------------------------------------------------------------------


class _Sink:
    def __init__(self) -> None:
        self.n = 0

    def write(self, data: bytes) -> None:
        self.n += len(data)


def pipeline_cost(kind: str, repeat: int) -> dict[str, float]:
    """The loop's per-frame cost and the hand-off's with no view, viser's (--view, a browser on the page) or
    rerun logging in the loop."""
    from telearm.view.live import LiveView, ViewTap, layout_for

    seq = load_recording(str(DEMO), None)
    pipe = build_pipeline(PipelineSpec(robot=str(TELEBOT)))
    frames = [seq[k % len(seq)] for k in range(repeat * len(seq))]
    hand: list[float] = []
    view = None
    browser: Any = None
    tap = ViewTap(None)
    log = None
    if kind == "viser":
        from telearm.view.browser import open_page, view_frame

        view = LiveView(layout_for(pipe.vectorizer.channels, tuple(pipe.map.ids), str(TELEBOT)))
        tap = ViewTap(view)
        browser = open_page(view.url)
        view_frame(browser.__enter__())
    elif kind == "rerun":
        log = _rerun_logger()
    k_box = [0]

    def on_frame(r: FrameResult, _s: Any) -> None:
        t0 = time.perf_counter()
        if log is not None:
            assert tap.last is not None
            log(k_box[0], tap.last, r)
        else:
            tap.on_frame(r)
        hand.append(time.perf_counter() - t0)
        k_box[0] += 1

    try:
        summary = run_live(pipe, tap.frames(replay_list(frames)), _Sink(), on_frame)
    finally:
        if browser is not None:
            browser.__exit__(None, None, None)
        if view is not None:
            view.close()
    cost = float(np.median(summary.cost_s)) * 1e6
    h = float(np.median(hand)) * 1e6
    out = {"frames": float(summary.frames), "pipeline_us": cost, "handoff_us": h, "handoff_share": h / cost}
    if view is not None:
        out["dropped"] = float(view.counts.dropped)
    return out


def replay_list(frames: list[Skeleton]) -> Any:
    """The frames at their recorded rate, one take after the other (timestamps made continuous)."""
    from telearm.skeleton import SkeletonSequence

    t = np.arange(len(frames)) / FPS
    seq = SkeletonSequence(t, np.array([f.positions for f in frames]), np.array([f.confidence for f in frames]),
                           frames[0].joint_set, "bench")  # fmt: skip
    return replay(seq, 1.0)


def _version(dist: str) -> str:
    try:
        return md.version(dist)
    except md.PackageNotFoundError:
        return "not installed"


def markdown(out: dict[str, Any]) -> str:
    """docs/view.md's tables of one run: the libraries side by side, then the cost to the pipeline."""
    inst, rate = out["install"], out["rate"]

    def size(name: str) -> str:
        if name not in inst:
            return "not installed"
        return f"{inst[name]['mb']:.1f} MB, {len(inst[name]['packages'])} packages"

    v_cpu = r_cpu = v_draw = "-"
    if "viser" in rate:
        v = rate["viser"]
        v_cpu = f"{v['server_cpu_ms_per_frame']:.1f} ms, in the view process"
        v_draw = f"{v['draw_fps']:.1f} frames/s drawn; the robot moved in {v['move_fps']:.1f} of them a second"
    if "rerun-sdk" in rate:
        r_cpu = f"{rate['rerun-sdk']['sdk_cpu_ms_per_frame']:.1f} ms, in the process that logs (the loop)"
    not_run = "not run (`serve_grpc` and `serve_web_viewer` take no bind address; only loopback is allowed here)"
    lines = [
        f"| | viser {_version('viser')} (+ yourdfpy) | rerun-sdk {_version('rerun-sdk')} |",
        "| --- | --- | --- |",
        f"| install size beyond telearm's core | {size('viser')} | {size('rerun-sdk')} |",
        f"| CPU per frame to draw / log two skeletons and a robot at {FPS:.0f} frames/s | {v_cpu} | {r_cpu} |",
        f"| frames drawn by the browser (headless Chromium, software WebGL) | {v_draw} | {not_run} |",
        "",
        "| view | frames | pipeline cost (skeleton in, bytes out) | hand-off | hand-off / pipeline "
        "| pipeline + hand-off / no view |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    labels = {
        "none": "none (the empty callback)",
        "viser": "viser (`--view`, a browser on the page)",
        "rerun": "rerun, logging in the loop",
    }
    base = out["pipeline"]["none"]["pipeline_us"]
    for kind, c in out["pipeline"].items():
        ratio = (c["pipeline_us"] + c["handoff_us"]) / base
        cells = [labels[kind], f"{c['frames']:.0f}", f"{c['pipeline_us']:.0f} us", f"{c['handoff_us']:.1f} us",
                 f"{100 * c['handoff_share']:.2f} %", f"{ratio:.2f}x"]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_results(path: Path, out: dict[str, Any], command: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_sections import this_machine, write_generated

    write_generated(path, "bench/viewer.py", command, this_machine(), markdown(out), "## Measured")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=10.0, help="how long the frame-rate runs feed 30 frames/s")
    p.add_argument("--repeat", type=int, default=2, help="takes of the recording per pipeline-cost run")
    p.add_argument("--json", default=None)
    p.add_argument("--results", default=None, help="rewrite this script's tables in this markdown file")
    args = p.parse_args(argv)
    have = {m: _closure({m}) != set() for m in ("viser", "rerun-sdk")}
    out: dict[str, Any] = {"install": {}, "rate": {}, "pipeline": {}}
    print("install size (beyond telearm's core dependencies)")
    for name, pkgs in (("viser", ["viser", "yourdfpy"]), ("rerun-sdk", ["rerun-sdk"])):
        if not have[name]:
            print(f"  {name:10s} not installed")
            continue
        s = install_size(pkgs)
        out["install"][name] = s
        print(f"  {name:10s} {s['mb']:7.1f} MB  {len(s['packages'])} packages: {', '.join(s['packages'])}")
    print(f"\nframe rate: two skeletons and a robot fed at {FPS:.0f} frames/s for {args.seconds:.0f} s")
    if have["viser"]:
        r = viser_rate(args.seconds)
        out["rate"]["viser"] = r
        print(f"  viser      page drew {r['draw_fps']:.1f} frames/s, the robot moved in {r['move_fps']:.1f} of"
              f" them a second; server {r['server_cpu_ms_per_frame']:.2f} ms CPU per frame")  # fmt: skip
    if have["rerun-sdk"]:
        r = rerun_rate(args.seconds)
        out["rate"]["rerun-sdk"] = r
        print(f"  rerun-sdk  SDK {r['sdk_cpu_ms_per_frame']:.2f} ms CPU per frame to log it (viewer not run)")
    print("\ncost to the pipeline: KERAAL take at its real rate through the live loop (medians per frame)")
    print(f"  {'view':10s} {'frames':>6s} {'pipeline us':>12s} {'hand-off us':>12s} {'share':>7s}  dropped")
    kinds = ["none"] + (["viser"] if have["viser"] else []) + (["rerun"] if have["rerun-sdk"] else [])
    for kind in kinds:
        c = pipeline_cost(kind, args.repeat)
        out["pipeline"][kind] = c
        print(f"  {kind:10s} {c['frames']:6.0f} {c['pipeline_us']:12.0f} {c['handoff_us']:12.1f} "
              f"{100 * c['handoff_share']:6.2f}%  {c.get('dropped', 0):.0f}")  # fmt: skip
    base = out["pipeline"]["none"]["pipeline_us"]
    for kind in kinds[1:]:
        c = out["pipeline"][kind]
        print(
            f"  {kind}: pipeline cost {c['pipeline_us'] / base:.2f}x the run without a view; "
            f"pipeline + hand-off {(c['pipeline_us'] + c['handoff_us']) / base:.2f}x"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    if args.results:
        command = "python bench/viewer.py " + " ".join(argv if argv is not None else sys.argv[1:])
        write_results(Path(args.results), out, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The camera channel's figures: glass-to-glass latency on loopback, and control latency with video off and on.

    .venv/bin/python bench/video.py [--rounds 2] [--camera pattern:640x480@30] [--json out.json]
                                    [--results docs/network.md]

Each run starts ``telearm robot`` and ``telearm operator`` as two processes over Zenoh (QUIC, mutual TLS) on
loopback, the operator replaying the bundled KERAAL recording twice (394 frames at 30 frames/s), the robot
driving the emulated controller on a pseudo-terminal. Runs alternate video off / video on (the robot serving
``--camera`` over WebRTC, the operator receiving it), ``--rounds`` times each, so both conditions see the same
machine load in one sitting; the table compares them side by side and as ratios.

* control, skeleton in -> line out: the operator's wall clock when a skeleton reached it, to the robot's
  wall clock when the command line for that frame went to the serial link (one host, one clock); one-way:
  the robot's receipt minus the operator's send time; frames lost: sent minus used by the robot;
* glass to glass: the operator's wall clock when a frame left its decoder, minus the capture time the robot
  drew into that frame's picture (telearm.video.stamp); frames received per second; camera frames that
  never arrived (gaps in the drawn counter); frames whose stamp could not be read;
* CPU: user + system seconds of each station process over its run (from /proc).

``--results`` rewrites the part of the file between this script's markers with the table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import platform
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from doc_sections import write_generated
from telearm.net.keys import make_keys
from telearm.net.rig import StationRig, read_trace, recording_controller, wait_until

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
LOOPS = 2


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def run(folder: Path, keys: Path, robot_file: Path, camera: str | None) -> dict[str, Any]:
    folder.mkdir(parents=True)
    video_trace = folder / "video.trace"
    with StationRig(folder, keys, robot_file) as rig, recording_controller(timeout_action="detach") as (port, _c):
        proc, out = rig.start_robot(port, *(["--camera", camera] if camera else []))
        if not rig.wait_robot_ready(out):
            raise RuntimeError(out.read_text())
        extra = ["--video-trace", str(video_trace)] if camera else []
        op, op_out = rig.start_operator(rig.robot_port, RECORDING, "--loop", str(LOOPS), *extra)
        cpu_op = 0.0
        while op.poll() is None:  # the operator's CPU, read while it is still alive
            cpu_op = _cpu_s(op.pid)
            wait_until(lambda: op.poll() is not None, 0.5)
        if op.returncode != 0:
            raise RuntimeError(op_out.read_text())
        cpu_robot = _cpu_s(proc.pid)
        proc.terminate()
        proc.wait(timeout=20)
        sent = read_trace(folder / "operator.trace")
        used = [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]
    arrival = {r["seq"]: r["arrival_ns"] for r in sent}
    e2e = [(r["wall_ns"] - arrival[r["seq"]]) / 1e6 for r in used if r["seq"] in arrival]
    one_way = [(r["recv_wall_ns"] - r["sent_ns"]) / 1e6 for r in used]
    res: dict[str, Any] = {
        "sent": len(sent), "used": len(used), "e2e_ms": e2e, "one_way_ms": one_way,
        "cpu_robot_s": cpu_robot, "cpu_operator_s": cpu_op,
    }  # fmt: skip
    if camera:
        frames = read_trace(video_trace)
        stamped = [f for f in frames if f["counter"] is not None]
        counters = [f["counter"] for f in stamped]
        span_s = (frames[-1]["arrived_ns"] - frames[0]["arrived_ns"]) / 1e9 if len(frames) > 1 else float("nan")
        res |= {
            "video_frames": len(frames),
            "unreadable": len(frames) - len(stamped),
            "missing": (counters[-1] - counters[0] + 1 - len(counters)) if counters else 0,
            "out_of_order": sum(b <= a for a, b in itertools.pairwise(counters)),
            "fps": (len(frames) - 1) / span_s if len(frames) > 1 else float("nan"),
            "g2g_ms": [f["latency_ms"] for f in stamped],
            "size": f"{frames[0]['width']}x{frames[0]['height']}" if frames else "-",
        }
    return res


def _merge(runs: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in runs[0]:
        vals = [r[key] for r in runs]
        if isinstance(vals[0], list):
            out[key] = [x for v in vals for x in v]
        else:
            out[key] = vals[0] if isinstance(vals[0], str) else sum(vals)
    return out


def summarise(off: dict[str, Any], on: dict[str, Any]) -> dict[str, Any]:
    def lat(r: dict[str, Any], key: str) -> dict[str, float]:
        return {"p50": _pct(r[key], 50), "p95": _pct(r[key], 95), "p99": _pct(r[key], 99)}

    s: dict[str, Any] = {}
    for name, r in (("video_off", off), ("video_on", on)):
        s[name] = {
            "e2e_ms": lat(r, "e2e_ms"), "one_way_ms": lat(r, "one_way_ms"), "sent": r["sent"],
            "lost": r["sent"] - r["used"], "cpu_robot_s": r["cpu_robot_s"], "cpu_operator_s": r["cpu_operator_s"],
        }  # fmt: skip
    s["ratio_on_off"] = {
        k: s["video_on"]["e2e_ms"][k] / s["video_off"]["e2e_ms"][k] for k in ("p50", "p95", "p99")
    }
    s["video"] = {
        "g2g_ms": lat(on, "g2g_ms"), "frames": on["video_frames"], "fps": on["fps"] / max(on.get("runs", 1), 1),
        "missing": on["missing"], "unreadable": on["unreadable"], "out_of_order": on["out_of_order"],
        "size": on["size"],
    }  # fmt: skip
    return s


def table(s: dict[str, Any], camera: str, rounds: int) -> str:
    off, on, v = s["video_off"], s["video_on"], s["video"]
    rows = [
        "| control (arm frames) | video off | video on | on / off |",
        "|---|---:|---:|---:|",
    ]
    for q in ("p50", "p95", "p99"):
        rows.append(
            f"| skeleton in -> line out, {q} (ms) | {off['e2e_ms'][q]:.2f} | {on['e2e_ms'][q]:.2f} "
            f"| {s['ratio_on_off'][q]:.2f} |"
        )
    for q in ("p50", "p99"):
        rows.append(f"| one-way, {q} (ms) | {off['one_way_ms'][q]:.2f} | {on['one_way_ms'][q]:.2f} | |")
    rows.append(f"| frames lost of sent | {off['lost']} of {off['sent']} | {on['lost']} of {on['sent']} | |")
    rows.append(
        f"| CPU s, robot / operator station | {off['cpu_robot_s']:.1f} / {off['cpu_operator_s']:.1f} "
        f"| {on['cpu_robot_s']:.1f} / {on['cpu_operator_s']:.1f} | |"
    )
    g = v["g2g_ms"]
    rows += [
        "",
        f"| camera `{camera}`, {v['size']} VP8 | value |",
        "|---|---:|",
        f"| glass to glass p50 / p95 / p99 (ms) | {g['p50']:.1f} / {g['p95']:.1f} / {g['p99']:.1f} |",
        f"| frames received (per second) | {v['frames']} ({v['fps']:.1f}) |",
        f"| camera frames that never arrived / stamps unreadable / out of order "
        f"| {v['missing']} / {v['unreadable']} / {v['out_of_order']} |",
    ]
    note = (
        f"\n{rounds} runs each, alternating off and on, {LOOPS} x 197 arm frames per run; glass to glass = "
        "decoded at the operator minus the capture time drawn into the picture at the robot (one clock)."
    )
    return "\n".join(rows) + "\n" + note


def write_results(path: Path, text: str, command: str, machine: str) -> None:
    heading = "## The camera channel's figures (bench/video.py)"
    write_generated(path, "bench/video.py", command, machine, text, heading)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=2, help="runs of each condition (default: %(default)s)")
    ap.add_argument("--camera", default="pattern:640x480@30", help="the robot's camera (default: %(default)s)")
    ap.add_argument("--json", default=None, help="write every figure as JSON")
    ap.add_argument("--results", default=None, help="rewrite this script's table in this markdown file")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="telearm-bench-video-"))
    keys = tmp / "keys"
    make_keys(keys)
    robot_file = ROOT / "robots" / "telebot.toml"
    runs: dict[str, list[dict[str, Any]]] = {"off": [], "on": []}
    for i in range(args.rounds):
        for cond in ("off", "on"):
            print(f"  round {i + 1}, video {cond} ...", flush=True)
            runs[cond].append(run(tmp / f"{i}-{cond}", keys, robot_file, args.camera if cond == "on" else None))
    on = _merge(runs["on"])
    on["runs"] = len(runs["on"])
    s = summarise(_merge(runs["off"]), on)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"
    s |= {"machine": machine, "camera": args.camera, "rounds": args.rounds}
    text = table(s, args.camera, args.rounds)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(s, indent=2))
    if args.results:
        command = f"python bench/video.py --rounds {args.rounds} --camera {args.camera} --results {args.results}"
        write_results(Path(args.results), text, command, machine)


if __name__ == "__main__":
    main()

"""Operator motion -> servo pulse, term by term, for the webcam path and the Kinect-file path.

    .venv/bin/python bench/latency.py [--video V] [--recording R] [--json out.json] [--results docs/results.md]
                                      [--skip-firmware] [--trials 10]

Every term is measured in this run, on real motion, through the code the live commands run:

* webcam path: the bundled curl video (../shared/data/video/dumbells.mp4, 30 frames/s) read by
  ``MediaPipeSource`` (the ``video:`` source) into ``run_live`` with the default pipeline and an emulated
  controller on a pseudo-terminal; Kinect-file path: the bundled KERAAL Kinect v2 recording replayed with its
  real timing (``replay``, the ``file:`` source) into the same loop.
* capture/decoding: the source's own seconds reading a frame (``MediaPipeSource.decode_s``); for the file
  path how late the replay yields a frame against its timestamp. The camera's exposure, readout and USB
  transfer (and a live Kinect's own skeleton tracking) are the camera itself and are not counted.
* pose model: ``MediaPipeSource.estimate_s`` (colour conversion and the model); the full model, and the lite
  one when it can run here (``pose_model_available``). The models are then compared on the video, one frame
  of each in turn so that the machine's load hits them alike (``compare_models``): time per frame as a ratio
  to the full model's, and the accuracy cost against the full model: per-joint distance of the arm joints
  and the servo degrees the default pipeline sends. MediaPipe's own landmark smoothing is a delay, not a
  cost: it is the lag (below) of the servo output with smoothing against a run without it.
* pipeline: ``run_live``'s per-frame cost (skeleton in -> bytes handed to the link), the live code path.
* filter lag: the default filter's delay on this motion: per servo, the cross-correlation lag of what the
  default pipeline sends against what the same pipeline with ``--filter none`` sends
  (``telearm.evaluation.metrics.lag_xcorr``), in frames at the source's frame rate -> ms; only servos whose
  two outputs correlate at ``LAG_MIN_PEAK`` or better and move more than 1 degree (as bench/filters.py).
* wire, firmware parse/apply, servo frame wait, ramp: the lines the pipeline sent, written to the real
  firmware in simavr at the source's frame times (paced on the simulated clock), read back from the
  simulator's log. Wire: the line's bytes at the robot file's baud, 10 bits a byte (simavr itself takes 11);
  parse/apply: the busy pin's pulse at the line's LF (the bytes before it are parsed while the rest arrive);
  frame wait: from the end of that apply to each servo's first pulse with the new width (so it includes the
  servo's place in the pulse train), with speed 0 lines; ramp: per servo, the lag of the pulse widths (as
  degrees, on a 1 ms grid) behind the commanded degrees with the robot's speed, minus the same lag with
  speed 0 (which holds the frame wait).
* ``--latency low`` (its own column): the webcam path again with the profile the command line resolves
  (``spec_from_args``: MediaPipe's smoothing off, the filter's ``q`` doubled, every servo's speed 0), its
  lines into the 1 Mbaud firmware build at 1 Mbaud; its cost beside the time saved: the jitter of what it sends
  (per servo the median |second difference| a frame) against the default's and the unfiltered output's, and
  how far its servo output is from the default's. A lag/jitter table over the filter's ``q`` with and without
  MediaPipe's smoothing, on the skeletons of the model comparison, shows where the profile sits.
* floor: what the term comes to with the fastest option that exists (a model, a setting, a baud rate),
  measured where it can run here, or the bound the physics sets; the "how" column says which.

The totals sample each term independently from its measured values (fixed seed), so median and p99 are of the
sum; the goal checked is the issue's: operator motion to pulse, excluding the camera, median <= 60 ms on the
webcam path. ``--results`` rewrites this script's section of docs/results.md between its markers.
"""

from __future__ import annotations

import argparse
import bisect
import inspect
import json
import os
import platform
import sys
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import serial
from numpy.typing import NDArray

from doc_sections import markers, write_generated
from filterbench.scoring import LAG_MIN_PEAK
from firmware import FAST_ELF, _config_pins, measure_sim
from telearm.cli.options import (
    DEFAULT_FILTER,
    LOW_LATENCY_FILTER_PARAMS,
    PipelineSpec,
    build_pipeline,
    spec_from_args,
)
from telearm.evaluation.metrics import lag_xcorr
from telearm.filters import filter_class
from telearm.links import avr
from telearm.links.emulator import emulated_controller
from telearm.links.serial_link import SerialLink
from telearm.pipeline import FrameResult, LiveSummary, Pipeline, run_live
from telearm.servo import load_robot
from telearm.skeleton import Skeleton
from telearm.sources import load_recording
from telearm.sources.replay import replay

FloatArray = NDArray[np.float64]

ROOT = Path(__file__).resolve().parents[1]
VIDEO = ROOT.parent / "shared" / "data" / "video" / "dumbells.mp4"
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
ROBOT = ROOT / "robots" / "telebot.toml"
SCRIPT = "bench/latency.py"
BEGIN, END = markers(SCRIPT)
HEADING = "## Operator motion to servo pulse, term by term (bench/latency.py)"
#: Issue 14's goal: operator motion to pulse, excluding the camera, median on the webcam path.
GOAL_MS = 60.0
ARM_JOINTS = ("ShoulderLeft", "ShoulderRight", "ElbowLeft", "ElbowRight", "WristLeft", "WristRight")
MIN_MOVE_DEG = 1.0
DRAWS = 20_000


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def _stats(v: Iterable[float]) -> dict[str, float]:
    a = np.asarray(list(v), dtype=np.float64)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"n": 0, "min": float("nan"), "median": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {"n": int(a.size), "min": float(a.min()), "median": float(np.median(a)),
            "p99": float(np.percentile(a, 99)), "max": float(a.max())}  # fmt: skip


# -- the host side, through run_live ---------------------------------------------------------------------------


@dataclass
class HostRun:
    """One pass of a source through ``run_live``: per frame what it cost and what it sent."""

    skeletons: list[Skeleton] = field(default_factory=list)
    results: list[FrameResult] = field(default_factory=list)
    arrivals: list[float] = field(default_factory=list)
    host_ms: list[float] = field(default_factory=list)  # capture -> bytes written (webcam)
    pipeline_ms: list[float] = field(default_factory=list)


def _tap(frames: Iterable[Skeleton], run: HostRun) -> Iterator[Skeleton]:
    for sk in frames:
        run.arrivals.append(time.perf_counter())
        run.skeletons.append(sk)
        yield sk


def run_host(frames: Iterable[Skeleton], pipe: Pipeline, capture_clock: Any = None) -> HostRun:
    """``frames`` through the live loop into the emulated controller at the robot's baud."""
    run = HostRun()

    def on_frame(r: FrameResult, s: LiveSummary) -> None:
        run.results.append(r)
        if capture_clock is not None:
            run.host_ms.append(1e3 * (time.perf_counter() - capture_clock.last_capture))

    with emulated_controller() as (port, _ctl), SerialLink(port, pipe.robot.baud) as link:
        summary = run_live(pipe, _tap(frames, run), link, on_frame)
    run.pipeline_ms = [1e3 * c for c in summary.cost_s]
    return run


def _fps(skeletons: list[Skeleton]) -> float:
    return float(1.0 / np.median(np.diff([sk.timestamp for sk in skeletons])))


def _servo(results: list[FrameResult]) -> FloatArray:
    return np.array([r.servo for r in results])


def _offline(skeletons: list[Skeleton], filt: str) -> FloatArray:
    """What the pipeline with ``filt`` sends per frame and servo, frame by frame (``process``)."""
    pipe = build_pipeline(PipelineSpec(robot=str(ROBOT), filter=filt))
    pipe.reset()
    return np.array([pipe.process(sk).servo for sk in skeletons])


def output_lag(x: FloatArray, ref: FloatArray, fps: float) -> dict[str, Any]:
    """Per servo, the lag of ``x`` behind ``ref`` (frames, ms); the median over the measurable servos."""
    per: list[dict[str, float]] = []
    for k in range(x.shape[1]):
        moves = np.nanmax(ref[:, k]) - np.nanmin(ref[:, k]) if np.isfinite(ref[:, k]).any() else 0.0
        lag, peak = lag_xcorr(x[:, k], ref[:, k], round(fps))
        per.append({"servo": k + 1, "lag_frames": lag, "peak": peak, "range_deg": float(moves)})
    ok = [p["lag_frames"] for p in per if p["peak"] >= LAG_MIN_PEAK and p["range_deg"] > MIN_MOVE_DEG]
    frames = float(np.median(ok)) if ok else float("nan")
    return {"per_servo": per, "servos_measured": len(ok), "lag_frames": frames, "lag_ms": 1e3 * frames / fps}


def model_difference(ref: list[Skeleton], other: list[Skeleton]) -> dict[str, Any]:
    """How far ``other`` (a run of another model or setting on the same frames) is from ``ref``: the arm joints'
    distance (mm) and the servo degrees the default pipeline sends (|difference|), median and p95."""
    n = min(len(ref), len(other))
    joints: dict[str, dict[str, float]] = {}
    for name in ARM_JOINTS:
        a = np.array([sk.joint(name) for sk in ref[:n]])
        b = np.array([sk.joint(name) for sk in other[:n]])
        d = 1e3 * np.linalg.norm(a - b, axis=1)
        d = d[np.isfinite(d)]
        joints[name] = {"median_mm": float(np.median(d)), "p95_mm": float(np.percentile(d, 95))}
    sa, sb = _offline(ref[:n], DEFAULT_FILTER), _offline(other[:n], DEFAULT_FILTER)
    diff = np.abs(sa - sb)
    per = [
        {
            "servo": k + 1,
            "median_deg": float(np.nanmedian(diff[:, k])),
            "p95_deg": float(np.nanpercentile(diff[:, k], 95)),
        }
        for k in range(diff.shape[1])
        if np.isfinite(diff[:, k]).any()
    ]
    pooled = diff[np.isfinite(diff)]
    all_d = np.concatenate([[v["median_mm"]] for v in joints.values()])
    return {
        "frames": n,
        "joints": joints,
        "joint_median_mm": float(np.median(all_d)),
        "servos": per,
        "servo_median_deg": float(np.median(pooled)),
        "servo_p95_deg": float(np.percentile(pooled, 95)),
    }


def compare_models(
    video: Path, variants: dict[str, dict[str, Any]], max_frames: int | None = None
) -> dict[str, tuple[list[Skeleton], list[float]]]:
    """Each variant's skeletons and per-frame model time (ms) on ``video``, one frame of each in turn."""
    from telearm.sources.mediapipe_pose import MediaPipeSource

    sources = {name: MediaPipeSource(video, max_frames=max_frames, **opts) for name, opts in variants.items()}
    frames: dict[str, list[Skeleton]] = {name: [] for name in sources}
    for step in zip(*sources.values(), strict=True):
        for name, sk in zip(sources, step, strict=True):
            frames[name].append(sk)
    return {name: (frames[name], [1e3 * x for x in src.estimate_s]) for name, src in sources.items()}


def webcam_path(video: Path) -> dict[str, Any]:
    from telearm.sources.mediapipe_pose import MediaPipeSource, bundled_model_path, pose_model_available

    out: dict[str, Any] = {"video": video.name}
    _say(f"webcam path: {video.name}, full model, through run_live")
    src = MediaPipeSource(video)
    live = run_host(src, build_pipeline(PipelineSpec(robot=str(ROBOT))), capture_clock=src)
    fps = _fps(live.skeletons)
    out |= {"fps": fps, "frames": len(live.skeletons), "decode_ms": [1e3 * s for s in src.decode_s],
            "pose_ms": [1e3 * s for s in src.estimate_s], "pipeline_ms": live.pipeline_ms,
            "host_ms": live.host_ms}  # fmt: skip
    sent = _servo(live.results)
    none = _offline(live.skeletons, "none")
    out["filter_lag"] = output_lag(sent, none, fps)
    out["jitter"], out["jitter_unfiltered"] = jitter(sent), jitter(none)

    ok, why = pose_model_available("lite")
    site = str(bundled_model_path("lite").parents[3]) + os.sep  # the install's own folder: not for the docs
    out["lite_available"], out["lite_why"] = ok, why.replace(site, "")
    variants = {"full": {}, "full, smoothing off": {"smooth": False}}
    if ok:
        variants["lite"] = {"model": "lite"}
    else:
        _say(f"webcam path: lite model not measured: {why}")
    _say(f"webcam path: {', '.join(variants)}, frame by frame in turn (the machine's load hits all alike)")
    runs = compare_models(video, variants)
    ref = runs["full"][0]
    out["model_ms"] = {name: ms for name, (_, ms) in runs.items()}
    out["smoothing_lag"] = output_lag(_offline(ref, DEFAULT_FILTER), _offline(runs["full, smoothing off"][0],
                                      DEFAULT_FILTER), fps)  # fmt: skip
    out["models"] = {name: model_difference(ref, sks) for name, (sks, _) in runs.items() if name != "full"}
    out["tradeoff"] = lag_jitter_tradeoff({"on": ref, "off": runs["full, smoothing off"][0]}, fps)
    out["_lines"] = [r.data for r in live.results]
    out["_times"] = [r.timestamp for r in live.results]
    out["_servo"] = sent
    return out


#: The telearm filter's process noise tried against the lag and jitter it gives: the default's, the profile's,
#: and twice that again.
DEFAULT_Q = float(inspect.signature(filter_class(DEFAULT_FILTER).__init__).parameters["q"].default)
PROFILE_Q = float(LOW_LATENCY_FILTER_PARAMS["q"])  # type: ignore[arg-type]
TRADEOFF_Q = (DEFAULT_Q, PROFILE_Q, 2 * PROFILE_Q)


def _with_q(skeletons: list[Skeleton], q: float) -> FloatArray:
    pipe = build_pipeline(PipelineSpec(robot=str(ROBOT), params={"q": q}))
    pipe.reset()
    return np.array([pipe.process(sk).servo for sk in skeletons])


def lag_jitter_tradeoff(by_smoothing: dict[str, list[Skeleton]], fps: float) -> list[dict[str, Any]]:
    """Per MediaPipe smoothing setting and filter ``q``: the filter's lag behind the unfiltered output of the
    same skeletons, and the jitter of what it sends (the unfiltered row: ``q`` None)."""
    rows = []
    for smoothing, skeletons in by_smoothing.items():
        none = _offline(skeletons, "none")
        rows.append({"smoothing": smoothing, "q": None, "lag_ms": 0.0, **jitter(none)})
        for q in TRADEOFF_Q:
            sent = _with_q(skeletons, q)
            rows.append({"smoothing": smoothing, "q": q, "lag_ms": output_lag(sent, none, fps)["lag_ms"],
                         **jitter(sent)})  # fmt: skip
    return rows


def jitter(servo: FloatArray) -> dict[str, float]:
    """How much the sent servo degrees shake: per servo the median and p95 of |second difference| (degrees a
    frame, a frame: noise shows there, smooth motion hardly), then the median over the servos that moved."""
    d2 = np.abs(np.diff(servo, 2, axis=0))
    keep = [k for k in range(d2.shape[1]) if np.isfinite(d2[:, k]).sum() > 2]
    if not keep:
        return {"median_deg": float("nan"), "p95_deg": float("nan")}
    return {"median_deg": float(np.median([np.nanmedian(d2[:, k]) for k in keep])),
            "p95_deg": float(np.median([np.nanpercentile(d2[:, k], 95) for k in keep]))}  # fmt: skip


def low_latency_spec() -> PipelineSpec:
    """The pipeline ``--latency low`` runs, resolved by the command line's own code."""
    return spec_from_args(argparse.Namespace(robot=str(ROBOT), latency="low"))


def low_latency_path(video: Path, default: dict[str, Any]) -> dict[str, Any]:
    """The webcam path with ``--latency low``: MediaPipe's smoothing off, the profile's filter, speed 0; its lag
    and jitter against the unfiltered output, and how far its servo output is from the default's."""
    from telearm.sources.mediapipe_pose import MediaPipeSource

    _say(f"webcam path, --latency low: {video.name}, full model, smoothing off, through run_live")
    src = MediaPipeSource(video, smooth=False)
    spec = low_latency_spec()
    live = run_host(src, build_pipeline(spec), capture_clock=src)
    fps = _fps(live.skeletons)
    sent = _servo(live.results)
    none = _offline(live.skeletons, "none")
    n = min(len(sent), len(default["_servo"]))
    diff = np.abs(sent[:n] - default["_servo"][:n])
    diff = diff[np.isfinite(diff)]
    return {
        "filter_params": spec.params, "fps": fps, "frames": len(live.skeletons),
        "decode_ms": [1e3 * s for s in src.decode_s], "pose_ms": [1e3 * s for s in src.estimate_s],
        "pipeline_ms": live.pipeline_ms, "host_ms": live.host_ms, "filter_lag": output_lag(sent, none, fps),
        "jitter": jitter(sent), "jitter_unfiltered": jitter(none),
        "vs_default_median_deg": float(np.median(diff)), "vs_default_p95_deg": float(np.percentile(diff, 95)),
        "_lines": [r.data for r in live.results], "_times": [r.timestamp for r in live.results], "_servo": sent,
    }  # fmt: skip


def file_path(recording: Path) -> dict[str, Any]:
    seq = load_recording(recording)
    _say(f"Kinect-file path: {recording.name}, replayed in real time through run_live")
    run = run_host(replay(seq, 1.0), build_pipeline(PipelineSpec(robot=str(ROBOT))))
    ts = np.array([sk.timestamp for sk in run.skeletons])
    arr = np.array(run.arrivals)
    late = 1e3 * ((arr - arr[0]) - (ts - ts[0]))
    fps = _fps(run.skeletons)
    sent = _servo(run.results)
    return {
        "recording": recording.name, "fps": fps, "frames": len(run.skeletons), "capture_ms": late.tolist(),
        "pipeline_ms": run.pipeline_ms, "filter_lag": output_lag(sent, _offline(run.skeletons, "none"), fps),
        "_lines": [r.data for r in run.results], "_times": ts.tolist(), "_servo": sent,
    }  # fmt: skip


# -- the robot side, the real firmware in simavr ---------------------------------------------------------------


def _sim_cycle(log_path: Path) -> int:
    """The newest cycle in the simulator's log, from its tail (cheap enough to poll every millisecond)."""
    with log_path.open("rb") as f:
        f.seek(0, os.SEEK_END)
        f.seek(max(0, f.tell() - 512))
        lines = f.read().decode(errors="replace").splitlines()
    for line in reversed(lines[1:] if len(lines) > 1 else lines):
        head = line.split(maxsplit=1)
        if head and head[0].isdigit():
            return int(head[0])
    return 0


def speed_zero(lines: list[bytes], servo: FloatArray, pipe: Pipeline) -> list[bytes]:
    """The same targets as speed-0 lines (the controller moves at once: no ramp), in the pipeline's protocol."""
    out = []
    for data, targets in zip(lines, servo, strict=True):
        if not data:
            out.append(b"")
            continue
        send = np.isfinite(targets)
        cmds = [c for c, s in zip(pipe.map.commands(np.where(send, targets, 0.0), np.zeros(len(targets))), send,
                                  strict=True) if s]  # fmt: skip
        out.append(pipe.protocol.encode(cmds, pipe.robot.checksum))
    return out


def firmware_stream(lines: list[bytes], times: list[float], elf: Path, baud: int) -> dict[str, Any]:
    """Write ``lines`` to the firmware in simavr at ``times`` (simulated clock); what the log shows per line."""
    pins, busy = _config_pins()
    keep = [(d, t) for d, t in zip(lines, times, strict=True) if d]
    with avr.avr_session(elf, baud=baud) as s:
        port = serial.Serial(s.pty, baud, timeout=10)
        port.write(b"<V>\n")
        if not port.readline().startswith(b"VER"):
            raise RuntimeError("the firmware did not answer <V>")
        c0 = s.wait_cycle(s.log().last_cycle + avr.CPU_HZ // 20).last_cycle
        for data, t in keep:
            due = c0 + int((t - keep[0][1]) * avr.CPU_HZ)
            deadline = time.monotonic() + 30
            while _sim_cycle(s.log_path) < due:
                if time.monotonic() > deadline:
                    raise TimeoutError("the simulator stopped advancing")
                time.sleep(0.001)
            port.write(data)
        log = s.wait_cycle(_sim_cycle(s.log_path) + avr.CPU_HZ // 5)
        port.close()
    rx = [e for e in log.uart if e.direction == "R"][4:]
    busy_pulses = log.pulses(*busy)
    busy_rise = [r for r, _ in busy_pulses]
    servo_pulses = [log.pulses(p, b) for p, b in pins]
    per_line = []
    k = 0
    for n, (data, _) in enumerate(keep):
        got = rx[k : k + len(data)]
        k += len(data)
        # one busy pulse per received byte, then the frame rebuild once no byte waits, as bench/firmware.py
        # counts them: the line's are those from its first byte to the next line's; from its LF's on, the
        # apply
        at = bisect.bisect_right(busy_rise, got[0].cycle)
        upto = (bisect.bisect_right(busy_rise, rx[k].cycle) if n + 1 < len(keep) and k < len(rx)
                else len(busy_pulses))  # fmt: skip
        mine = busy_pulses[at:upto]
        if len(got) < len(data):
            raise RuntimeError("the simulator's log is missing received bytes")
        lf = got[-1].cycle
        # bytes back to back at 1 Mbaud: the busy pin can stay high from one byte into the next (fewer pulses
        # than bytes); then the apply is every pulse still running at the LF
        merged = len(mine) < len(data)
        apply = [(r, w) for r, w in mine if r + w > lf] if merged else mine[len(data) - 1 :]
        # No busy pulse at the LF in the log (seen under heavy load): the line's apply is not counted, and its
        # frame wait runs from the LF; the lines where it happened are counted.
        per_line.append({"first": got[0].cycle, "lf": lf,
                         "apply_end": apply[-1][0] + apply[-1][1] if apply else lf,
                         "apply_cycles": sum(w for _, w in apply) if apply else float("nan"),
                         "parse_cycles": sum(w for _, w in mine) if apply else float("nan"),
                         "bytes": len(data), "busy_merged": merged and bool(apply),
                         "no_apply_pulse": not apply})  # fmt: skip
    return {"lines": per_line, "servo_pulses": servo_pulses, "last_cycle": log.last_cycle,
            "resets": len(log.resets)}  # fmt: skip


def _moves(data: bytes) -> dict[int, float]:
    """servo id -> angle of one telearm-ascii line (``<id,angle,speed>`` frames)."""
    out = {}
    for frame in data.decode("ascii").strip().split(">"):
        if frame.startswith("<"):
            sid, angle, _ = frame[1:].split(",")
            out[int(sid)] = float(angle)
    return out


def _us(angle: float) -> float:
    return 500.0 + angle * 2000.0 / 180.0  # firmware config.h: 0 deg 500 us, 180 deg 2500 us, every channel


def frame_wait(stream: dict[str, Any], lines: list[bytes]) -> list[float]:
    """Per (line, servo) whose width changes: ms from the line's apply to that servo's first pulse at it."""
    waits = []
    kept = [d for d in lines if d]
    info = stream["lines"]
    prev: dict[int, float] = {}
    for i, data in enumerate(kept):
        end = info[i]["apply_end"]
        nxt = info[i + 1]["apply_end"] if i + 1 < len(info) else stream["last_cycle"]
        for sid, angle in _moves(data).items():
            want = _us(angle)
            if sid in prev and abs(_us(prev[sid]) - want) <= 1.0:
                continue
            prev[sid] = angle
            hit = next((r for r, w in stream["servo_pulses"][sid - 1]
                        if r > end and abs(w / (avr.CPU_HZ / 1e6) - want) <= 1.0), None)  # fmt: skip
            if hit is not None and hit < nxt:
                waits.append(1e3 * (hit - end) / avr.CPU_HZ)
    return waits


def pulse_lag(stream: dict[str, Any], lines: list[bytes]) -> FloatArray:
    """Per servo, the lag (ms) of the pulse widths behind the commanded angles on a 1 ms simulated grid
    (NaN where the two do not correlate at ``LAG_MIN_PEAK`` or the servo moves under 1 degree)."""
    kept = [d for d in lines if d]
    info = stream["lines"]
    ms = avr.CPU_HZ // 1000
    start, stop = info[0]["apply_end"], stream["last_cycle"]
    grid = np.arange(start, stop, ms)
    lags = []
    for sid, pulses in enumerate(stream["servo_pulses"], start=1):
        cmd_t = [info[i]["apply_end"] for i, d in enumerate(kept) if sid in _moves(d)]
        cmd_v = [_moves(d)[sid] for d in kept if sid in _moves(d)]
        if len(cmd_v) < 3 or max(cmd_v) - min(cmd_v) <= MIN_MOVE_DEG:
            lags.append(np.nan)
            continue
        target = np.array(cmd_v)[np.clip(np.searchsorted(cmd_t, grid, side="right") - 1, 0, None)]
        target[grid < cmd_t[0]] = np.nan
        rise = np.array([r for r, _ in pulses])
        deg = np.array([(w / (avr.CPU_HZ / 1e6) - 500.0) * 180.0 / 2000.0 for _, w in pulses])
        at = np.searchsorted(rise, grid, side="right") - 1
        pulse = np.where(at >= 0, deg[np.clip(at, 0, None)], np.nan)
        lag, peak = lag_xcorr(pulse, target, 300)
        lags.append(lag if peak >= LAG_MIN_PEAK else np.nan)
    return np.array(lags)


def _faster(servo: FloatArray, times: list[float], pipe: Pipeline) -> float:
    """Share of frame steps where some servo's commanded motion is faster than its ramp speed."""
    v = np.abs(np.diff(servo, axis=0)) / np.diff(times)[:, None]
    with np.errstate(invalid="ignore"):
        fast = np.any(v > pipe.map.speeds, axis=1)
    return float(np.mean(fast))


def robot_side(path: dict[str, Any], baud: int) -> dict[str, Any]:
    pipe = build_pipeline(PipelineSpec(robot=str(ROBOT)))
    lines, times = path["_lines"], path["_times"]
    zero = speed_zero(lines, path["_servo"], pipe)
    _say("  firmware in simavr: speed-0 lines")
    s0 = firmware_stream(zero, times, avr.DEFAULT_ELF, baud)
    _say("  firmware in simavr: the pipeline's lines (the robot's speed)")
    sv = firmware_stream(lines, times, avr.DEFAULT_ELF, baud)
    lag0, lagv = pulse_lag(s0, zero), pulse_lag(sv, lines)
    ramp = lagv - lag0
    ok = np.isfinite(ramp)
    return {
        "baud": baud,
        "line_bytes": [d["bytes"] for d in sv["lines"]],
        "wire_ms": [1e3 * d["bytes"] * 10 / baud for d in sv["lines"]],
        "wire_sim_ms": [1e3 * (d["lf"] - d["first"]) / avr.CPU_HZ for d in sv["lines"]],
        "apply_us": [d["apply_cycles"] / (avr.CPU_HZ / 1e6) for d in sv["lines"]],
        "parse_apply_us": [d["parse_cycles"] / (avr.CPU_HZ / 1e6) for d in sv["lines"]],
        "frame_wait_ms": frame_wait(s0, zero),
        "pulse_lag_speed0_ms": lag0.tolist(),
        "pulse_lag_robot_speed_ms": lagv.tolist(),
        "ramp_ms_per_servo": ramp.tolist(),
        "ramp_ms": float(np.median(ramp[ok])) if ok.any() else float("nan"),
        "share_faster_than_speed": _faster(path["_servo"], path["_times"], pipe),
        "servos_measured": int(ok.sum()),
        "lines_without_apply_pulse": sum(d["no_apply_pulse"] for st in (s0, sv) for d in st["lines"]),
        "resets": s0["resets"] + sv["resets"],
    }


def robot_side_low(path: dict[str, Any]) -> dict[str, Any]:
    """The ``--latency low`` lines (speed 0 already: no ramp) into the 1 Mbaud firmware build at 1 Mbaud."""
    baud = 1_000_000
    _say("  firmware in simavr: the --latency low lines, 1 Mbaud build")
    lines = path["_lines"]
    st = firmware_stream(lines, path["_times"], FAST_ELF, baud)
    return {
        "baud": baud,
        "line_bytes": [d["bytes"] for d in st["lines"]],
        "wire_ms": [1e3 * d["bytes"] * 10 / baud for d in st["lines"]],
        "apply_us": [d["apply_cycles"] / (avr.CPU_HZ / 1e6) for d in st["lines"]],
        "frame_wait_ms": frame_wait(st, lines),
        "ramp_ms": 0.0,  # every line is speed 0: the robot side moves at once
        "lines_busy_merged": sum(d["busy_merged"] for d in st["lines"]),
        "lines_without_apply_pulse": sum(d["no_apply_pulse"] for d in st["lines"]),
        "resets": st["resets"],
    }


# -- the table -------------------------------------------------------------------------------------------------


def _total(samples: list[list[float] | float], rng: np.random.Generator) -> dict[str, float]:
    draws = np.zeros(DRAWS)
    for s in samples:
        if isinstance(s, list):
            a = np.asarray(s, dtype=np.float64)
            a = a[np.isfinite(a)]
            draws += rng.choice(a, DRAWS) if a.size else 0.0
        elif np.isfinite(s):
            draws += s
    return {"median": float(np.median(draws)), "p99": float(np.percentile(draws, 99))}


def build_rows(res: dict[str, Any]) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The table's rows: per term, each path's samples (a list: per frame; a float: one lag), floor and how."""
    w, f, lo = res.get("webcam"), res["file"], res.get("low")
    fw_w, fw_f, fw_l = (w or {}).get("robot"), f.get("robot"), (lo or {}).get("robot")
    fast = res.get("firmware_1m")
    nan = float("nan")
    rows: list[dict[str, Any]] = []

    def row(term: str, ws: Any, ls: Any, fs: Any, floor: float, how: str) -> None:
        rows.append({"term": term, "webcam": ws, "low": ls, "file": fs, "floor": floor, "how": how})

    lite = w is not None and "lite" in w["model_ms"]
    row(
        "capture / decoding",
        w["decode_ms"] if w else None,
        lo["decode_ms"] if lo else None,
        f["capture_ms"],
        0.0,
        "a camera handing over raw frames: no decode (file: the replay on time)",
    )
    full = w["pose_ms"] if w else None
    if lite:
        pose_floor = float(np.median(full)) * float(
            np.median(w["model_ms"]["lite"]) / np.median(w["model_ms"]["full"])
        )
        pose_how = "lite model: the full model's median times lite/full of the same run"
    else:
        pose_floor = float(np.median(full)) if full else nan
        pose_how = "full model, median: the fastest that runs here (lite: below)"
    row("pose model (MediaPipe full)", full, lo["pose_ms"] if lo else None, None, pose_floor, pose_how)
    row(
        "pose smoothing lag (MediaPipe)",
        w["smoothing_lag"]["lag_ms"] if w else None,
        0.0 if lo else None,
        None,
        0.0,
        "--pose-smoothing off",
    )
    row(
        "pipeline (run_live: skeleton -> bytes written)",
        w["pipeline_ms"] if w else None,
        lo["pipeline_ms"] if lo else None,
        f["pipeline_ms"],
        float(np.min(f["pipeline_ms"])),
        "today's fastest frame (file path)",
    )
    row(
        f"filter lag ({DEFAULT_FILTER}; low: its q doubled)",
        w["filter_lag"]["lag_ms"] if w else None,
        lo["filter_lag"]["lag_ms"] if lo else None,
        f["filter_lag"]["lag_ms"],
        0.0,
        "--filter none (unfiltered jitter)",
    )
    bytes_med = float(np.median(fw_f["line_bytes"])) if fw_f else nan
    row(
        f"wire ({fw_f['baud'] if fw_f else '-'} baud; low: 1 Mbaud; 8N1)",
        fw_w["wire_ms"] if fw_w else None,
        fw_l["wire_ms"] if fw_l else None,
        fw_f["wire_ms"] if fw_f else None,
        1e3 * bytes_med * 10 / 1_000_000,
        "the same line at 1 Mbaud",
    )
    row(
        "firmware apply at the LF",
        [u / 1e3 for u in fw_w["apply_us"]] if fw_w else None,
        [u / 1e3 for u in fw_l["apply_us"]] if fw_l else None,
        [u / 1e3 for u in fw_f["apply_us"]] if fw_f else None,
        float(np.nanmin(fw_f["apply_us"])) / 1e3 if fw_f else nan,
        "fastest line measured",
    )
    row(
        "servo frame wait (incl. place in the pulse train)",
        fw_w["frame_wait_ms"] if fw_w else None,
        fw_l["frame_wait_ms"] if fw_l else None,
        fw_f["frame_wait_ms"] if fw_f else None,
        float(np.min(fw_f["frame_wait_ms"])) if fw_f else nan,
        "fastest (line, servo) measured",
    )
    row(
        "ramp (robot speed vs speed 0)",
        fw_w["ramp_ms"] if fw_w else None,
        fw_l["ramp_ms"] if fw_l else None,
        fw_f["ramp_ms"] if fw_f else None,
        0.0,
        "speed = 0 in the robot file",
    )
    rng = np.random.default_rng(14)
    totals = {}
    for key in ("webcam", "low", "file"):
        samples = [r[key] for r in rows if r[key] is not None]
        totals[key] = _total(samples, rng) if samples else {"median": nan, "p99": nan}
    totals["floor"] = float(np.nansum([r["floor"] for r in rows]))
    if fast:
        totals["first_byte_to_pulse_1m_ms"] = fast["e2e_sim_ms"]
    return rows, totals


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, list):
        s = _stats(v)
        if s["n"] == 0:
            return "-"
        return f"{s['median']:.2f} ({s['p99']:.2f})"
    return "n/a" if not np.isfinite(v) else f"{v:.1f}"


def remaining(rows: list[dict[str, Any]], key: str) -> list[tuple[str, float]]:
    """The terms of column ``key`` that are not zero, as (term, median ms), largest first."""
    out = []
    for r in rows:
        v = r[key]
        if v is None:
            continue
        m = float(np.nanmedian(v)) if isinstance(v, list) else float(v)
        if np.isfinite(m) and m > 0.0:
            out.append((r["term"].split(" (")[0], m))
    return sorted(out, key=lambda t: -t[1])


def _notes(res: dict[str, Any], totals: dict[str, Any]) -> list[str]:
    goal, low = totals["webcam"]["median"], totals["low"]["median"]
    verdict = "met" if goal <= GOAL_MS else "not met"
    low_verdict = "met" if low <= GOAL_MS else "not met"
    with_low = f"; {low:.1f} ms with `--latency low`, {low_verdict}" if low == low else ""
    out = [
        f"Goal (issue 14): operator motion to pulse, excluding the camera, median <= {GOAL_MS:.0f} ms on the "
        f"webcam path: {goal:.1f} ms by default, {verdict}{with_low}."
    ]
    lo, w = res.get("low"), res.get("webcam")
    if lo:
        left = remaining(build_rows(res)[0], "low")
        out.append(
            "What is left with `--latency low`, largest first (medians, ms): "
            + ", ".join(f"{t} {m:.1f}" for t, m in left)
            + ". The pose model is this CPU's floor: no faster model runs here (below)."
        )
    if lo and w:
        out.append(
            f"What `--latency low` costs (webcam path, servo degrees sent; jitter: per servo the median of "
            f"|second difference| a frame, median over the servos): jitter {w['jitter']['median_deg']:.2f} deg by "
            f"default, {lo['jitter']['median_deg']:.2f} with the profile (unfiltered: "
            f"{lo['jitter_unfiltered']['median_deg']:.2f}; p95 {w['jitter']['p95_deg']:.1f}, "
            f"{lo['jitter']['p95_deg']:.1f}, {lo['jitter_unfiltered']['p95_deg']:.1f}); the profile's output "
            f"differs from the default's by {lo['vs_default_median_deg']:.2f} deg median, "
            f"{lo['vs_default_p95_deg']:.1f} p95 (most of it the lag it removes). Filter: `{DEFAULT_FILTER}` with "
            + ", ".join(f"{k}={v:g}" for k, v in lo["filter_params"].items())
            + "; the robot's ramp off (speed 0; the controller still clamps to the robot file's limits)."
        )
    for key in ("webcam", "file"):
        rb = res.get(key, {}).get("robot")
        if rb:
            name = "Webcam" if key == "webcam" else "Kinect-file"
            out.append(
                f"{name} path: the commanded motion is faster than the robot's ramp speed on "
                f"{100 * rb['share_faster_than_speed']:.0f} % of frame steps (some servo); the ramp is measured "
                f"on {rb['servos_measured']} of 8 servos; {int(np.median(rb['line_bytes']))} bytes a line."
            )
    for key, name in (("webcam", "webcam"), ("low", "`--latency low`"), ("file", "Kinect-file")):
        rb = (res.get(key) or {}).get("robot") or {}
        if rb.get("lines_without_apply_pulse") or rb.get("resets"):
            out.append(
                f"{name} path, firmware in simavr: {rb.get('lines_without_apply_pulse', 0)} lines without a busy "
                "pulse at their LF in the simulator's log (their apply not counted, their frame wait counted "
                f"from the LF), {rb.get('resets', 0)} resets of the simulated MCU."
            )
    merged = ((res.get("low") or {}).get("robot") or {}).get("lines_busy_merged", 0)
    if merged:
        out.append(
            f"`--latency low` at 1 Mbaud: on {merged} lines the busy pin stayed high from one byte into the next; "
            "their apply is counted from the pulse running at the LF (a few bytes' parsing more)."
        )
    fast = res.get("firmware_1m")
    if fast:
        e = fast["e2e_sim_ms"]
        out.append(
            f"1 Mbaud build, first byte of an 8-servo line -> first new pulse (bench/firmware.py `measure_sim`, "
            f"{fast['trials']} trials): median {e['median']:.1f} ms ({e['min']:.1f} to {e['max']:.1f})."
        )
    w = res.get("webcam")
    if w:
        out.append(
            "Webcam path measured directly, frame read -> bytes written to the serial port (host only): "
            f"{_cell(w['host_ms'])} ms."
        )
    return out


def _model_table(w: dict[str, Any]) -> list[str]:
    out = [
        "Pose models on the same video against the full model (smoothing on), run frame by frame in turn: "
        "per-frame time, the arm joints' distance, and the servo degrees the default pipeline sends:",
        "",
        "| model | frames | ms per frame, median (p99) | median time / full's | arm joints, median mm "
        "| servo, median deg | servo, p95 deg |",
        "|---|---|---|---|---|---|---|",
        f"| full (default) | {len(w['model_ms']['full'])} | {_cell(w['model_ms']['full'])} | 1 | 0 | 0 | 0 |",
    ]
    full = float(np.median(w["model_ms"]["full"]))
    for name, d in w["models"].items():
        ratio = np.median(w["model_ms"][name]) / full
        out.append(
            f"| {name} | {d['frames']} | {_cell(w['model_ms'][name])} | {ratio:.2f} | {d['joint_median_mm']:.1f} "
            f"| {d['servo_median_deg']:.2f} | {d['servo_p95_deg']:.2f} |"
        )
    if not w["lite_available"]:
        out += ["", f"Lite model not measured: {w['lite_why']}."]
    return out


def table(res: dict[str, Any]) -> str:
    rows, totals = build_rows(res)
    head = ("term", "webcam: median (p99) ms", "webcam, --latency low", "Kinect file: median (p99) ms", "floor ms",
            "floor: how")  # fmt: skip
    body = [(r["term"], _cell(r["webcam"]), _cell(r["low"]), _cell(r["file"]), _cell(r["floor"]), r["how"])
            for r in rows]  # fmt: skip
    tw, tl, tf = totals["webcam"], totals["low"], totals["file"]
    body.append(
        (
            "**operator motion -> pulse**",
            f"{tw['median']:.1f} ({tw['p99']:.1f})",
            f"{tl['median']:.1f} ({tl['p99']:.1f})",
            f"{tf['median']:.1f} ({tf['p99']:.1f})",
            f"{totals['floor']:.1f}",
            "webcam path, every floor at once",
        )
    )
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in body]
    for note in _notes(res, totals):
        lines += ["", note]
    if res.get("webcam"):
        lines += ["", *_model_table(res["webcam"])]
        lines += ["", *_tradeoff_table(res["webcam"])]
    return "\n".join(lines)


def _tradeoff_table(w: dict[str, Any]) -> list[str]:
    out = [
        "Lag against jitter on the same video (the full model's skeletons with and without MediaPipe's smoothing, "
        f"frame by frame through the default pipeline): the `{DEFAULT_FILTER}` filter's lag behind the unfiltered "
        "output of the same skeletons, and the jitter of what is sent (per servo the median and p95 of |second "
        "difference| a frame, median over the servos). MediaPipe's own smoothing lag is the row above's "
        f"({_cell(w['smoothing_lag']['lag_ms'])} ms, on top of the filter's).",
        "",
        "| MediaPipe smoothing | filter q | filter lag ms | jitter, median deg | jitter, p95 deg | |",
        "|---|---|---|---|---|---|",
    ]
    for r in w["tradeoff"]:
        q = "none (unfiltered)" if r["q"] is None else f"{r['q']:g}"
        note = ""
        if r["q"] == DEFAULT_Q and r["smoothing"] == "on":
            note = "default"
        elif r["q"] == PROFILE_Q and r["smoothing"] == "off":
            note = "`--latency low`"
        out.append(f"| {r['smoothing']} | {q} | {_cell(r['lag_ms'])} | {r['median_deg']:.2f} | {r['p95_deg']:.2f} "
                   f"| {note} |")  # fmt: skip
    return out


def write_results(path: Path, text: str, command: str, machine: str) -> None:
    write_generated(path, SCRIPT, command, machine, text, HEADING)


def _jsonable(o: Any) -> Any:
    return o.tolist() if hasattr(o, "tolist") else str(o)


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--video", type=Path, default=VIDEO)
    ap.add_argument("--recording", type=Path, default=RECORDING)
    ap.add_argument("--json", type=Path, default=None, help="write every figure as JSON")
    ap.add_argument("--results", type=Path, default=None, help="rewrite this script's section of this markdown")
    ap.add_argument("--skip-firmware", action="store_true", help="no simavr terms")
    ap.add_argument("--trials", type=int, default=10, help="bench/firmware.py trials for the 1 Mbaud floor")
    args = ap.parse_args()
    robot = load_robot(ROBOT)
    res: dict[str, Any] = {}
    if args.video.is_file():
        try:
            res["webcam"] = webcam_path(args.video)
            res["low"] = low_latency_path(args.video, res["webcam"])
        except ImportError as e:
            _say(f"webcam path skipped: {e}")
    else:
        _say(f"webcam path skipped: {args.video} is absent")
    res["file"] = file_path(args.recording)
    ok, why = avr.avr_available()
    if args.skip_firmware or not ok:
        _say(f"firmware terms skipped: {why or '--skip-firmware'}")
    else:
        avr.build(("build/telearm-fw.elf", f"build/{FAST_ELF.name}", "build/telearm-sim"))
        for key in ("webcam", "file"):
            if key in res:
                _say(f"{key} path, robot side")
                res[key]["robot"] = robot_side(res[key], robot.baud)
        if "low" in res:
            _say("webcam path, --latency low, robot side")
            res["low"]["robot"] = robot_side_low(res["low"])
        _say("1 Mbaud first byte -> pulse (bench/firmware.py measure_sim)")
        res["firmware_1m"] = measure_sim(FAST_ELF, 1_000_000, args.trials)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs"
    text = table(res)
    print(text)
    for key in ("webcam", "low", "file"):
        for k in [k for k in res.get(key, {}) if k.startswith("_")]:
            del res[key][k]
    _, totals = build_rows(res)
    res |= {"machine": machine, "totals": totals, "goal_ms": GOAL_MS}
    if args.json:
        args.json.write_text(json.dumps(res, indent=1, default=_jsonable))
    if args.results:
        write_results(args.results, text, "python bench/latency.py --results docs/results.md", machine)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

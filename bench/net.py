"""Network figures: the two stations as real processes over Zenoh (QUIC, mutual TLS) on loopback.

    .venv/bin/python bench/net.py [--json out.json] [--results docs/results.md] [--skip-firmware]

Every scenario runs ``telearm robot`` and ``telearm operator`` as two processes with the bundled KERAAL
recording (197 frames at 30 frames/s; three times in a row for the clean run and the one-process pipeline
it is compared with, twice for the partition) and the paper's robot with its limits narrowed to 20..160 degrees,
so the recorded motion is clamped; faults come from a UDP proxy on loopback (telearm.net.fault_proxy).
The controller is the emulated one on a pseudo-terminal (detach on watchdog), its own record of every
move is what is judged; the SIGKILL scenario also runs against the real firmware in simavr.

* one-way latency: the robot's wall clock at receipt minus the operator's at sending (same host, one clock);
* added latency: skeleton in at the operator -> command line handed to the serial link at the robot,
  minus the same path in one process (``Pipeline.process`` then ``write_frame``), per frame, p50 and p99;
* hold and rest: when the robot held and rested after the last frame it received (its own monotonic
  clock), and for the partition from the moment the proxy cut the link;
* frames lost: sent by the operator minus used by the robot (lost on the wire, dropped by Zenoh behind a
  newer one, or refused);
* robot-station crash: from SIGKILL and from the last move the controller received to its watchdog firing.

``--results`` rewrites the part of docs/results.md between this script's markers with the table.
"""

from __future__ import annotations

import argparse
import json
import platform
import signal
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.links import avr
from telearm.links.serial_link import SerialLink
from telearm.net.fault_proxy import FaultProxy, Faults
from telearm.net.keys import make_keys
from telearm.net.rig import (
    Cable,
    RecordingController,
    StationRig,
    outside_limits,
    read_trace,
    recording_controller,
    wait_until,
)
from telearm.servo import Robot, load_robot
from telearm.sources import load_recording
from telearm.sources.replay import replay

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
BEGIN, END = "<!-- bench/net.py: begin -->", "<!-- bench/net.py: end -->"
WATCHDOG_MS = 300


def _narrow_robot(folder: Path) -> Path:
    text = (ROOT / "robots" / "telebot.toml").read_text()
    text = text.replace("limits = [0.0, 180.0]", "limits = [20.0, 160.0]").replace("rest = 180.0", "rest = 160.0")
    path = folder / "telebot-narrow.toml"
    path.write_text(text)
    return path


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def _modes(rig: StationRig) -> list[dict[str, Any]]:
    return rig.robot_events("mode")


def _frames_used(rig: StationRig) -> list[dict[str, Any]]:
    return [r for r in read_trace(rig.robot_trace) if r.get("line") == "frame"]


def _last(events: list[dict[str, Any]], mode: str) -> dict[str, Any] | None:
    found = [e for e in events if e["mode"] == mode]
    return found[-1] if found else None


def _stop(proc: Any) -> None:
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=30)


def run_stations(
    folder: Path, keys: Path, robot_file: Path, robot: Robot, faults: Faults | None, partition_s: float = 0.0,
    loops: int = 1,
) -> dict[str, Any]:  # fmt: skip
    """One operator run through the proxy with ``faults``; the figures of that run."""
    folder.mkdir(parents=True, exist_ok=True)
    cut_at = float("nan")
    with StationRig(folder, keys, robot_file) as rig, recording_controller(timeout_action="detach") as (port, ctl):
        proc, out = rig.start_robot(port, "--watchdog-ms", str(WATCHDOG_MS))
        if not rig.wait_robot_ready(out):
            raise RuntimeError(out.read_text())
        with FaultProxy(rig.robot_port, seed=13) as proxy:
            op, op_out = rig.start_operator(proxy.port, RECORDING, "--loop", str(loops))
            if not wait_until(lambda: bool(rig.robot_events("session")), 30):
                raise RuntimeError(op_out.read_text())
            if faults is not None:
                proxy.set_faults(faults)
            if partition_s:
                time.sleep(1.5)
                cut_at = time.monotonic()
                proxy.partition(partition_s)
            if op.wait(timeout=120) != 0:
                raise RuntimeError(op_out.read_text())
            wait_until(lambda: (_last(_modes(rig), "resting") or {}).get("mono", 0) > 0, 10)
            wait_until(lambda: False, 0.2)
        _stop(proc)
        sent = read_trace(folder / "operator.trace")
        used = _frames_used(rig)
        modes = _modes(rig)
        summary = rig.robot_events("summary")[-1]
    arrival = {r["seq"]: r["arrival_ns"] for r in sent}
    one_way = [(r["recv_wall_ns"] - r["sent_ns"]) / 1e6 for r in used]
    e2e = [(r["wall_ns"] - arrival[r["seq"]]) / 1e6 for r in used if r["seq"] in arrival]
    hold, rest = _last(modes, "holding"), _last(modes, "resting")
    res: dict[str, Any] = {
        "sent": len(sent),
        "used": len(used),
        "lost": len(sent) - len(used),
        "refused": summary["refused"],
        "outside_limits": len(outside_limits(robot, ctl.moves)),
        "moves": len(ctl.moves),
        "one_way_ms_p50": _pct(one_way, 50),
        "one_way_ms_p99": _pct(one_way, 99),
        "e2e_ms": e2e,
        "hold_after_last_frame_s": hold["since_last_frame_s"] if hold else float("nan"),
        "rest_after_last_frame_s": rest["since_last_frame_s"] if rest else float("nan"),
        "proxy": vars(proxy.counters),
    }
    if partition_s:
        after = [e for e in modes if e["mono"] > cut_at]
        h = next((e for e in after if e["mode"] == "holding"), None)
        r = next((e for e in after if e["mode"] == "resting"), None)
        res["hold_after_cut_s"] = h["mono"] - cut_at if h else float("nan")
        res["rest_after_cut_s"] = r["mono"] - cut_at if r else float("nan")
        res["rejoined"] = any(e["mode"] == "tracking" for e in after)
        back = [r for r in used if r["mono"] > cut_at + partition_s]
        res["resumed_after_partition_end_s"] = back[0]["mono"] - cut_at - partition_s if back else float("nan")
    return res


def local_pipeline(robot_file: Path, loops: int) -> list[float]:
    """The same frames through the whole pipeline in one process: skeleton in -> line handed to the link."""
    pipe = build_pipeline(PipelineSpec(robot=str(robot_file), retarget="paper"))  # what the operator runs
    cost: list[float] = []
    seq = load_recording(RECORDING)
    with recording_controller(timeout_action="detach") as (port, _ctl), SerialLink(port, 115200) as link:
        for sk in (frame for _ in range(loops) for frame in replay(seq, 1.0)):
            t0 = time.time_ns()
            result = pipe.process(sk)
            if result.data:
                link.write_frame(result.data)
            cost.append((time.time_ns() - t0) / 1e6)
    return cost


def operator_restart(folder: Path, keys: Path, robot_file: Path, robot: Robot) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    with StationRig(folder, keys, robot_file) as rig, recording_controller(timeout_action="detach") as (port, ctl):
        proc, out = rig.start_robot(port, "--watchdog-ms", str(WATCHDOG_MS))
        rig.wait_robot_ready(out)
        first, _ = rig.start_operator(rig.robot_port, RECORDING, trace="first")
        wait_until(lambda: bool(rig.robot_events("session")), 30)
        time.sleep(2.0)
        killed = time.monotonic()
        first.kill()
        first.wait()
        second, _ = rig.start_operator(rig.robot_port, RECORDING, trace="second")
        second.wait(timeout=120)
        wait_until(lambda: (_last(_modes(rig), "resting") or {}).get("mono", 0) > killed + 3, 10)
        _stop(proc)
        modes = [e for e in _modes(rig) if e["mono"] > killed]
        takeover = rig.robot_events("takeover")
    h = next((e for e in modes if e["mode"] == "holding"), None)
    r = next((e for e in modes if e["mode"] == "resting"), None)
    return {
        "hold_after_kill_s": h["mono"] - killed if h else float("nan"),
        "rest_after_kill_s": r["mono"] - killed if r else float("nan"),
        "takeover_after_kill_s": takeover[0]["mono"] - killed if takeover else float("nan"),
        "takeovers": len(takeover),
        "outside_limits": len(outside_limits(robot, ctl.moves)),
    }


def robot_crash(folder: Path, keys: Path, robot_file: Path, robot: Robot) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    with StationRig(folder, keys, robot_file) as rig, recording_controller(timeout_action="detach") as (port, ctl):
        proc, out = rig.start_robot(port, "--watchdog-ms", str(WATCHDOG_MS))
        rig.wait_robot_ready(out)
        op, _ = rig.start_operator(rig.robot_port, RECORDING)
        wait_until(lambda: len(ctl.moves) > 8 * 60, 30)
        killed = time.monotonic()
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        wait_until(lambda: any(t > killed for t in ctl.timeout_at), 5)
        detached = not any(c.attached for c in ctl.snapshot().values())
        op.terminate()
        op.wait(timeout=30)
    fired = [t for t in ctl.timeout_at if t > killed]
    last_move = max(m.mono for m in ctl.moves if m.mono <= killed + 1.0)
    return {
        "watchdog_ms": WATCHDOG_MS,
        "stop_after_kill_s": fired[0] - killed if fired else float("nan"),
        "stop_after_last_move_s": fired[0] - last_move if fired else float("nan"),
        "detached": detached,
        "outside_limits": len(outside_limits(robot, ctl.moves)),
    }


def robot_crash_firmware(folder: Path, keys: Path, robot_file: Path) -> dict[str, Any]:
    """SIGKILL against the firmware's detach build in simavr; times in simulated milliseconds."""
    ok, why = avr.avr_available()
    if not ok:
        return {"skipped": why}
    elf = avr.BUILD_DIR / "telearm-fw-detach.elf"
    if not elf.is_file() or not avr.HARNESS.is_file():
        avr.build(("build/telearm-fw-detach.elf", "build/telearm-sim"))
    folder.mkdir(parents=True, exist_ok=True)
    cycles_ms = avr.CPU_HZ / 1000
    with StationRig(folder, keys, robot_file) as rig, avr.avr_session(elf) as sim:
        proc, out = rig.start_robot(sim.pty, "--watchdog-ms", str(WATCHDOG_MS))
        rig.wait_robot_ready(out, 60)
        op, _ = rig.start_operator(rig.robot_port, RECORDING)
        wait_until(lambda: len(_frames_used(rig)) > 60, 40)
        kill_cycle = sim.log().last_cycle
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        log = sim.wait_cycle(kill_cycle + int(1500 * cycles_ms), timeout_s=60)
        op.terminate()
        op.wait(timeout=30)
    last_rx = max(e.cycle for e in log.uart if e.direction == "R")
    ends = [e.cycle for e in log.pins if e.level == 0 and e.port in "BD"]
    last_pulse_end = max(ends) if ends else 0
    return {
        "watchdog_ms": WATCHDOG_MS,
        "stop_after_last_byte_ms_simulated": (last_pulse_end - last_rx) / cycles_ms,
    }


def serial_unplug(folder: Path, keys: Path, robot_file: Path, robot: Robot) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    cable = Cable(folder / "ttyUSB-robot", timeout_action="detach")
    first = cable.plug()
    with StationRig(folder, keys, robot_file) as rig:
        try:
            proc, out = rig.start_robot(str(cable.path), "--watchdog-ms", str(WATCHDOG_MS))
            rig.wait_robot_ready(out)
            op, _ = rig.start_operator(rig.robot_port, RECORDING, "--loop", "2")
            wait_until(lambda: len(first.moves) > 8 * 30, 30)
            unplugged = time.monotonic()
            cable.unplug()
            wait_until(lambda: any(e["state"] == "lost" for e in rig.robot_events("link")), 10)
            time.sleep(1.0)
            plugged = time.monotonic()
            second: RecordingController = cable.plug()
            wait_until(lambda: len(second.moves) >= 8 * 10, 20)
            op.wait(timeout=120)
            _stop(proc)
        finally:
            cable.unplug()
        lost = next(e for e in rig.robot_events("link") if e["state"] == "lost")
        back = [e for e in rig.robot_events("link") if e["state"] == "connected" and e["previous"] == "lost"]
    rest = {s.id: s.rest for s in robot.servos}
    return {
        "lost_noticed_after_s": lost["mono"] - unplugged,
        "reconnected_after_replug_s": back[0]["mono"] - plugged if back else float("nan"),
        "rest_first_after_replug": all(m.angle == rest[m.servo_id] for m in second.moves[:8]),
        "outside_limits": len(outside_limits(robot, first.moves + second.moves)),
    }


def security(folder: Path, keys: Path, other_keys: Path, robot_file: Path, robot: Robot) -> dict[str, Any]:
    folder.mkdir(parents=True, exist_ok=True)
    rest = {s.id: s.rest for s in robot.servos}
    with StationRig(folder / "ca", keys, robot_file) as rig, recording_controller() as (port, ctl):
        rig.folder.mkdir(exist_ok=True)
        proc, out = rig.start_robot(port)
        rig.wait_robot_ready(out)
        op, _ = rig.start_operator(rig.robot_port, RECORDING, "--wait-robot", "3", keys=other_keys)
        op.wait(timeout=60)
        _stop(proc)
        wrong_ca_moves = len(ctl.moves)
    with StationRig(folder / "replay", keys, robot_file) as rig, recording_controller() as (port, ctl):
        rig.folder.mkdir(exist_ok=True)
        proc, out = rig.start_robot(port)
        rig.wait_robot_ready(out)
        with FaultProxy(rig.robot_port, record=True) as proxy:
            op, _ = rig.start_operator(proxy.port, RECORDING)
            op.wait(timeout=60)
            wait_until(lambda: (_last(_modes(rig), "resting") or {}).get("mono", 0) > 0, 10)
            before = len(ctl.moves)
            replayed = proxy.replay()
            time.sleep(1.0)
        _stop(proc)
        non_rest = [m for m in ctl.moves[before:] if abs(m.angle - rest[m.servo_id]) > 0.05]
    return {
        "wrong_ca_moves": wrong_ca_moves,
        "replayed_datagrams": replayed,
        "replay_non_rest_moves": len(non_rest),
    }


# -- the table ------------------------------------------------------------------------------------------


def _ms(v: float) -> str:
    return "-" if not np.isfinite(v) else f"{v * 1e3:.0f}"


def table(res: dict[str, Any]) -> str:
    rows = [
        "| scenario | frames sent | lost | one-way p50 / p99 (ms) | hold after last frame (ms) | rest after "
        "last frame (ms) | outside limits |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in res["faults"].items():
        rows.append(
            f"| {name} | {r['sent']} | {r['lost']} ({100 * r['lost'] / max(r['sent'], 1):.1f} %) | "
            f"{r['one_way_ms_p50']:.2f} / {r['one_way_ms_p99']:.2f} | {_ms(r['hold_after_last_frame_s'])} | "
            f"{_ms(r['rest_after_last_frame_s'])} | {r['outside_limits']} |"
        )
    lat = res["latency"]
    p = res["faults"].get("partition 5 s", {})
    rr, crash, fw, unplug, sec = (
        res[k] for k in ("operator_restart", "robot_crash", "firmware", "unplug", "security")
    )
    lines = [
        *rows,
        "",
        "| figure | value |",
        "|---|---|",
        f"| one-way latency operator -> robot, loopback (p50 / p99) | {lat['one_way_ms_p50']:.2f} / "
        f"{lat['one_way_ms_p99']:.2f} ms |",
        f"| skeleton in -> line to the link, one process (p50 / p99) | {lat['local_ms_p50']:.2f} / "
        f"{lat['local_ms_p99']:.2f} ms |",
        f"| the same across the two stations (p50 / p99) | {lat['net_ms_p50']:.2f} / {lat['net_ms_p99']:.2f} ms |",
        f"| added by the network hop (p50 / p99) | {lat['added_ms_p50']:.2f} / {lat['added_ms_p99']:.2f} ms |",
        f"| partition: hold / rest after the cut (rest_after_s = {res['rest_after_s']} s) | "
        f"{_ms(p.get('hold_after_cut_s', float('nan')))} / {_ms(p.get('rest_after_cut_s', float('nan')))} ms, "
        f"frames again {_ms(p.get('resumed_after_partition_end_s', float('nan')))} ms after it ended |",
        f"| operator killed: hold / rest / new one took over | {_ms(rr['hold_after_kill_s'])} / "
        f"{_ms(rr['rest_after_kill_s'])} / {_ms(rr['takeover_after_kill_s'])} ms |",
        f"| robot station SIGKILL, emulated controller (watchdog {WATCHDOG_MS} ms): stop after the kill / after "
        f"its last move | {_ms(crash['stop_after_kill_s'])} / {_ms(crash['stop_after_last_move_s'])} ms, "
        f"detached: {crash['detached']} |",
        "| robot station SIGKILL, firmware in simavr: last pulse after its last byte (simulated) | "
        + (
            f"{fw['stop_after_last_byte_ms_simulated']:.0f} ms |"
            if "skipped" not in fw
            else f"skipped: {fw['skipped']} |"
        ),
        f"| serial unplug: noticed / reconnected after replug | {_ms(unplug['lost_noticed_after_s'])} / "
        f"{_ms(unplug['reconnected_after_replug_s'])} ms, rest pose first: {unplug['rest_first_after_replug']} |",
        f"| certificate from another CA: moves | {sec['wrong_ca_moves']} |",
        f"| {sec['replayed_datagrams']} captured datagrams replayed: moves other than rest | "
        f"{sec['replay_non_rest_moves']} |",
    ]
    return "\n".join(lines)


def write_results(path: Path, text: str, command: str, machine: str) -> None:
    body = f"{BEGIN}\n_Generated by `{command}` on {machine}; do not edit by hand._\n\n{text}\n{END}"
    doc = path.read_text() if path.is_file() else ""
    if BEGIN in doc and END in doc:
        doc = doc[: doc.index(BEGIN)] + body + doc[doc.index(END) + len(END) :]
    else:
        doc = doc.rstrip() + "\n\n## The network stations (bench/net.py)\n\n" + body + "\n"
    path.write_text(doc)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", default=None, help="write every figure as JSON")
    ap.add_argument("--results", default=None, help="rewrite this script's table in this markdown file")
    ap.add_argument("--skip-firmware", action="store_true", help="no simavr scenario")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="telearm-bench-net-"))
    keys, other = tmp / "keys", tmp / "other-keys"
    make_keys(keys)
    make_keys(other)
    robot_file = _narrow_robot(tmp)
    robot = load_robot(robot_file)
    scenarios: dict[str, tuple[Faults | None, float, int]] = {
        "clean loopback": (None, 0.0, 3),
        "10 % loss": (Faults(loss=0.10), 0.0, 1),
        "30 % loss": (Faults(loss=0.30), 0.0, 1),
        "100 ms delay, 40 ms jitter": (Faults(delay_s=0.1, jitter_s=0.04), 0.0, 1),
        "reordering (20 % held 50 ms)": (Faults(reorder=0.2, reorder_s=0.05), 0.0, 1),
        "partition 5 s": (None, 5.0, 2),
    }
    res: dict[str, Any] = {"faults": {}, "rest_after_s": robot.rest_after_s}
    step: Callable[[str], None] = lambda s: print(f"  {s} ...", flush=True)  # noqa: E731
    for i, (name, (faults, cut, loops)) in enumerate(scenarios.items()):
        step(name)
        res["faults"][name] = run_stations(tmp / f"s{i}", keys, robot_file, robot, faults, cut, loops)
    step("one process")
    local = local_pipeline(robot_file, scenarios["clean loopback"][2])
    net = res["faults"]["clean loopback"].pop("e2e_ms")
    for r in res["faults"].values():
        r.pop("e2e_ms", None)
    clean = res["faults"]["clean loopback"]
    res["latency"] = {
        "one_way_ms_p50": clean["one_way_ms_p50"],
        "one_way_ms_p99": clean["one_way_ms_p99"],
        "local_ms_p50": _pct(local, 50),
        "local_ms_p99": _pct(local, 99),
        "net_ms_p50": _pct(net, 50),
        "net_ms_p99": _pct(net, 99),
        "added_ms_p50": _pct(net, 50) - _pct(local, 50),
        "added_ms_p99": _pct(net, 99) - _pct(local, 99),
    }
    step("operator restart")
    res["operator_restart"] = operator_restart(tmp / "restart", keys, robot_file, robot)
    step("robot station SIGKILL")
    res["robot_crash"] = robot_crash(tmp / "crash", keys, robot_file, robot)
    step("robot station SIGKILL, firmware")
    res["firmware"] = (
        {"skipped": "--skip-firmware"}
        if args.skip_firmware
        else robot_crash_firmware(tmp / "fw", keys, robot_file)
    )
    step("serial unplug")
    res["unplug"] = serial_unplug(tmp / "unplug", keys, robot_file, robot)
    step("security")
    res["security"] = security(tmp / "sec", keys, other, robot_file, robot)
    machine = f"{platform.processor() or platform.machine()}, {__import__('os').cpu_count()} CPUs"
    res["machine"] = machine
    text = table(res)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1, default=float))
    if args.results:
        write_results(Path(args.results), text, "python bench/net.py --results docs/results.md", machine)


if __name__ == "__main__":
    main()

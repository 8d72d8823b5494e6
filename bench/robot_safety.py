"""Robot-side safety figures (issue 13): a UDP flood, a hostile clock, link handshakes, a stream faster than
the link into the firmware, and a killed host. Prints a table; ``--json out.json`` writes the numbers,
``--results docs/safety.md`` this script's table there, between its markers.

    .venv/bin/python bench/robot_safety.py                 # everything (needs the firmware in simavr)
    .venv/bin/python bench/robot_safety.py --skip-firmware  # the UDP and handshake rows only

Wall-clock rows are this machine's; the firmware rows count the simulator's CPU cycles (simavr runs slower
than real time, so its wall-clock time says nothing about the firmware).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from telearm.filters import make_filter
from telearm.formats import read_skeletons
from telearm.links.pty_pair import open_pty_pair
from telearm.links.serial_link import SerialLink
from telearm.pipeline import RESTING, TRACKING, Pipeline
from telearm.servo import load_robot
from telearm.skeleton import to_canonical
from telearm.sources.udp import UdpSource, encode_frame
from telearm.vectorize import make_vectorizer

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
ROBOT = load_robot(ROOT / "robots" / "telebot.toml")

_FLOODER = textwrap.dedent(
    """
    import json, socket, sys, time
    from telearm.formats import read_skeletons
    from telearm.skeleton import to_canonical
    from telearm.sources.udp import encode_frame
    port, rate, seconds = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    seq = to_canonical(read_skeletons(sys.argv[4]))
    # the recording's poses, each with its own time: only "t" changes from datagram to datagram
    joints = [json.dumps(json.loads(encode_frame(seq[i]))["joints"], separators=(",", ":")).encode()
              for i in range(len(seq))]
    n = int(rate * seconds)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    start = time.perf_counter()
    for k in range(n):
        data = b'{"v":1,"t":' + repr((k + 1) / rate).encode() + b',"joints":' + joints[k % len(joints)] + b"}"
        s.sendto(data, ("127.0.0.1", port))
        while time.perf_counter() < start + (k + 1) / rate:
            pass
    print(time.monotonic(), n, flush=True)
    """
)


def _pipeline() -> Pipeline:
    return Pipeline(make_vectorizer("paper"), make_filter("telearm"), ROBOT)


def udp_flood(rate: float, seconds: float) -> dict[str, Any]:
    """A sender at ``rate`` frames/s for ``seconds`` into UdpSource -> the pipeline; then silence."""
    pipe = _pipeline()
    src = UdpSource("127.0.0.1", 0)
    last_t = int(rate * seconds) / rate
    flooder = subprocess.Popen(
        [sys.executable, "-c", _FLOODER, str(src.address[1]), str(rate), str(seconds), str(RECORDING)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    processed = 0
    newest_at = rest_at = float("nan")
    stop_at = time.monotonic() + seconds + 30
    for sk in src:
        r = pipe.process(sk)
        now = time.monotonic()
        if sk.tracked:
            processed += 1
            if src.sender_time == last_t and np.isnan(newest_at):
                newest_at = now
        elif not np.isnan(newest_at) and RESTING in r.states:
            rest_at = now
            break
        if now > stop_at:
            break
    assert flooder.stdout is not None
    end_line = flooder.stdout.readline().split()
    flooder.wait(timeout=30)
    src.close()
    flood_end = float(end_line[0])
    sent = int(end_line[1])
    return {
        "rate_fps": rate,
        "seconds": seconds,
        "sent": sent,
        "received": src.received,
        "processed": processed,
        "processed_share": processed / sent,
        "superseded": src.dropped["superseded"],
        "newest_after_end_ms": 1e3 * (newest_at - flood_end),
        "rest_after_end_s": rest_at - flood_end,
        "rest_after_s": ROBOT.rest_after_s,
    }


def hostile_clock() -> dict[str, Any]:
    """Real frames, one t=1e300 datagram, real frames, then silence: accepted, dropped, rest time."""
    seq = to_canonical(read_skeletons(RECORDING))
    pipe = _pipeline()
    src = UdpSource("127.0.0.1", 0)
    result: dict[str, Any] = {}

    def send() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for k in range(60):
                if k == 30:  # on its own, so it is decoded rather than superseded by the next frame
                    s.sendto(b'{"v":1,"t":1e300,"joints":{"Head":[9,9,9]}}', src.address)
                    time.sleep(1 / 60)
                s.sendto(encode_frame(seq[k]), src.address)
                time.sleep(1 / 30)
            result["last_sent"] = time.monotonic()

    th = threading.Thread(target=send)
    th.start()
    tracked = 0
    rest_at = float("nan")
    for sk in src:
        r = pipe.process(sk)
        tracked += int(sk.tracked and any(s == TRACKING for s in r.states))
        if RESTING in r.states:
            rest_at = time.monotonic()
            break
    th.join()
    src.close()
    return {
        "real_frames": 60,
        "accepted": src.accepted,
        "dropped": dict(src.dropped),
        "rest_after_last_s": rest_at - result["last_sent"],
        "rest_after_s": ROBOT.rest_after_s,
    }


def handshakes() -> list[dict[str, Any]]:
    rows = []
    master, slave, path = open_pty_pair()
    for name, port in (("loop:// (echo, no controller)", "loop://"), ("pty, nobody answering", path)):
        t0 = time.monotonic()
        try:
            SerialLink(port).close()
            outcome = "opened"
        except ConnectionError as e:
            outcome = "LinkError: " + str(e).split("; ")[0].removeprefix(f"serial port {port}: ")
        rows.append({"port": name, "seconds": time.monotonic() - t0, "outcome": outcome})
    os.close(master)
    os.close(slave)
    return rows


def _line(k: int) -> bytes:
    from telearm.protocols.telearm_ascii import encode_batch
    from telearm.servo_command import ServoCommand

    return encode_batch([ServoCommand(i, float(k % 180), 0.0, 0) for i in range(1, 9)])


def firmware_stream(fps: float, seconds: float) -> list[dict[str, Any]]:
    """``fps`` frames/s for ``seconds`` into the firmware in simavr: straight pyserial writes (as before)
    against the link."""
    import serial

    from telearm.links import avr
    from telearm.protocols.telearm_ascii import encode_status

    rows = []
    n = int(fps * seconds)
    with avr.avr_session() as session:
        port = serial.Serial(session.pty, 115200, timeout=0.05, write_timeout=1.0)
        t0 = time.monotonic()
        outcome, k = "ok", n
        try:
            for k in range(n):
                port.write(_line(k))
                time.sleep(1 / fps)
        except serial.SerialTimeoutException as e:
            outcome = f"failed: {e}"
        rows.append({"writer": "pyserial write per frame (before)", "offered": k + (outcome == "ok"),
                     "seconds": time.monotonic() - t0, "outcome": outcome,
                     "sent": None, "dropped": None})  # fmt: skip
        port.close()
    with avr.avr_session() as session, SerialLink(session.pty, handshake_s=20) as link:
        t0 = time.monotonic()
        for k in range(n):
            link.write_frame(_line(k))
            time.sleep(1 / fps)
        link.flush(timeout=60)
        pos = link.request(encode_status(), "POS", timeout=30)
        st = link.status()
        ok = all(c.target == float((n - 1) % 180) for c in pos.channels)
        rows.append({"writer": "SerialLink.write_frame (after)", "offered": n, "seconds": time.monotonic() - t0,
                     "outcome": "ok, ends on the newest frame" if ok else "wrong final target",
                     "sent": st.frames_sent, "dropped": st.frames_dropped})  # fmt: skip
    return rows


_STREAMER = textwrap.dedent(
    """
    import sys, time
    from telearm.links.serial_link import SerialLink
    from telearm.protocols.telearm_ascii import encode_batch
    from telearm.servo_command import ServoCommand
    link = SerialLink(sys.argv[1], watchdog_ms=int(sys.argv[2]) or None, handshake_s=20)
    k = 0
    while True:
        link.write_frame(encode_batch([ServoCommand(i, 60.0 + (k % 20), 0.0, 0) for i in range(1, 9)]))
        if k == 30:
            print("streaming", flush=True)
        k += 1
        time.sleep(1 / 30)
    """
)


def killed_host(watchdog_ms: int) -> dict[str, Any]:
    """SIGKILL of a host streaming to the detach build: simulated ms from the last move line to the
    firmware's EVT TIMEOUT and to its last servo pulse."""
    from telearm.links import avr

    elf = avr.BUILD_DIR / "telearm-fw-detach.elf"
    with avr.avr_session(elf) as session:
        host = subprocess.Popen([sys.executable, "-c", _STREAMER, session.pty, str(watchdog_ms)],
                                stdout=subprocess.PIPE, text=True)  # fmt: skip
        assert host.stdout is not None
        host.stdout.readline()
        os.kill(host.pid, signal.SIGKILL)
        host.wait()
        killed_cycle = session.log().last_cycle
        log = session.wait_cycle(killed_cycle + (max(watchdog_ms, 1000) + 500) * 16_000)
    rx_lf = [e.cycle for e in log.uart if e.direction == "R" and e.byte == 0x0A]
    tx = bytes(e.byte for e in log.uart if e.direction == "T")
    tx_cycles = [e.cycle for e in log.uart if e.direction == "T"]
    evt = tx.find(b"EVT TIMEOUT\n")
    last_move = max(rx_lf)
    last_pulse = max((e.cycle for e in log.pins if e.port in "BD" and e.level == 0 and not (e.port == "B"
                      and e.bit == 5)), default=0)  # fmt: skip
    return {
        "watchdog_ms": watchdog_ms,
        "evt_timeout_after_last_move_ms": (tx_cycles[evt + 11] - last_move) / 16_000 if evt >= 0 else None,
        "last_pulse_after_last_move_ms": (last_pulse - last_move) / 16_000,
        "observed_after_last_move_ms": (log.last_cycle - last_move) / 16_000,
    }


def markdown(out: dict[str, Any]) -> str:
    """The docs' table of one run: a row per case, what the robot side did."""
    rows = ["| case | result |", "| --- | --- |"]
    f = out["udp_flood"]
    rows.append(
        f"| UDP flood, {f['rate_fps']:.0f} frames/s for {f['seconds']:.0f} s, into the pipeline | "
        f"{f['received']} of {f['sent']} received, {100 * f['processed_share']:.1f} % processed (the newest each "
        f"time, {f['superseded']} superseded); the newest frame processed {f['newest_after_end_ms']:.1f} ms after "
        f"the flood's last datagram; rest {f['rest_after_end_s']:.3f} s after it (`rest_after_s` "
        f"{f['rest_after_s']}) |"
    )
    h = out["hostile_clock"]
    dropped = ", ".join(f"{k} {v}" for k, v in h["dropped"].items()) or "none"
    rows.append(
        f"| one `t=1e300` datagram among {h['real_frames']} real frames at 30 frames/s | dropped: {dropped}; "
        f"{h['accepted']} frames accepted; rest {h['rest_after_last_s']:.3f} s after the last real one |"
    )
    for r in out["handshake"]:
        rows.append(f"| open {r['port']} | after {r['seconds']:.2f} s: {r['outcome']} |")
    for r in out.get("firmware_stream", []):
        extra = f"; {r['sent']} sent, {r['dropped']} dropped" if r["sent"] is not None else ""
        rows.append(
            f"| {r['offered']} frames offered at {out['stream_fps']:.0f} frames/s into the firmware in simavr, "
            f"{r['writer']} | {r['outcome']} ({r['seconds']:.1f} s){extra} |"
        )
    for r in out.get("killed_host", []):
        evt = r["evt_timeout_after_last_move_ms"]
        watchdog = f"`<W,{r['watchdog_ms']}>`" if r["watchdog_ms"] else "no watchdog"
        last = r["last_pulse_after_last_move_ms"]
        if last >= r["observed_after_last_move_ms"] - 25.0:  # a pulse in the last frame watched: still going
            watched = r["observed_after_last_move_ms"]
            pulses = f"pulses still going {watched:.0f} ms after the last move line (as long as watched)"
        else:
            pulses = f"last pulse {last:.1f} ms after the last move line"
        rows.append(
            f"| SIGKILL of a host streaming to the firmware with {watchdog} (detach build), simulated time | "
            f"`EVT TIMEOUT` {'never' if evt is None else f'{evt:.1f} ms'}; {pulses} |"
        )
    return "\n".join(rows)


def write_results(path: Path, out: dict[str, Any], command: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_sections import this_machine, write_generated

    write_generated(path, "bench/robot_safety.py", command, this_machine(), markdown(out), "## Figures")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--flood-rate", type=float, default=10_000.0)
    p.add_argument("--flood-seconds", type=float, default=5.0)
    p.add_argument("--stream-fps", type=float, default=150.0)
    p.add_argument("--stream-seconds", type=float, default=10.0)
    p.add_argument("--skip-firmware", action="store_true")
    p.add_argument("--json", default=None)
    p.add_argument("--results", default=None, help="rewrite this script's table in this markdown file")
    args = p.parse_args(argv)
    out: dict[str, Any] = {"stream_fps": args.stream_fps}
    f = out["udp_flood"] = udp_flood(args.flood_rate, args.flood_seconds)
    print(f"UDP flood {f['rate_fps']:.0f} frames/s for {f['seconds']:.0f} s -> UdpSource -> pipeline")
    print(f"  sent {f['sent']}, received {f['received']}, processed {f['processed']} "
          f"({100 * f['processed_share']:.1f} %), superseded {f['superseded']}")  # fmt: skip
    print(f"  newest frame processed {f['newest_after_end_ms']:.1f} ms after the flood's last datagram")
    print(f"  rest began {f['rest_after_end_s']:.3f} s after it (rest_after_s = {f['rest_after_s']})")
    h = out["hostile_clock"] = hostile_clock()
    print("UDP t=1e300 datagram among 60 real frames at 30 frames/s")
    print(f"  accepted {h['accepted']}, dropped {h['dropped']}, rest {h['rest_after_last_s']:.3f} s after the "
          f"last real frame (rest_after_s = {h['rest_after_s']})")  # fmt: skip
    out["handshake"] = handshakes()
    print("Handshake at open")
    for r in out["handshake"]:
        print(f"  {r['port']:32s} {r['seconds']:.2f} s  {r['outcome'][:70]}")
    if not args.skip_firmware:
        out["firmware_stream"] = firmware_stream(args.stream_fps, args.stream_seconds)
        print(f"{args.stream_fps:.0f} frames/s for {args.stream_seconds:.0f} s into the firmware in simavr")
        for r in out["firmware_stream"]:
            extra = f", sent {r['sent']}, dropped {r['dropped']}" if r["sent"] is not None else ""
            print(f"  {r['writer']:36s} offered {r['offered']:5d} in {r['seconds']:5.1f} s: {r['outcome']}{extra}")
        out["killed_host"] = [killed_host(ms) for ms in (0, 300)]
        print("SIGKILL of a host streaming to the firmware (detach build), simulated time")
        for r in out["killed_host"]:
            evt = r["evt_timeout_after_last_move_ms"]
            print(f"  watchdog {r['watchdog_ms'] or 'never sent':>10}: EVT TIMEOUT "
                  f"{'never' if evt is None else f'{evt:.1f} ms'}, last pulse "
                  f"{r['last_pulse_after_last_move_ms']:.1f} ms after the last move line")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    if args.results:
        command = "python bench/robot_safety.py " + " ".join(argv if argv is not None else sys.argv[1:])
        write_results(Path(args.results), out, command)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Firmware figures, measured on the real images in simavr, before (the firmware as it was at a git ref,
built here from that ref's firmware/ in a temporary directory) and after (this tree) side by side in one
run: parse+apply cost of one 8-servo batch line, latency from the first byte of a line to the first
pulse with the new width (at 115200 and, for this tree, at 1 Mbaud, also built for digital servos),
whether the main loop keeps up with a continuous stream of lines at 500 kbaud and 1 Mbaud, flash/RAM use,
fuzz executions.

    .venv/bin/python bench/firmware.py [--before REF] [--trials 20] [--fuzz-runs 500000] [--json out.json]
                                       [--results docs/results.md]

``--results`` rewrites the part of that markdown file between this script's markers with the table, and the
same part of firmware/README.md.

Cycle counts come from the busy pin (config.h kBusyPin, high while the main loop parses/applies a
received byte; interrupts that land inside are included) in the simulator's pin-change log. Both images
run in this tree's harness (build/telearm-sim). simavr counts 11 bits a byte (a parity bit it always
adds), so its 1 Mbaud byte takes 11 us where a real one takes 10 us.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import serial

from telearm.links import avr

ROOT = Path(__file__).resolve().parents[1]
VECTORS = json.loads((ROOT / "tests" / "vectors" / "protocol.json").read_text())
FRAME_CYCLES = 320_000  # 20 ms at 16 MHz
CYCLES_PER_US = avr.CPU_HZ // 1_000_000
#: The firmware before issue 14's speed work (the commit branch firmware-speed started from).
DEFAULT_BEFORE = "a55368e"
FAST_ELF = avr.BUILD_DIR / "telearm-fw-1m.elf"
MID_ELF = avr.BUILD_DIR / "telearm-fw-500k.elf"
#: 1 Mbaud with config.h kMinPeriodUs = 5 ms (digital servos): byte to pulse without the analog 15 ms floor.
DIGITAL_ELF = avr.BUILD_DIR / "telearm-fw-1m-digital.elf"


@contextmanager
def before_elf(ref: str) -> Iterator[Path]:
    """The default image of `ref`'s firmware/, built in a temporary directory."""
    with tempfile.TemporaryDirectory(prefix="telearm-fw-before-") as tmp:
        archive: bytes = subprocess.run(
            ["git", "-C", str(ROOT), "archive", "--format=tar", ref, "firmware"],
            capture_output=True, check=True,
        ).stdout
        tar_path = Path(tmp) / "fw.tar"
        tar_path.write_bytes(archive)
        with tarfile.open(tar_path) as tar:
            tar.extractall(tmp, filter="data")
        fw_dir = Path(tmp) / "firmware"
        proc = subprocess.run(
            ["make", "-C", str(fw_dir), "--no-print-directory", "build/telearm-fw.elf"],
            capture_output=True, text=True, check=False,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"building the firmware of {ref} failed:\n{proc.stdout}\n{proc.stderr}")
        yield fw_dir / "build" / "telearm-fw.elf"


def _config_pins() -> tuple[list[tuple[str, int]], tuple[str, int]]:
    text = (avr.FIRMWARE_DIR / "src" / "config.h").read_text()
    table = text[text.index("kChannelTable[kChannels] = {") :]
    table = table[: table.index("};")]
    pins = [(p, int(b)) for _, p, b in re.findall(r"\{\s*(\d+)\s*,\s*'([BCD])'\s*,\s*(\d)\s*,", table)]
    port = re.search(r"kBusyPort\s*=\s*'([BCD])'", text)
    bit = re.search(r"kBusyBit\s*=\s*(\d)", text)
    assert port and bit
    return pins, (port.group(1), int(bit.group(1)))


def sizes(elf: Path) -> dict[str, int]:
    out = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True, text=True, check=True)
    sec = {m.group(1): int(m.group(2)) for m in re.finditer(r"^\.(\w+)\s+(\d+)", out.stdout, re.M)}
    return {
        "flash_bytes": sec.get("text", 0) + sec.get("data", 0),
        "ram_static_bytes": sec.get("data", 0) + sec.get("bss", 0) + sec.get("noinit", 0),
        "flash_total": 32768,
        "ram_total": 2048,
    }


def _readline(port: serial.Serial, timeout_s: float = 10.0) -> str:
    port.timeout = timeout_s
    raw = port.readline()
    if not raw.endswith(b"\n"):
        raise TimeoutError("no reply")
    return raw.decode("ascii").rstrip("\n")


def _received(s: avr.AvrSession, n: int) -> int:
    """Waits until the log shows `n` bytes received (it is flushed once a simulated ms); returns n."""
    deadline = time.monotonic() + 10.0
    while sum(1 for e in s.log().uart if e.direction == "R") < n:
        if time.monotonic() > deadline:
            raise TimeoutError(f"the log never showed {n} received bytes")
        time.sleep(0.005)
    return n


def _eight(angle_offset: float) -> bytes:
    line: str = VECTORS["encode"][-1]["bytes"]  # "eight servos", the host's canonical 8-move line
    assert line.count("<") == 8
    if angle_offset == 0:
        return line.encode("ascii")
    moves = "".join(f"<{i},{30.0 + angle_offset:.1f},0>" for i in range(1, 9))
    return (moves + "\n").encode("ascii")


def measure_sim(elf: Path, baud: int, trials: int) -> dict[str, object]:
    pins, busy = _config_pins()
    parse_total: list[int] = []
    parse_lf: list[int] = []
    e2e_wall_ms: list[float] = []
    e2e_sim_ms: list[float] = []
    line_bytes = len(_eight(0))
    with avr.avr_session(elf, baud=baud) as s:
        port = serial.Serial(s.pty, baud, timeout=10)
        port.write(b"<V>\n")
        assert _readline(port) == "VER telearm-fw 1 8"
        lines_read = 1
        sent = 4
        for k in range(trials):
            # 1. parse + apply cycles of the canonical eight-servo line
            n_r0 = _received(s, sent)
            port.write(_eight(0))
            sent += line_bytes
            assert _readline(port) == "OK 8"
            lines_read += 1
            log = s.wait_cycle(s.log().last_cycle + 2 * 16000)
            rx = [e for e in log.uart if e.direction == "R"][n_r0 : n_r0 + line_bytes]
            assert len(rx) == line_bytes and rx[-1].byte == 0x0A
            # one busy pulse per received byte, then the frame rebuild once no byte is waiting: every busy
            # pulse from the line's first byte to the end of the log is the line's (nothing else is sent)
            widths = [w for _, w in log.pulses(*busy, after_cycle=rx[0].cycle - 1)]
            assert len(widths) >= line_bytes
            total = sum(widths)
            last = sum(widths[line_bytes - 1 :])  # its LF and what follows it
            parse_total.append(total)
            parse_lf.append(last)

            # 2. end to end: all eight to a new angle at speed 0, time to channel 1's first new pulse
            ch_port, ch_bit = pins[0]
            angle = 30.0 + (120.0 if k % 2 == 0 else 60.0)
            want_us = 500.0 + angle * 2000.0 / 180.0
            n_r1 = _received(s, sent)
            sent += len(_eight(angle - 30.0))
            t_write = time.monotonic_ns()
            port.write(_eight(angle - 30.0))
            assert _readline(port) == "OK 8"
            lines_read += 1
            log = s.wait_cycle(s.log().last_cycle + 3 * FRAME_CYCLES)
            first_rx = [e for e in log.uart if e.direction == "R"][n_r1]
            new = [
                e
                for e in log.pins
                if e.port == ch_port and e.bit == ch_bit and e.cycle > first_rx.cycle
            ]
            pulses = log.pulses(ch_port, ch_bit, after_cycle=first_rx.cycle)
            hit = next(r for r, w in pulses if abs(w / CYCLES_PER_US - want_us) <= 1.0)
            rise_ev = next(e for e in new if e.cycle == hit and e.level == 1)
            e2e_wall_ms.append((rise_ev.mono_ns - t_write) / 1e6)
            e2e_sim_ms.append((hit - first_rx.cycle) / (CYCLES_PER_US * 1000.0))
        port.close()

    def summary(v: list[float] | list[int]) -> dict[str, float]:
        return {"min": float(min(v)), "median": float(statistics.median(v)), "max": float(max(v))}

    return {
        "elf": str(elf),
        "baud": baud,
        "trials": trials,
        "line_bytes": line_bytes,
        "parse_apply_cycles": summary(parse_total),
        "parse_apply_share_of_frame": summary([c / FRAME_CYCLES for c in parse_total]),
        "lf_apply_cycles": summary(parse_lf),
        "e2e_wall_ms": summary(e2e_wall_ms),
        "e2e_sim_ms": summary(e2e_sim_ms),
    }


def measure_stream(elf: Path, baud: int, lines: int) -> dict[str, object]:
    """`lines` different 8-servo lines written back to back: how many came back OK (a line the RX ring
    overflowed on comes back ERR SYNTAX), the bytes' rate into the UART, and the
    main loop's busy cycles per byte against the real byte time at `baud` (10 bits)."""
    pins, busy = _config_pins()
    ids = [i for i in range(1, len(pins) + 1)]
    text = [
        "".join(f"<{c},{(k * 7 + j * 13) % 1800 / 10:.1f},{(k + j) % 300}>" for j, c in enumerate(ids)) + "\n"
        for k in range(lines)
    ]
    data = "".join(text).encode("ascii")
    with avr.avr_session(elf, baud=baud) as s:
        port = serial.Serial(s.pty, baud, timeout=10)
        port.write(b"<V>\n")
        assert _readline(port) == "VER telearm-fw 1 8"
        before = s.log().last_cycle
        port.write(data)
        replies: list[str] = []
        port.timeout = 3.0
        while len(replies) < lines:
            raw = port.readline()
            if not raw.endswith(b"\n"):
                break  # lines merged by lost LFs get no reply of their own
            replies.append(raw.decode("ascii").rstrip("\n"))
        log = s.wait_cycle(s.log().last_cycle + FRAME_CYCLES)
        port.close()
    rx = [e.cycle for e in log.uart if e.direction == "R" and e.cycle > before]
    span = rx[-1] - rx[0]
    busy_cycles = sum(w for r, w in log.pulses(*busy, after_cycle=rx[0]) if r <= rx[-1])
    return {
        "baud": baud,
        "lines": lines,
        "bytes": len(data),
        "ok": sum(1 for r in replies if r == "OK 8"),
        "errors": sum(1 for r in replies if r.startswith("ERR")),
        "bytes_per_s_simulated": (len(rx) - 1) / (span / avr.CPU_HZ),
        "busy_cycles_per_byte": busy_cycles / len(rx),
        "real_byte_cycles": avr.CPU_HZ * 10 / baud,
        "busy_share_of_stream": busy_cycles / span,
    }


def fuzz(runs: int) -> dict[str, object]:
    proc = subprocess.run(
        ["make", "-C", str(avr.FIRMWARE_DIR), "--no-print-directory", "fuzz-check", f"FUZZ_RUNS={runs}"],
        capture_output=True,
        text=True,
        check=False,
    )
    m = re.search(r"stat::number_of_executed_units:\s*(\d+)", proc.stdout)
    return {"runs_requested": runs, "executed": int(m.group(1)) if m else 0, "ok": proc.returncode == 0}


def write_results(path: Path, table: str, command: str, machine: str, heading: str) -> None:
    """This script's section of ``path``, between its markers (bench/doc_sections.py); the prose stays."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_sections import write_generated

    write_generated(path, "bench/firmware.py", command, machine, table, heading)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", default=DEFAULT_BEFORE, help="git ref of the firmware to compare with")
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--stream-lines", type=int, default=120)
    ap.add_argument("--fuzz-runs", type=int, default=500_000)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--results", type=Path, help="rewrite this script's table in this markdown file")
    args = ap.parse_args()
    ok, why = avr.avr_available()
    if not ok:
        print(f"skipped: {why}")
        return 0
    avr.build(("build/telearm-fw.elf", f"build/{FAST_ELF.name}", f"build/{MID_ELF.name}",
               f"build/{DIGITAL_ELF.name}", "build/telearm-sim"))
    with before_elf(args.before) as old_elf:
        before = {"ref": args.before, "size": sizes(old_elf), "sim": measure_sim(old_elf, 115200, args.trials),
                  "stream_115200": measure_stream(old_elf, 115200, args.stream_lines)}
    after = {
        "size": sizes(avr.DEFAULT_ELF),
        "sim": measure_sim(avr.DEFAULT_ELF, 115200, args.trials),
        "sim_1m": measure_sim(FAST_ELF, 1_000_000, args.trials),
        "sim_1m_digital": measure_sim(DIGITAL_ELF, 1_000_000, args.trials),
        "stream_115200": measure_stream(avr.DEFAULT_ELF, 115200, args.stream_lines),
        "stream_500k": measure_stream(MID_ELF, 500_000, args.stream_lines),
        "stream_1m": measure_stream(FAST_ELF, 1_000_000, args.stream_lines),
        "fuzz": fuzz(args.fuzz_runs),
    }
    res = {"before": before, "after": after}

    def mmm(d: object, fmt: str, scale: float = 1.0) -> str:
        assert isinstance(d, dict)
        return " / ".join(format(scale * d[k], fmt) for k in ("min", "median", "max"))

    def stream_cell(st: object) -> str:
        assert isinstance(st, dict)
        return (f"{st['ok']}/{st['lines']} OK, busy {st['busy_cycles_per_byte']:.0f} cyc/byte "
                f"(real byte {st['real_byte_cycles']:.0f})")

    b, a, a1, ad = before["sim"], after["sim"], after["sim_1m"], after["sim_1m_digital"]
    assert isinstance(b, dict) and isinstance(a, dict) and isinstance(a1, dict) and isinstance(ad, dict)
    bs, as_ = before["size"], after["size"]
    assert isinstance(bs, dict) and isinstance(as_, dict)
    fz = after["fuzz"]
    assert isinstance(fz, dict)
    def four(key: str, fmt: str, scale: float = 1.0) -> tuple[str, str, str, str]:
        return mmm(b[key], fmt, scale), mmm(a[key], fmt, scale), mmm(a1[key], fmt, scale), mmm(ad[key], fmt, scale)

    rows = [
        ("parse+apply one 8-servo line, cycles (min/median/max)", *four("parse_apply_cycles", ".0f")),
        ("  as share of the 20 ms frame, %", *four("parse_apply_share_of_frame", ".2f", 100)),
        ("  of which the LF and the frame rebuild, cycles", *four("lf_apply_cycles", ".0f")),
        ("first byte in UART -> first new pulse, simulated ms", *four("e2e_sim_ms", ".1f")),
        ("host write -> first new pulse, wall ms", *four("e2e_wall_ms", ".1f")),
        (f"{args.stream_lines} lines back to back", stream_cell(before["stream_115200"]),
         stream_cell(after["stream_115200"]), stream_cell(after["stream_1m"]), "-"),
        ("  ... at 500 kbaud", "-", stream_cell(after["stream_500k"]), "-", "-"),
        ("flash (.text + .data), bytes of 32768", str(bs["flash_bytes"]), str(as_["flash_bytes"]), "same image",
         "-"),
        ("RAM static (.data + .bss), bytes of 2048", str(bs["ram_static_bytes"]), str(as_["ram_static_bytes"]),
         "same image", "-"),
        ("fuzz executions without a crash", "-", f"{fz['executed']}" + ("" if fz["ok"] else " (FAILED)"), "-",
         "-"),
    ]
    head = ("figure", f"before ({args.before}, 115200)", "after (115200)", "after (1 Mbaud build)",
            "after (1 Mbaud, 5 ms min period: digital servos)")
    widths = [max(len(r[i]) for r in [*rows, head]) for i in range(len(head))]
    print(f"telearm-fw before/after ({args.trials} trials, line of {a['line_bytes']} bytes)")
    for r in [head, *rows]:
        print("  " + "  ".join(f"{c:<{w}}" for c, w in zip(r, widths, strict=True)))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    if args.results:
        table = "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] +
                          ["| " + " | ".join(r) + " |" for r in rows])
        shown = args.results.resolve()
        shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else shown  # bench/results.py: absolute
        command = f"python bench/firmware.py --trials {args.trials} --results {shown}"
        machine = f"{platform.machine()}, {os.cpu_count()} CPUs, simavr"
        heading = "## The servo controller firmware (bench/firmware.py)"
        write_results(args.results, table, command, machine, heading)
        # the same table in the firmware's own README, under its "Measured figures"
        write_results(avr.FIRMWARE_DIR / "README.md", table, command, machine, "## Measured figures")
    return 0 if fz["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())

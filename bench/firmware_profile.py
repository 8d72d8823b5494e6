"""Where the firmware's cycles for one 8-servo line go: a simavr profile of the real image (cycles per program
address while the busy pin is high, the window bench/firmware.py measures), summed by function and by stage
of the line's work.

    .venv/bin/python bench/firmware_profile.py [--elf firmware/build/telearm-fw.elf] [--lines 20]
                                               [--json out.json] [--results firmware/README.md]

Each round sends all eight channels to 150 deg at speed 0, then, counted, the shared "eight servos" line
(tests/vectors/protocol.json: eight moves at 90 deg/s), after pauses that walk the line's phase across the
20 ms servo frame. A round whose frame was taken too soon to be rebuilt at the LF (bench/firmware.py's
"min") does not rebuild it inside the window; the table is over the rounds that did, and says how many did.
``--results`` rewrites this script's section of that markdown file.
"""

from __future__ import annotations

import argparse
import bisect
import json
import os
import platform
import statistics
import subprocess
import sys
from collections import Counter
from pathlib import Path

from telearm.links import avr

ROOT = Path(__file__).resolve().parents[1]
VECTORS = json.loads((ROOT / "tests" / "vectors" / "protocol.json").read_text())
PROFILER = avr.BUILD_DIR / "telearm-profile"

#: Stage of a line's work -> substrings of the (demangled) functions that do it, first match wins.
STAGES: list[tuple[str, tuple[str, ...]]] = [
    ("store the bytes (main loop, one store a byte)", ("main",)),
    ("parse the line at its LF", ("Parser::parse", "Parser::end_line", "Parser::too_long", "Parser::id_to")),
    ("apply the moves", ("Controller::apply", "Controller::line_end")),
    ("step the ramps and map the pulses", ("Controller::recompute", "__umulhisi3", "next_pulses")),
    ("build the frame", ("servo::publish(",)),
    ("plan the early start", ("early_ms", "start_early", "retract", "publish_early", "publish_for", "rebuild")),
    ("clock", ("now_ms", "now_ticks")),
    ("reply", ("reply_", "uart::write", "write_reply")),
    ("interrupts landing in the window", ("__vector_",)),
]


def _symbols(elf: Path) -> tuple[list[int], list[tuple[int, int, str]]]:
    out = subprocess.run(["avr-nm", "-C", "-S", str(elf)], capture_output=True, text=True, check=True).stdout
    syms = []
    for line in out.splitlines():
        parts = line.split(None, 3)
        if len(parts) == 4 and parts[2] in "tTwW":
            syms.append((int(parts[0], 16), int(parts[1], 16), parts[3]))
    syms.sort()
    return [s[0] for s in syms], syms


def _stage(name: str) -> str:
    for stage, keys in STAGES:
        if any(k in name for k in keys):
            return stage
    return "other"


def _short(name: str) -> str:
    """`servo::publish` for `telearm::servo::publish(unsigned int const*, ...)`."""
    name = name.replace("(anonymous namespace)::", "").replace("telearm::", "")
    return name.split("(")[0]


def profile(elf: Path, lines: int) -> dict[str, object]:
    line: str = VECTORS["encode"][-1]["bytes"]
    between = "".join(f"<{i},150.0,0>" for i in range(1, 9)) + "\n"
    proc = subprocess.run(
        [str(PROFILER), "--elf", str(elf), "--line", line, "--between", between, "--lines", str(lines)],
        capture_output=True, text=True, check=True,
    )
    rounds: list[int] = []
    per_round: list[Counter[str]] = []
    starts, syms = _symbols(elf)
    for row in proc.stdout.splitlines():
        f = row.split()
        if f[0] == "L":
            rounds.append(int(f[2]))
            per_round.append(Counter())
        elif f[0] == "A":
            a = int(f[2], 16)
            i = bisect.bisect_right(starts, a) - 1
            name = syms[i][2] if i >= 0 and a < syms[i][0] + syms[i][1] else f"0x{a:x}"
            per_round[int(f[1])][name] += int(f[3])
    # the rounds that rebuilt the frame at the LF are the long ones (the others cost about half)
    cut = max(rounds) * 0.75
    rebuilt = [k for k, r in enumerate(rounds) if r >= cut]
    median = statistics.median(rounds[k] for k in rebuilt)
    funcs: Counter[str] = Counter()
    for k in rebuilt:
        funcs.update(per_round[k])
    by_func = {n: c / len(rebuilt) for n, c in funcs.most_common()}
    stages: dict[str, float] = {}
    for name, cyc in by_func.items():
        stages[_stage(name)] = stages.get(_stage(name), 0.0) + cyc
    return {
        "elf": str(elf),
        "line": line,
        "rounds": rounds,
        "rebuilt_rounds": len(rebuilt),
        "median_rebuilt": median,
        "stages": stages,
        "functions": by_func,
    }


def table(res: dict[str, object]) -> str:
    stages = res["stages"]
    funcs = res["functions"]
    rounds = res["rounds"]
    assert isinstance(stages, dict) and isinstance(funcs, dict) and isinstance(rounds, list)
    lines = [
        f"{len(rounds)} rounds, {res['rebuilt_rounds']} of them with the frame rebuilt at the LF: their median "
        f"{res['median_rebuilt']:.0f} cycles (the goal: < 6 400, 2 % of a 20 ms frame); by stage, the mean of "
        "those rounds:",
        "",
        "| stage | cycles | functions (most first) |",
        "|---|---|---|",
    ]
    for stage in [s for s, _ in STAGES] + ["other"]:
        if stage not in stages:
            continue
        names = [n for n in funcs if _stage(n) == stage][:4]
        short = ", ".join(f"`{_short(n)}`" for n in names)
        lines.append(f"| {stage} | {stages[stage]:.0f} | {short} |")
    lines.append(f"| total | {sum(stages.values()):.0f} | |")
    return "\n".join(lines)


def write_results(path: Path, body_table: str, command: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_sections import write_generated

    machine = f"{platform.machine()}, {os.cpu_count()} CPUs, simavr"
    write_generated(path, "bench/firmware_profile.py", command, machine, body_table, "## Where the cycles go")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--elf", type=Path, default=avr.DEFAULT_ELF)
    ap.add_argument("--lines", type=int, default=20)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--results", type=Path, help="rewrite this script's section of this markdown file")
    args = ap.parse_args()
    ok, why = avr.avr_available()
    if not ok:
        print(f"skipped: {why}")
        return 0
    avr.build(("build/telearm-fw.elf", "build/telearm-profile"))
    res = profile(args.elf, args.lines)
    text = table(res)
    print(text)
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")
    if args.results:
        shown = args.results.resolve()
        shown = shown.relative_to(ROOT) if shown.is_relative_to(ROOT) else shown
        command = f"python bench/firmware_profile.py --lines {args.lines} --results {shown}"
        write_results(args.results, text, command)
    return 0


if __name__ == "__main__":
    sys.exit(main())

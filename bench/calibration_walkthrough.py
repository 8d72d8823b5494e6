"""The README's calibration walk-through, typed by a script into the real CLI on a pseudo-terminal, against the
emulated controller: how many steps and keys a new user needs from a fresh robot file to a working one, and
how long the commands themselves take.

The emulated robot is Telebot as built, not as its file says: every horn sits a few degrees off, every joint
has its own mechanical stops, and one servo (6, the left shoulder's horizontal) is mounted the other way
round (arm down at 4.5 degrees instead of about 180, its stops mirrored). The scripted user knows where each
horn and stop is (a person sees them) and jogs there with the fewest keys; they do not notice the reversed
servo while jogging (nothing in the jog shows which way is "right"), so the operator's sign check has to
find it. The operator is streamed over UDP as a live source would be (ten seconds of arms down, T-pose,
arms forward, elbows bent, in real time). The user answers each sign-check question by looking at the
robot: forward kinematics of the robot as built, at the goals the emulated controller received, must point
the named segment the way the question says.

At the end the calibrated file is compared with the robot as built: for joint poses across the range, the
servo degrees it sends must be what the built robot needs (within half a degree: the jog's finest step).

    python bench/calibration_walkthrough.py [--json out.json] [--results docs/results.md]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import select
import shutil
import socket
import subprocess
import sys
import tempfile
import termios
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from telearm.calibration import JOG_SPEED, MARGIN_DEG, STEPS, rest_trim, write_calibrated
from telearm.evaluation.operator import Operator
from telearm.kinematics import load_robot_model
from telearm.links.emulator import EmulatedController, emulated_controller
from telearm.pose.arm_pose import SEGMENTS
from telearm.pose.named_poses import POSES
from telearm.servo import load_robot
from telearm.sign_check import describe, robot_directions
from telearm.skeleton import CANONICAL, SkeletonSequence
from telearm.sources.replay import replay
from telearm.sources.udp import encode_frame

ROOT = Path(__file__).resolve().parents[1]
TELEBOT = ROOT / "robots" / "telebot.toml"


@dataclass(frozen=True)
class BuiltServo:
    """One servo of the robot as built: where its horn puts the zero pose, its two stops, its mounting."""

    zero: float
    stops: tuple[float, float]
    reversed: bool = False


#: Telebot as built (servo id -> horn, stops, mounting), in servo degrees.
BUILT: dict[int, BuiltServo] = {
    1: BuiltServo(94.0, (6.0, 171.5)),
    2: BuiltServo(174.0, (62.0, 179.0)),
    3: BuiltServo(87.5, (4.0, 176.0)),
    4: BuiltServo(96.0, (18.0, 177.0)),
    5: BuiltServo(88.0, (9.0, 174.0)),
    6: BuiltServo(4.5, (0.5, 116.0), reversed=True),  # arm down at 4.5: the mirror of servo 2's 174
    7: BuiltServo(92.0, (3.0, 177.5)),
    8: BuiltServo(85.0, (15.0, 178.0)),
}


def built_robot_file(out: Path) -> Path:
    """The robot as built, as the robot file a perfect calibration would write."""
    robot = load_robot(TELEBOT)
    values: dict[int, dict[str, object]] = {}
    for spec in robot.servos:
        b = BUILT[spec.id]
        invert = spec.invert != b.reversed
        values[spec.id] = {
            "rest": b.zero,
            "trim": rest_trim(spec, b.zero, invert),
            "invert": invert,
            "limits": [b.stops[0] + MARGIN_DEG, b.stops[1] - MARGIN_DEG],
        }
    write_calibrated(TELEBOT, values, out)
    return out


def capture_sequence(fps: float = 30.0) -> SkeletonSequence:
    """Ten seconds of an operator holding the calibration poses (a synthetic person, exact arms)."""
    names = (["arms_down"] * 75 + ["t_pose"] * 75 + ["arms_forward"] * 75 + ["elbows_bent"] * 60
             + ["arms_down"] * 15)  # fmt: skip
    op = Operator(height=1.68)
    dirs = np.array([POSES[n] for n in names], dtype=np.float64)
    rest = op.rest_positions()
    pos = np.repeat(rest[None], len(names), axis=0)
    for k, side in ((0, "Right"), (2, "Left")):
        elbow = rest[CANONICAL.index(f"Shoulder{side}")] + op.upper_arm * dirs[:, k]
        wrist = elbow + op.forearm * dirs[:, k + 1]
        pos[:, CANONICAL.index(f"Elbow{side}")] = elbow
        pos[:, CANONICAL.index(f"Wrist{side}")] = wrist
        pos[:, CANONICAL.index(f"Hand{side}")] = wrist + 0.05 * dirs[:, k + 1]
    t = np.arange(len(names)) / fps
    return SkeletonSequence(t, pos, np.ones(pos.shape[:2]), CANONICAL, source="operator")


@dataclass
class Row:
    """One step of the walk-through: keys typed (jog keys among them), the command's own time, the time the
    robot's moves take at the jog speed, the command's exit status."""

    step: str
    keys: int = 0
    jog_keys: int = 0
    seconds: float = 0.0
    motion_s: float = 0.0
    exit: int = 0
    servos_asked: list[int] = field(default_factory=list)


@dataclass
class Terminal:
    """A command on a pseudo-terminal: what it prints, and the keys typed into it (counted)."""

    cmd: list[str]
    keys: int = 0
    text: str = ""
    started: float = field(default_factory=time.monotonic)

    def __post_init__(self) -> None:
        master, slave = os.openpty()
        self.proc = subprocess.Popen(self.cmd, stdin=slave, stdout=slave, stderr=slave, cwd=ROOT, close_fds=True)
        os.close(slave)
        self.fd = master

    def read_until(self, pattern: str, timeout: float = 120.0) -> re.Match[str]:
        deadline = time.monotonic() + timeout
        rx = re.compile(pattern)
        while True:
            m = rx.search(self.text)
            if m:
                self.text = self.text[m.end() :]
                return m
            left = deadline - time.monotonic()
            if left <= 0 or (self.proc.poll() is not None and not select.select([self.fd], [], [], 0)[0]):
                self.kill()  # never leave the command behind, waiting for keys
                raise RuntimeError(f"{self.cmd[3]}: no {pattern!r} in its output; last: {self.text[-400:]!r}")
            if select.select([self.fd], [], [], min(left, 0.5))[0]:
                with contextlib.suppress(OSError):  # the command ended and closed the terminal
                    self.text += os.read(self.fd, 4096).decode(errors="replace")

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)

    def wait_for_keys(self, timeout: float = 30.0) -> None:
        """Until the command reads single keys (cbreak): typed before, a key would wait for Enter."""
        deadline = time.monotonic() + timeout
        while termios.tcgetattr(self.fd)[3] & termios.ICANON:
            if time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"{self.cmd[3]}: the terminal never left line mode")
            time.sleep(0.01)

    def press(self, keys: str, answer: str = r"\n") -> None:
        """Type each key and wait for the line it answers with (a user reads it before the next key)."""
        self.wait_for_keys()
        for k in keys:
            os.write(self.fd, k.encode())
            self.keys += 1
            self.read_until(answer)

    def finish(self, timeout: float = 60.0) -> tuple[int, float]:
        while self.proc.poll() is None and time.monotonic() - self.started < 600:
            if select.select([self.fd], [], [], 0.2)[0]:
                try:
                    self.text += os.read(self.fd, 4096).decode(errors="replace")
                except OSError:  # the command ended and closed the terminal
                    break
        rc = self.proc.wait(timeout=timeout)
        os.close(self.fd)
        return rc, time.monotonic() - self.started


def jog_keys(at: float, to: float, step: float) -> tuple[str, float]:
    """The fewest keys from ``at`` to ``to`` with the 10 / 2 / 0.5 degree steps, and the step left selected."""
    keys = ""
    d = to - at
    for i in (2, 1, 0):
        size = STEPS[i]
        n = int(abs(d) // size)
        if n:
            if step != size:
                keys += str(i + 1)
                step = size
            keys += ("+" if d > 0 else "-") * n
            d -= np.sign(d) * n * size
    if abs(d) > 1e-9:
        raise ValueError(f"{to} is not on the 0.5 degree grid from {at}")
    return keys, step


def servo_session(robot_file: Path, port: str, out: Path) -> Row:
    """Step 2: ``telearm calibrate`` on every servo: zero, stops; the last one ends with ``q``."""
    term = Terminal([sys.executable, "-m", "telearm.cli", "calibrate", "--robot", str(robot_file), "--port", port,
                     "--out", str(out)])  # fmt: skip
    term.read_until(r"servo 1 \(1/8\)[^\n]*\n")
    robot = load_robot(robot_file)
    step = STEPS[1]
    travel = 0.0
    jogs = 0
    for k, spec in enumerate(robot.servos):
        b = BUILT[spec.id]
        at = spec.rest
        plan = ""
        for target, mark in ((b.zero, "z"), (b.stops[0], "["), (b.stops[1], "]")):
            keys, step = jog_keys(at, target, step)
            jogs += sum(c in "+-" for c in keys)
            plan += keys + mark
            travel += abs(target - at)
            at = target
        term.press(plan)
        term.press("q" if k == len(robot.servos) - 1 else "n", answer=r"saving|\n")
    term.read_until(r"wrote ")
    rc, seconds = term.finish()
    return Row("calibrate the servos", term.keys, jogs, seconds, travel / JOG_SPEED, rc)


def operator_session(robot_file: Path, port: str, ctl: EmulatedController, built: Path, operator_out: Path) -> Row:
    """Step 3: ``telearm calibrate --operator``: ten seconds of poses over UDP, then y / n per servo."""
    motion = _sign_check_motion(robot_file)  # of the file as it is before the check flips a servo in it
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        udp_port = s.getsockname()[1]
    term = Terminal([sys.executable, "-m", "telearm.cli", "calibrate", "--robot", str(robot_file), "--port", port,
                     "--operator", f"udp://127.0.0.1:{udp_port}", "--operator-out",
                     str(operator_out)])  # fmt: skip
    term.read_until(r"capturing")
    seq = capture_sequence()
    sender = threading.Thread(target=_send, args=(seq, ("127.0.0.1", udp_port)), daemon=True)
    sender.start()
    term.read_until(r"sign check:[^\n]*\n")
    asked = []
    model = load_robot_model(built)
    ids = [s.id for s in load_robot(built).servos]
    question = (r"servo (\d+) \([^\n]*moves alone [-\d.]+ -> ([-\d.]+) deg: the robot's (right|left) "
                r"(upper arm|forearm) should swing from pointing [a-z ]+ to pointing ([a-z ]+)\. Did it\? y / n")
    while True:
        m = term.read_until(question + r"|flip invert on servo ([\d, ]+) in [^\n]*\? y / n")
        if m.group(6):
            term.press("y", answer=r"wrote [^\n]*\n")
            break
        sid, goal, arm, part, words = int(m.group(1)), float(m.group(2)), m.group(3), m.group(4), m.group(5)
        asked.append(sid)
        goals = _goals(ctl, ids, sid, goal)
        seg = SEGMENTS.index(f"{arm}.{'upper' if part == 'upper arm' else 'fore'}")
        seen = describe(robot_directions(model, goals)[seg])  # where the built robot's segment now points
        term.wait_for_keys()
        os.write(term.fd, b"y" if seen == words else b"n")
        term.keys += 1
    sender.join()
    rc, seconds = term.finish()
    return Row("calibrate the operator, check the signs", term.keys, 0, seconds, motion, rc, asked)


def _sign_check_motion(robot_file: Path) -> float:
    """Seconds the sign check's moves take at the jog speed (servos move together; each move waits for the
    slowest): the same moves the command sent, rebuilt from the same capture."""
    from telearm.pose.named_poses import capture
    from telearm.protocols import make_protocol
    from telearm.sign_check import SignCheck

    robot = load_robot(robot_file)
    sent: list[np.ndarray] = []
    check = SignCheck(load_robot_model(robot), make_protocol(robot.protocol), lambda _b: None,
                      capture(capture_sequence()).directions)  # fmt: skip
    for st in check.steps:
        sent += [st.before, st.after]
    sent.append(np.array([s.rest for s in robot.servos]))
    start = np.array([s.rest for s in robot.servos])
    return float(sum(np.max(np.abs(b - a)) for a, b in zip([start, *sent[:-1]], sent, strict=True))) / JOG_SPEED


def _goals(ctl: EmulatedController, ids: list[int], sid: int, goal: float) -> np.ndarray:
    """Every servo's goal at the controller once servo ``sid``'s has reached ``goal`` (degrees, the wire's 0.1)."""
    deadline = time.monotonic() + 30.0
    while True:
        snap = ctl.snapshot()
        if abs(snap[sid].target - goal) <= 0.51 or time.monotonic() > deadline:
            return np.array([snap[i].target for i in ids])
        time.sleep(0.01)


def _send(seq: SkeletonSequence, address: tuple[str, int]) -> None:
    """The operator's tracker: every frame as one datagram when its time comes (examples/udp_sender.py)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for frame in replay(seq, 1.0):
            sock.sendto(encode_frame(frame), address)


def run_session(robot_file: Path, operator_file: Path, port: str, recording: Path) -> Row:
    """Step 4: drive the calibrated robot from a recording with the operator file."""
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "telearm.cli", "replay", str(recording), "--robot", str(robot_file), "--operator",
         str(operator_file), "--port", port, "--speed", "0", "--quiet"],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )  # fmt: skip
    return Row("drive the robot from a recording", seconds=time.monotonic() - start, exit=proc.returncode)


def drive_error(calibrated: Path, built: Path) -> float:
    """Largest difference (servo degrees) between what the calibrated file and the built robot need, over joint
    poses across every joint's range."""
    a, b = load_robot_model(calibrated), load_robot_model(built)
    rng = np.random.default_rng(3)
    q = {side: rng.uniform(arm.lower, arm.upper, (500, arm.n_joints)) for side, arm in b.arms.items()}
    return float(np.max(np.abs(a.joints_to_servo(q) - b.joints_to_servo(q))))


def markdown(rows: list[Row], total: Row, err: float) -> str:
    lines = [
        "| step | keys | of them jog keys | command time (s) | robot motion at 30 deg/s (s) | exit |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in [*rows, total]:
        lines.append(f"| {r.step} | {r.keys} | {r.jog_keys} | {r.seconds:.1f} | {r.motion_s:.1f} | {r.exit} |")
    lines.append("")
    lines.append(f"The sign check asked about servos {rows[2].servos_asked}; the calibrated file's drive is "
                 f"{err:.2f} servo degrees from the robot as built, at most, over 500 joint poses.")  # fmt: skip
    return "\n".join(lines)


def write_results(path: Path, table: str) -> None:
    """This script's section of ``path`` (docs/results.md), between its markers; the rest stays."""
    from doc_sections import this_machine, write_generated

    command = "python bench/calibration_walkthrough.py --results docs/results.md"
    heading = "## Calibration walk-through (bench/calibration_walkthrough.py)"
    write_generated(path, "bench/calibration_walkthrough.py", command, this_machine(), table, heading)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--json", default=None, help="also write the table as JSON")
    p.add_argument("--results", default=None, help="rewrite this script's section in this markdown file")
    args = p.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="telearm-walkthrough-"))
    try:
        fresh = work / "mybot.toml"
        shutil.copy(TELEBOT, fresh)  # step 1: a fresh robot file (cp robots/telebot.toml robots/mybot.toml)
        calibrated = work / "mybot.calibrated.toml"
        operator = work / "operator.toml"
        recording = work / "capture.csv"
        from telearm.formats.csv_generic import write_csv

        write_csv(recording, capture_sequence())
        built = built_robot_file(work / "built.toml")
        rows = [Row("copy the robot file")]
        ids = tuple(sorted(BUILT))
        with emulated_controller(ids=ids) as (port, ctl):
            rows.append(servo_session(fresh, port, calibrated))
            rows.append(operator_session(calibrated, port, ctl, built, operator))
            rows.append(run_session(calibrated, operator, port, recording))
        err = drive_error(calibrated, built)
        total = Row(f"total ({len(rows)} steps)", sum(r.keys for r in rows), sum(r.jog_keys for r in rows),
                    sum(r.seconds for r in rows), sum(r.motion_s for r in rows))  # fmt: skip
        table = markdown(rows, total, err)
        print(table)
        if args.results:
            write_results(Path(args.results), table)
        if args.json:
            doc = {"rows": [asdict(r) for r in rows], "total": asdict(total), "drive_error_deg": err}
            Path(args.json).write_text(json.dumps(doc, indent=2))
        return 0 if all(r.exit == 0 for r in rows) and err <= 0.5 else 1
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())

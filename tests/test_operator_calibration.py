"""Operator calibration: named poses found in recorded motion, an operator file that seeds the tracking gate,
and the servos' signs checked on the emulated controller by forward kinematics of what it was sent."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from telearm.calibration import rest_trim, write_calibrated
from telearm.cli.options import PipelineSpec, build_pipeline
from telearm.errors import ParameterError
from telearm.evaluation.operator import Operator
from telearm.formats.csv_generic import write_csv
from telearm.kinematics import RobotModel, load_robot_model
from telearm.links.emulator import EmulatedController, emulated_controller
from telearm.links.open import open_link
from telearm.operator_file import OperatorFileError, load_operator, write_operator
from telearm.pose.arm_pose import SEGMENTS
from telearm.pose.gate import TrackingGate
from telearm.pose.named_poses import POSES, CaptureError, capture, find_holds, held_lengths
from telearm.protocols import make_protocol
from telearm.servo import load_robot
from telearm.sign_check import SignCheck, describe, robot_directions
from telearm.skeleton import CANONICAL, SkeletonSequence
from telearm.sources import load_recording
from telearm.vectorize.kinematic import KinematicRetargeter

ROOT = Path(__file__).resolve().parents[1]
TELEBOT = ROOT / "robots" / "telebot.toml"
FPS = 30.0


def posed(names: list[str], op: Operator | None = None, jitter: float = 0.0) -> SkeletonSequence:
    """A synthetic operator holding the named poses, one frame per name (30 frames/s)."""
    op = op or Operator()
    rng = np.random.default_rng(7)
    dirs = np.array([POSES[n] for n in names], dtype=np.float64)
    if jitter:
        dirs = dirs + rng.normal(0.0, jitter, dirs.shape)
        dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    rest = op.rest_positions()
    pos = np.repeat(rest[None], len(names), axis=0)
    for k, side in ((0, "Right"), (2, "Left")):
        elbow = rest[CANONICAL.index(f"Shoulder{side}")] + op.upper_arm * dirs[:, k]
        wrist = elbow + op.forearm * dirs[:, k + 1]
        for joint, p in (("Elbow", elbow), ("Wrist", wrist), ("Hand", wrist + 0.05 * dirs[:, k + 1]),
                         ("HandTip", wrist + 0.1 * dirs[:, k + 1]), ("Thumb", wrist + 0.05 * dirs[:, k + 1])):
            pos[:, CANONICAL.index(f"{joint}{side}")] = p  # fmt: skip
    t = np.arange(len(names)) / FPS
    return SkeletonSequence(t, pos, np.ones(pos.shape[:2]), CANONICAL, source="synthetic capture")


#: Ten seconds: arms down, T-pose, arms forward, elbows bent, with the moves between them.
TEN_SECONDS = (["arms_down"] * 75 + ["t_pose"] * 75 + ["arms_forward"] * 75 + ["elbows_bent"] * 60
               + ["arms_down"] * 15)  # fmt: skip


# -- the capture ------------------------------------------------------------------------------------------------


def test_the_poses_and_the_operators_arms_are_found_in_any_order() -> None:
    op = Operator(height=1.62)
    names = ["arms_forward"] * 40 + ["t_pose"] * 50 + ["arms_down"] * 60  # another order than the prompts'
    cap = capture(posed(names, op, jitter=0.05))
    assert set(cap.holds) == {"arms_down", "t_pose", "arms_forward"}
    assert cap.holds["t_pose"].start == 40 and cap.holds["t_pose"].stop == 90
    width = 0.259 * op.height
    assert cap.lengths == pytest.approx((op.upper_arm, op.forearm, op.upper_arm, op.forearm, width), rel=1e-9)
    assert cap.directions["t_pose"][0] == pytest.approx([1.0, 0.0, 0.0], abs=0.05)  # the right arm, out right


def test_a_capture_without_a_pose_says_which_is_missing() -> None:
    with pytest.raises(CaptureError, match=r"synthetic capture: no arms straight forward held.*T-pose"):
        capture(posed(["arms_down"] * 30 + ["t_pose"] * 30))
    with pytest.raises(CaptureError, match="no T-pose"):
        capture(posed(["arms_down"] * 30 + ["t_pose"] * 5 + ["arms_forward"] * 30))  # 5 frames: not a hold


def test_real_kinect_arms_down_and_t_pose_measure_what_the_gate_learns(shared_data: Path) -> None:
    """MSRC-12 "lift outstretched arms" (a real Kinect v1): the subject stands with the arms down, then lifts
    them through a T-pose (for about 0.3 s). What the holds measure is what the gate learns from the whole take."""
    for name in ("P1_1_1_p06.csv", "P1_1_1_p19.csv"):
        seq = load_recording(shared_data / "kinect_v1" / "msrc12" / name)
        holds = find_holds(seq, min_hold_s=0.25)
        assert {"arms_down", "t_pose"} <= set(holds), name
        assert holds["arms_down"].t1 < holds["t_pose"].t0  # the arms come up after standing
        gate = TrackingGate()
        gate.run(seq)
        ratio = np.array(held_lengths(seq, holds)) / np.array(gate.reference)
        assert np.all((ratio > 0.8) & (ratio < 1.25)), (name, ratio)
        with pytest.raises(CaptureError, match="no arms straight forward"):
            capture(seq, min_hold_s=0.25)  # the take has no arms-forward pose


# -- the operator file and the gate ------------------------------------------------------------------------------


def test_the_operator_file_round_trips_and_refuses_what_a_hand_could_get_wrong(tmp_path: Path) -> None:
    path = tmp_path / "op.toml"
    assert write_operator(path, (0.3, 0.25, 0.31, 0.26, 0.4)) == (0.3, 0.25, 0.31, 0.26, 0.4)
    assert load_operator(path) == (0.3, 0.25, 0.31, 0.26, 0.4)
    good = path.read_text()
    cases = {
        "right_forarm": r"unknown key 'right_forarm' \(did you mean 'right_forearm'\?\)",
        "= true": r"'left_forearm' must be a number of metres, got True",
        "= 2.5": r"'left_forearm' 2.5 m is not a human's",
        "missing": r"'left_forearm' is missing",
        "[operator": r"not valid TOML",
    }
    for case, message in cases.items():
        text = {
            "right_forarm": good + "right_forarm = 0.2\n",
            "= true": good.replace("left_forearm = 0.26", "left_forearm = true"),
            "= 2.5": good.replace("left_forearm = 0.26", "left_forearm = 2.5"),
            "missing": good.replace("left_forearm = 0.26", ""),
            "[operator": good.replace("[operator]", "[operator"),
        }[case]
        path.write_text(text)
        with pytest.raises(OperatorFileError, match=rf"{path}: .*{message}"):
            load_operator(path)
    with pytest.raises(OperatorFileError, match="not a human's"):
        write_operator(tmp_path / "bad.toml", (0.3, 0.25, 0.31, 3.0, 0.4))
    assert not (tmp_path / "bad.toml").exists() and not (tmp_path / "bad.toml.tmp").exists()


def test_a_seeded_gate_judges_the_first_frames_a_learning_gate_takes_on_trust(shared_data: Path) -> None:
    """Real Kinect frames; the first tracked frames get a wrist pushed out along the forearm (1.6 x its
    length): a gate learning from scratch has no reference yet and passes it, a seeded one rejects it."""
    seq = load_recording(shared_data / "kinect_v1" / "msrc12" / "P1_1_1_p06.csv")
    first = int(np.flatnonzero(seq.confidence[:, seq.joint_set.index("WristRight")] > 0)[0])
    holds = find_holds(seq, min_hold_s=0.25)
    lengths = held_lengths(seq, holds)
    pos = seq.positions.copy()
    w, e = seq.joint_set.index("WristRight"), seq.joint_set.index("ElbowRight")
    bad = first + 3
    pos[bad, w] = pos[bad, e] + 1.6 * (pos[bad, w] - pos[bad, e])
    broken = SkeletonSequence(seq.timestamps, pos, seq.confidence, seq.joint_set, seq.source)
    learning, seeded = TrackingGate(), TrackingGate(seed=lengths)
    assert learning.run(broken)[0].confidence[bad, w] > 0
    assert seeded.run(broken)[0].confidence[bad, w] == 0.0
    assert seeded.reference[:4] != list(lengths[:4])  # still refined from the frames it accepts
    seeded.reset()
    assert seeded.reference == list(lengths)  # every reset starts from the calibration again


def test_operator_seeds_the_pipelines_gate(tmp_path: Path) -> None:
    path = tmp_path / "op.toml"
    write_operator(path, (0.3, 0.25, 0.31, 0.26, 0.4))
    pipe = build_pipeline(PipelineSpec(robot=str(TELEBOT), operator=str(path)))
    assert isinstance(pipe.vectorizer, KinematicRetargeter)
    assert pipe.vectorizer.gate.reference == [0.3, 0.25, 0.31, 0.26, 0.4]
    with pytest.raises(ParameterError, match="--retarget paper has none"):
        build_pipeline(PipelineSpec(robot=str(TELEBOT), retarget="paper", operator=str(path)))
    with pytest.raises(OperatorFileError, match="no such operator file"):
        build_pipeline(PipelineSpec(robot=str(TELEBOT), operator=str(tmp_path / "none.toml")))


# -- the sign check on the emulated controller --------------------------------------------------------------------


def _reversed_servo_2(tmp_path: Path) -> Path:
    """Telebot as built with servo 2 mounted the other way round: its truth, as a robot file."""
    spec = load_robot(TELEBOT).servos[1]
    return_path = tmp_path / "truth.toml"
    write_calibrated(TELEBOT, {2: {"invert": True, "trim": rest_trim(spec, spec.rest, True)}}, return_path)
    return return_path


def _targets(ctl: EmulatedController, ids: list[int], want: np.ndarray) -> np.ndarray:
    """The controller's goals once it has the commands that ask for ``want`` (tenths: the wire's)."""
    deadline = time.monotonic() + 10.0
    while True:
        snap = ctl.snapshot()
        got = np.array([snap[i].target for i in ids])
        if np.allclose(got, want, atol=0.05) or time.monotonic() > deadline:
            return got
        time.sleep(0.01)


def _observer(truth: RobotModel, before: np.ndarray, after: np.ndarray, predicted: np.ndarray) -> str:
    """A person watching the robot: did the segments move the way the prompt said (``predicted``)?"""
    moved = robot_directions(truth, after) - robot_directions(truth, before)
    ok = np.isfinite(moved).all(axis=-1) & np.isfinite(predicted).all(axis=-1)
    return "y" if float(np.sum(moved[ok] * predicted[ok])) > 0 else "n"


def test_the_sign_check_finds_the_servo_mounted_the_other_way(tmp_path: Path) -> None:
    model = load_robot_model(TELEBOT)
    truth = load_robot_model(_reversed_servo_2(tmp_path))
    cap = capture(posed(TEN_SECONDS))
    robot = load_robot(TELEBOT)
    protocol = make_protocol(robot.protocol)
    ids = [s.id for s in robot.servos]
    with emulated_controller() as (port, ctl), open_link(port, 115200, protocol, tuple(ids)) as link:
        check = SignCheck(model, protocol, link.write, cap.directions)
        assert len(check.steps) == 8 and not check.unchecked  # every servo of Telebot is asked about once
        while not check.done:
            step = check.steps[check.index]
            got = _targets(ctl, ids, step.after)  # what the controller was really sent
            predicted = robot_directions(model, step.after) - robot_directions(model, step.before)
            check.key(_observer(truth, step.before, got, predicted))
        rest = _targets(ctl, ids, np.array([s.rest for s in robot.servos]))
    assert check.wrong == [2]
    assert rest == pytest.approx([s.rest for s in robot.servos])  # it ends in the rest pose
    assert "turned the wrong way: servo 2" in check.summary()
    fixed = write_calibrated(TELEBOT, check.values(), tmp_path / "fixed.toml")
    assert fixed.servos[1] == load_robot(tmp_path / "truth.toml").servos[1]
    # Once flipped, the T-pose's commands put the real (reversed) servo where the operator's arm is.
    again = SignCheck(load_robot_model(fixed), protocol, [].append, cap.directions)
    for step in again.steps:
        predicted = robot_directions(again.model, step.after) - robot_directions(again.model, step.before)
        assert _observer(truth, step.before, step.after, predicted) == "y", step.servo_id


def test_a_pose_the_robot_cannot_reach_is_reported_with_its_clamped_servo(tmp_path: Path) -> None:
    narrow = tmp_path / "narrow.toml"
    write_calibrated(TELEBOT, {2: {"limits": [120.0, 180.0]}}, narrow)  # servo 2 cannot lift the arm out
    check = SignCheck(load_robot_model(narrow), make_protocol("telearm-ascii"), [].append,
                      capture(posed(TEN_SECONDS)).directions)  # fmt: skip
    problems = [p for f in check.follows for p in f.problems()]
    assert problems and "T-pose" in problems[0] and "right.upper" in problems[0] and "servos [2]" in problems[0]


def test_the_command_calibrates_an_operator_from_a_recording(tmp_path: Path) -> None:
    """``telearm calibrate --operator`` as a user runs it: a recording, piped answers, a real pty."""
    rec = tmp_path / "capture.csv"
    write_csv(rec, posed(TEN_SECONDS))
    robot = tmp_path / "telebot.calibrated.toml"
    robot.write_text(TELEBOT.read_text())
    op = tmp_path / "me.toml"
    answers = "n" + " y" * 7 + " y"  # servo 2 (asked first: T-pose) turned the wrong way; then: flip it? y
    with emulated_controller() as (port, _ctl):
        proc = subprocess.run(
            [sys.executable, "-m", "telearm.cli", "calibrate", "--robot", str(robot), "--port", port,
             "--operator", str(rec), "--operator-out", str(op)],
            input=answers, capture_output=True, text=True, timeout=120, cwd=ROOT,
        )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "poses held: arms down 0.0-2.5 s" in proc.stdout
    assert load_operator(op) == pytest.approx((0.3255, 0.2555, 0.3255, 0.2555, 0.4533), abs=1e-4)
    assert f"wrote {robot}: invert flipped on servo 2" in proc.stdout
    assert load_robot(robot).servos[1].invert is True  # the calibrated copy itself, checked as it loads
    assert "# The paper's robot" in robot.read_text()


def test_a_reversed_servo_calibrated_on_its_mirrored_side_is_found_by_trying_it_the_other_way(
    tmp_path: Path,
) -> None:
    """Servo 6 mounted reversed: its zero and stops were jogged to where they really are (arm down at 4.5,
    stops 0.5 and 116), but ``invert`` was not set. The file's sign cannot lift the left arm at all, so no pose
    moves servo 6; the T-pose's forward kinematics names it, and moving it the other way settles it."""
    spec = load_robot(TELEBOT).servos[5]
    as_jogged = {6: {"rest": 4.5, "trim": rest_trim(spec, 4.5, False), "limits": [2.5, 114.0]}}
    jogged = write_calibrated(TELEBOT, as_jogged, tmp_path / "jogged.toml")
    as_built = {6: {"rest": 4.5, "trim": rest_trim(spec, 4.5, True), "limits": [2.5, 114.0], "invert": True}}
    truth = load_robot_model(write_calibrated(TELEBOT, as_built, tmp_path / "built.toml"))
    model = load_robot_model(jogged)
    sent: list[bytes] = []
    check = SignCheck(model, make_protocol("telearm-ascii"), sent.append, capture(posed(TEN_SECONDS)).directions)
    t_pose = check.follows[0]
    assert t_pose.flips == (6,) and "it would with servo 6 turning the other way" in t_pose.problems()[0]
    (step,) = [s for s in check.steps if s.servo_id == 6]
    assert step.flipped and "trying it the other way round" in step.question()
    assert model.robot is not None and jogged.servos[5].limits[0] <= step.after[5] <= jogged.servos[5].limits[1]
    while not check.done:
        s = check.steps[check.index]
        # The person looks: does the named segment now point the way the question says?
        seen = describe(robot_directions(truth, s.after)[SEGMENTS.index(s.segment)])
        check.key("y" if seen == s.to_words else "n")
    assert check.wrong == [6]
    fixed = write_calibrated(tmp_path / "jogged.toml", check.values(), tmp_path / "jogged.toml")
    assert truth.robot is not None and fixed.servos[5] == truth.robot.servos[5]


def test_poppy_is_checked_over_its_emulated_dynamixel_bus(tmp_path: Path) -> None:
    """Poppy Humanoid (URDF arms, Dynamixel servos): without --port the check runs on an emulated Dynamixel
    bus that checks every packet; the arm rotations are the servos these poses cannot check, and it says so."""
    pytest.importorskip("urchin", reason="Poppy's arms come from its URDF: the urdf extra")
    pytest.importorskip("dynamixel_sdk", reason="Poppy's servos: the dynamixel extra")
    rec = tmp_path / "capture.csv"
    write_csv(rec, posed(TEN_SECONDS))
    poppy = ROOT / "robots" / "poppy_humanoid" / "poppy.toml"
    proc = subprocess.run(
        [sys.executable, "-m", "telearm.cli", "calibrate", "--robot", str(poppy), "--operator", str(rec),
         "--operator-out", str(tmp_path / "me.toml")],
        input="y" * 6, capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "emulated Dynamixel bus" in proc.stdout
    assert "every servo checked turned the right way (6 checked)" in proc.stdout
    assert "not checked (no captured pose moves them): servo 53, 43" in proc.stdout

"""The kinematic retargeter's rules stated one by one: counters, the held forearm, the direction filter, the
continuity rule, ``compute`` on stacks of frames, and a robot whose arms differ."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pose"))
from pose_skeletons import person

from telearm.filters import make_filter
from telearm.filters.base import Filter
from telearm.kinematics import Continuity, RobotModel, load_robot_model
from telearm.kinematics.arm_section import parse_arm
from telearm.kinematics.ik import solve_floats
from telearm.pose.body_frame import FRAME_JOINTS
from telearm.pose.gate import TrackingGate
from telearm.skeleton import CANONICAL, SkeletonSequence
from telearm.vectorize.kinematic import KinematicRetargeter, continuous_filter_params

ROOT = Path(__file__).resolve().parents[2]
TELEBOT = ROOT / "robots" / "telebot.toml"
MODEL = load_robot_model(TELEBOT)
ARM_JOINTS = ("ShoulderRight", "ElbowRight", "WristRight", "HandRight", "ShoulderLeft", "ElbowLeft", "WristLeft",
              "HandLeft")  # fmt: skip
#: right upper, right fore, left upper, left fore: reachable for Telebot, the elbows bent
BENT = ((0.3, -1, -0.4), (0.2, -0.2, -1), (-0.5, -1, 0.2), (-0.9, -0.4, -0.4))
OUT_OF_REACH = {"fore_r": (0, 1, -0.1)}  # the right forearm folded back up along the upper arm


def _u(v) -> tuple[float, float, float]:
    a = np.asarray(v, float)
    a = a / np.linalg.norm(a)
    return (float(a[0]), float(a[1]), float(a[2]))


def _seq(frames: list[tuple[np.ndarray, np.ndarray]], dt: float = 1 / 30) -> SkeletonSequence:
    pos = np.stack([p for p, _ in frames])
    conf = np.stack([c for _, c in frames])
    return SkeletonSequence(np.arange(len(frames)) * dt, pos, conf, CANONICAL)


def _part(seq: SkeletonSequence, a: int, b: int | None = None) -> SkeletonSequence:
    return SkeletonSequence(seq.timestamps[a:b], seq.positions[a:b], seq.confidence[a:b], seq.joint_set)


def _without(conf: np.ndarray, *joints: str) -> np.ndarray:
    c = conf.copy()
    for j in joints:
        c[CANONICAL.index(j)] = 0.0
    return c


def _right(va: KinematicRetargeter) -> list[int]:
    return [i for i, c in enumerate(va.channels) if c.startswith("right.")]


# -- construction ----------------------------------------------------------------------------------------


def test_filter_params_fill_in_only_what_is_not_given() -> None:
    assert continuous_filter_params("telearm", {}) == {"fold_angles": False}
    assert continuous_filter_params("telearm", {"fold_angles": True, "q": 2.0}) == {"fold_angles": True, "q": 2.0}
    assert continuous_filter_params("one-euro", {"min_cutoff": 2.0}) == {"min_cutoff": 2.0}
    assert continuous_filter_params("one-euro", {}) == {}


def test_a_robot_without_arms_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"robot armless has no arm chains"):
        KinematicRetargeter(RobotModel("armless", {}))


def test_the_model_and_gate_given_are_the_ones_used() -> None:
    gate = TrackingGate(max_speed=(0.1, 0.1, 0.1), slack=0.0)
    va = KinematicRetargeter(MODEL, gate=gate)
    assert va.model is MODEL and va.gate is gate
    pos, conf = person()
    va.step(0.0, pos, conf, CANONICAL)
    moved, _ = person(fore_r=(0, 0, -1))  # the wrist moves 35 cm in a frame: faster than this gate allows
    va.step(1 / 30, moved, conf, CANONICAL)
    assert gate.counters.rejected >= 1 and va.events()["rejected"] == gate.last_rejected >= 1


def test_inputs_are_the_joints_it_reads_and_no_others() -> None:
    va = KinematicRetargeter(MODEL)
    assert len(set(va.inputs)) == len(va.inputs)
    assert set(va.inputs) == set(FRAME_JOINTS) | set(ARM_JOINTS)
    pos, conf = person(*BENT)
    ref = KinematicRetargeter(MODEL).step(math.nan, pos, conf, CANONICAL)
    other = pos.copy()
    for k, name in enumerate(CANONICAL.names):
        if name not in va.inputs:
            other[k] += [0.3, -0.2, 0.5]
    got = va.step(math.nan, other, conf, CANONICAL)
    np.testing.assert_array_equal(got[0], ref[0])
    np.testing.assert_array_equal(got[1], ref[1])


def test_a_fresh_retargeter_reports_no_events_and_empty_per_frame_counts() -> None:
    va = KinematicRetargeter(MODEL)
    assert va.events() == {"rejected": 0, "unreachable": 0}
    assert va.counters.solved == {"right": 0, "left": 0} and va.counters.unreachable == {"right": 0, "left": 0}
    per = va.events_per_frame()
    assert set(per) == {"rejected", "unreachable", "unreachable.right", "unreachable.left"}
    for v in per.values():
        assert v.shape == (0,) and v.dtype.kind == "i"


# -- counters -----------------------------------------------------------------------------------------------


def test_counters_count_frames_solved_and_out_of_reach_per_arm() -> None:
    good = person(*BENT)
    far = person(**OUT_OF_REACH)
    untracked_right = (good[0], _without(good[1], "ShoulderRight", "ElbowRight", "WristRight", "HandRight"))
    frames = [good, far, far, untracked_right, good, far]
    va = KinematicRetargeter(MODEL, use_gate=False)
    for i, (p, c) in enumerate(frames):
        va.step(i / 30, p, c, CANONICAL)
    assert va.counters.solved == {"right": 5, "left": 6}
    assert va.counters.unreachable == {"right": 3, "left": 0}
    assert va.events()["unreachable"] == 1  # the last frame's


def test_per_frame_out_of_reach_of_a_sequence_by_arm() -> None:
    good, far = person(*BENT), person(**OUT_OF_REACH)
    va = KinematicRetargeter(MODEL, use_gate=False)
    va.sequence(_seq([good, far, good, far, far]))
    per = va.events_per_frame()
    assert per["unreachable.right"].tolist() == [0, 1, 0, 1, 1]
    assert per["unreachable.left"].tolist() == [0] * 5
    assert per["unreachable"].tolist() == [0, 1, 0, 1, 1]
    assert per["rejected"].tolist() == [0] * 5 and per["rejected"].dtype.kind == "i"
    assert per["unreachable"].dtype.kind == "i"


def test_without_the_gate_a_sequence_uses_the_confidences_as_given() -> None:
    good = person(*BENT)
    no_wrist = (good[0], _without(good[1], "WristRight"))
    va = KinematicRetargeter(MODEL, use_gate=False)
    out = va.sequence(_seq([good, no_wrist, good]))
    elbow = va.channels.index("right.elbow")
    assert out.confidence[:, elbow].tolist() == [1.0, 0.0, 1.0]
    assert np.isnan(out.values[1, elbow]) and np.isfinite(out.values[[0, 2], elbow]).all()


def test_an_untracked_right_arm_leaves_the_left_arm_tracked() -> None:
    pos, conf = person(*BENT)
    conf = _without(conf, "ElbowRight")  # no right upper arm (nor forearm)
    va = KinematicRetargeter(MODEL, use_gate=False)
    values, c = va.step(0.0, pos, conf, CANONICAL)
    right = _right(va)
    left = [i for i in range(len(va.channels)) if i not in right]
    assert (c[right] == 0).all() and np.isnan(values[right]).all()
    assert (c[left] == 1).all() and np.isfinite(values[left]).all()
    assert va.counters.solved == {"right": 0, "left": 1}


# -- the forearm ----------------------------------------------------------------------------------------------


def _solve_deg(chain, up, fore, prev) -> list[float]:
    q, _, _ = solve_floats(chain.solver, _u(up), _u(fore), prev, need_error=False)
    return [math.degrees(v) for v in q]


def test_an_unconfident_forearm_is_the_last_confident_one() -> None:
    """While only the forearm is missing, the upper arm's joints are solved with the last confident forearm
    (a finite but unconfident forearm direction is not used)."""
    chain = MODEL.arms["right"]
    n_up = chain.n_upper
    fore0, up1, fore1 = (0.2, -0.2, -1), (0.3, -1, 0.2), (1, -0.2, 0)
    va = KinematicRetargeter(MODEL, use_gate=False)
    p0, c0 = person(upper_r=(0.3, -1, -0.4), fore_r=fore0)
    v0, _ = va.step(0.0, p0, c0, CANONICAL)
    p1, c1 = person(upper_r=up1, fore_r=fore1)
    v1, conf1 = va.step(1 / 30, p1, _without(c1, "WristRight"), CANONICAL)
    q0 = [math.radians(v) for v in v0[:4]]
    expected = _solve_deg(chain, up1, fore0, q0)
    np.testing.assert_allclose(v1[:n_up], expected[:n_up], atol=1e-9)
    assert (conf1[:n_up] == 1).all() and (conf1[n_up:4] == 0).all() and np.isnan(v1[n_up:4]).all()


def test_a_forearm_never_seen_is_taken_along_the_upper_arm() -> None:
    chain = MODEL.arms["right"]
    up = (0.3, -1, -0.4)
    p, c = person(upper_r=up, fore_r=(1, -0.2, 0))
    va = KinematicRetargeter(MODEL, use_gate=False)
    values, _ = va.step(0.0, p, _without(c, "WristRight"), CANONICAL)
    expected = _solve_deg(chain, up, up, chain.zero.tolist())
    np.testing.assert_allclose(values[: chain.n_upper], expected[: chain.n_upper], atol=1e-9)


# -- the direction filter -------------------------------------------------------------------------------------


def _sweep(n: int = 30) -> SkeletonSequence:
    frames = []
    for k, a in enumerate(np.linspace(-1.0, 1.0, n)):
        fore = (np.sin(max(a, 0.0)), -np.cos(a), -np.sin(max(-a, 0.0)))
        frames.append(person(upper_r=(0.2 * a, -1, -0.3), fore_r=fore, fore_l=(-0.3, -0.5, -1 + 0.02 * k)))
    return _seq(frames)


def test_a_passthrough_direction_filter_changes_nothing() -> None:
    """Renormalising unit directions is the identity: ``none`` as direction filter gives the unfiltered angles."""
    seq = _sweep()
    plain = KinematicRetargeter(MODEL).sequence(seq)
    va = KinematicRetargeter(MODEL, direction_filter=make_filter("none"))
    np.testing.assert_allclose(va.sequence(seq).values, plain.values, atol=1e-9)
    va.reset()
    stream = np.array([va.frame(s).values for s in seq])
    np.testing.assert_allclose(stream, plain.values, atol=1e-9)


class _Scale(Filter):
    """Scales the 12 components by per-component factors: directions of any length, the same way each frame."""

    name = "scale"

    def __init__(self, factors: list[float]) -> None:
        self.factors = np.array(factors)

    def reset(self) -> None:
        pass

    def step(self, t: float, values, confidence):
        return np.asarray(values, dtype=np.float64) * self.factors


def test_the_filtered_directions_are_renormalised_per_segment() -> None:
    """Each segment's three components are scaled by its own factor: the unit directions, so the angles, stay."""
    seq = _sweep(8)
    plain = KinematicRetargeter(MODEL).sequence(seq)
    factors = [0.01] * 3 + [7.0] * 3 + [0.5] * 3 + [3.0] * 3
    out = KinematicRetargeter(MODEL, direction_filter=_Scale(factors)).sequence(seq)
    np.testing.assert_allclose(out.values, plain.values, atol=1e-9)


@pytest.mark.parametrize("bad", [0.0, 1e-10])
def test_a_filtered_direction_of_no_length_holds_the_arm(bad: float) -> None:
    seq = _seq([person(*BENT)] * 3)
    factors = [1.0] * 3 + [bad] * 3 + [1.0] * 6  # the right forearm shrunk to (nearly) nothing
    va = KinematicRetargeter(MODEL, direction_filter=_Scale(factors))
    out = va.sequence(seq)
    elbow = va.channels.index("right.elbow")
    assert (out.confidence[:, elbow] == 0).all() and np.isnan(out.values[:, elbow]).all()


@pytest.mark.parametrize("component", [0, 1, 2])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_a_filtered_direction_not_finite_holds_the_arm_and_is_not_solved(component: int, bad: float) -> None:
    """A direction filter that returns NaN or inf in one component of the right upper arm: that arm holds
    (NaN, confidence 0) and is neither solved nor counted out of reach; the left arm tracks."""
    seq = _seq([person(*BENT)] * 3)
    factors = [1.0] * 12
    factors[component] = bad
    va = KinematicRetargeter(MODEL, direction_filter=_Scale(factors))
    out = va.sequence(seq)
    right = _right(va)
    assert (out.confidence[:, right] == 0).all() and np.isnan(out.values[:, right]).all()
    assert va.counters.solved == {"right": 0, "left": 3} and va.counters.unreachable == {"right": 0, "left": 0}


def test_a_direction_filter_continues_across_chunks() -> None:
    seq = _sweep(20)
    make = lambda: KinematicRetargeter(MODEL, direction_filter=make_filter("one-euro", min_cutoff=0.5))  # noqa: E731
    whole = make().sequence(seq)
    va = make()
    a = va.sequence(_part(seq, 0, 9))
    b = va.sequence(_part(seq, 9), fresh=False)
    np.testing.assert_array_equal(np.concatenate([a.values, b.values]), whole.values)
    # and a call without ``fresh`` starts over: the second chunk alone, as a new retargeter sees it
    np.testing.assert_array_equal(va.sequence(_part(seq, 9)).values, make().sequence(_part(seq, 9)).values)


def test_the_gate_continues_across_chunks() -> None:
    seq = _sweep(20)
    pos = seq.positions.copy()
    w = CANONICAL.index("WristRight")
    pos[10:13, w] += [0.0, 0.0, -0.8]  # 80 cm off for 3 frames, starting just after the chunk boundary
    seq = SkeletonSequence(seq.timestamps, pos, seq.confidence, CANONICAL)
    whole = KinematicRetargeter(MODEL)
    w_out = whole.sequence(seq)
    va = KinematicRetargeter(MODEL)
    a = va.sequence(_part(seq, 0, 10))
    b = va.sequence(_part(seq, 10), fresh=False)
    np.testing.assert_array_equal(np.concatenate([a.confidence, b.confidence]), w_out.confidence)
    assert va.events_per_frame()["rejected"].tolist() == whole.events_per_frame()["rejected"][10:].tolist()


# -- the continuity rule -------------------------------------------------------------------------------------


def _with_rule() -> RobotModel:
    model = load_robot_model(TELEBOT)
    for arm in model.arms.values():
        arm.solver.continuity = Continuity()
    return model


def _reference(model: RobotModel, seq: SkeletonSequence, wrist_gap: range = range(0)) -> np.ndarray:
    """The right arm's joints (degrees) by the documented rule, on the solver itself: each frame from the last
    solution, the continuity rule from the second frame on; while the forearm is missing, the last confident
    forearm, and the forearm's joints stay where their servos are."""
    chain = model.arms["right"]
    n_up = chain.n_upper
    prev = chain.zero.tolist()
    fore = None
    out = []
    for i in range(len(seq)):
        shoulder, elbow, wrist = (
            seq.positions[i, CANONICAL.index(n)] for n in ("ShoulderRight", "ElbowRight", "WristRight")
        )
        up = _u(elbow - shoulder)
        if i not in wrist_gap:
            fore = _u(wrist - elbow)
        q, _, _ = solve_floats(chain.solver, up, fore, prev, need_error=False, continuous=i > 0)
        if i in wrist_gap:
            q = [*q[:n_up], *prev[n_up:]]
        prev = q
        out.append([math.degrees(v) for v in q])
    return np.array(out)


def _turning_sweep(n: int = 40) -> SkeletonSequence:
    """The right arm raised out to the side and the forearm swung round through the straight elbow: where the
    nearest solution and the continuity rule part."""
    frames = []
    for a in np.linspace(-1.3, 1.3, n):
        fore = (1.0, np.sin(a) * 0.8, -np.cos(a) * 0.8 if a < 0 else np.cos(a) * 0.8)
        frames.append(person(upper_r=(1.0, -0.3, 0.0), fore_r=fore))
    return _seq(frames)


def test_with_the_continuity_rule_the_stream_is_the_rule_applied_frame_by_frame() -> None:
    model = _with_rule()
    seq = _turning_sweep()
    va = KinematicRetargeter(model, use_gate=False)
    out = va.sequence(seq)
    np.testing.assert_allclose(out.values[:, _right(va)], _reference(model, seq), atol=1e-9)


def test_with_the_continuity_rule_a_missing_forearm_keeps_its_joints_where_the_servos_are() -> None:
    model = _with_rule()
    seq = _turning_sweep()
    gap = range(15, 22)
    conf = seq.confidence.copy()
    conf[list(gap), CANONICAL.index("WristRight")] = 0.0
    seq = SkeletonSequence(seq.timestamps, seq.positions, conf, CANONICAL)
    va = KinematicRetargeter(model, use_gate=False)
    out = va.sequence(seq)
    ref = _reference(model, seq, gap)
    right = _right(va)
    n_up = model.arms["right"].n_upper
    tracked = [i for i in range(len(seq)) if i not in gap]
    np.testing.assert_allclose(out.values[tracked][:, right], ref[tracked], atol=1e-9)
    np.testing.assert_allclose(out.values[list(gap)][:, right[:n_up]], ref[list(gap)][:, :n_up], atol=1e-9)


# -- compute ---------------------------------------------------------------------------------------------


def _frames() -> tuple[np.ndarray, np.ndarray]:
    poses = [person(*BENT), person(), person(**OUT_OF_REACH), person(BENT[2], BENT[3], BENT[0], BENT[1])]
    return np.stack([p for p, _ in poses]), np.stack([c for _, c in poses])


def test_compute_on_a_stack_is_each_frame_in_turn_without_time() -> None:
    pos, conf = _frames()
    ref = KinematicRetargeter(MODEL)
    expected = [ref.step(math.nan, p, c, CANONICAL) for p, c in zip(pos, conf, strict=True)]
    va = KinematicRetargeter(MODEL)
    values, c = va.compute(pos.reshape(2, 2, 25, 3), conf.reshape(2, 2, 25), CANONICAL)
    assert values.shape == c.shape == (2, 2, 8)
    np.testing.assert_array_equal(values.reshape(4, 8), [e[0] for e in expected])
    np.testing.assert_array_equal(c.reshape(4, 8), [e[1] for e in expected])


def test_compute_on_one_frame_runs_no_speed_test() -> None:
    pos, conf = person()
    va = KinematicRetargeter(MODEL)
    va.step(0.0, pos, conf, CANONICAL)
    moved, _ = person(fore_r=(0, 0, -1), fore_l=(0, 0, -1))  # both wrists 35 cm away: too fast for 1/30 s
    values, c = va.compute(moved, conf, CANONICAL)
    assert va.events()["rejected"] == 0 and (c == 1).all()
    values2, _ = va.compute(moved, conf, CANONICAL)
    fresh = KinematicRetargeter(MODEL)
    fresh.step(0.0, pos, conf, CANONICAL)
    np.testing.assert_array_equal(values, fresh.step(math.nan, moved, conf, CANONICAL)[0])
    np.testing.assert_array_equal(values2, values)


def test_compute_refuses_more_confidence_rows_than_frames() -> None:
    pos, conf = _frames()
    with pytest.raises(ValueError):
        KinematicRetargeter(MODEL).compute(pos[:3], conf, CANONICAL)


# -- a robot whose arms differ -------------------------------------------------------------------------------


def _three_joint_left_arm():
    raw = {
        "shoulder": [-0.20, 0.0, 0.0],
        "upper_arm": [0.0, -0.30, 0.0],
        "forearm": [0.0, -0.28, 0.0],
        "joints": [
            {"name": "shoulder_pitch", "axis": [1.0, 0.0, 0.0], "at": "shoulder", "limits": [-90.0, 90.0]},
            {"name": "shoulder_roll", "axis": [0.0, 0.0, -1.0], "at": "shoulder", "limits": [0.0, 180.0]},
            {"name": "elbow", "axis": [1.0, 0.0, 0.0], "at": "elbow", "limits": [-90.0, 90.0]},
        ],
    }
    return parse_arm("test", "left", raw)


def test_each_arm_fills_its_own_channels_when_the_arms_differ_in_length() -> None:
    left = _three_joint_left_arm()
    both = RobotModel("odd", {"right": MODEL.arms["right"], "left": left})
    pos, conf = person(*BENT)
    va = KinematicRetargeter(both)
    assert va.channels == (*MODEL.arms["right"].joint_names, *left.joint_names)
    values, c = va.step(0.0, pos, conf, CANONICAL)
    right_only = KinematicRetargeter(RobotModel("r", {"right": MODEL.arms["right"]}))
    r_values, r_c = right_only.step(0.0, pos, conf, CANONICAL)
    l_values, l_c = KinematicRetargeter(RobotModel("l", {"left": left})).step(0.0, pos, conf, CANONICAL)
    np.testing.assert_array_equal(values, np.concatenate([r_values, l_values]))
    np.testing.assert_array_equal(c, np.concatenate([r_c, l_c]))


class _Fill(Filter):
    """Passes the components through and fills the missing ones with a fixed guess (as a predicting filter
    would): a finite direction for a segment whose confidence is 0."""

    name = "fill"

    def __init__(self, guess: list[float]) -> None:
        self.guess = np.array(guess, dtype=np.float64)

    def reset(self) -> None:
        pass

    def step(self, t: float, values, confidence):
        x = np.asarray(values, dtype=np.float64)
        return np.where(np.isfinite(x), x, self.guess)


def test_the_confidence_not_the_filter_decides_what_is_tracked() -> None:
    """A direction filter that fills unconfident segments with a guess: the guessed right upper arm is not
    solved, and a guessed right forearm is not used (the last confident one is)."""
    guess = [0.0, 0.0, -1.0] * 4  # every segment pointing forward
    good = person(*BENT)
    no_upper = (good[0], _without(good[1], "ElbowRight"))
    no_fore = (good[0], _without(good[1], "WristRight"))
    plain = KinematicRetargeter(MODEL, use_gate=False)
    ref = plain.sequence(_seq([good, no_fore]))
    va = KinematicRetargeter(MODEL, use_gate=False, direction_filter=_Fill(guess))
    out = va.sequence(_seq([good, no_upper, no_fore]))
    right = _right(va)
    assert va.counters.solved == {"right": 2, "left": 3}
    assert (out.confidence[1, right] == 0).all() and np.isnan(out.values[1, right]).all()
    np.testing.assert_allclose(out.values[2], ref.values[1], atol=1e-9, equal_nan=True)
    np.testing.assert_array_equal(out.confidence[2], ref.confidence[1])


def _raise_through_a_gap() -> tuple[SkeletonSequence, range]:
    """The right arm hangs with the forearm bent forward (elbow +90 degrees); with the wrist lost, the upper arm
    rises forward to horizontal; then the wrist is back, the forearm pointing up (elbow +90 again)."""
    frames = [person(upper_r=(0, -1, 0), fore_r=(0, 0, -1))] * 4
    gap = range(4, 10)
    for th in np.radians(np.linspace(15, 90, len(gap))):
        p, c = person(upper_r=(0, -np.cos(th), -np.sin(th)), fore_r=(0, -1, 0))
        frames.append((p, _without(c, "WristRight")))
    frames += [person(upper_r=(0, 0, -1), fore_r=(0, 1, 0))] * 4
    return _seq(frames), gap


def test_after_a_forearm_gap_the_rule_starts_from_the_servos_not_the_held_solve() -> None:
    model = _with_rule()
    seq, gap = _raise_through_a_gap()
    va = KinematicRetargeter(model, use_gate=False)
    out = va.sequence(seq)
    ref = _reference(model, seq, gap)
    right = _right(va)
    elbow = va.channels.index("right.elbow")
    assert out.values[gap.stop, elbow] == pytest.approx(90.0, abs=1e-6)  # where the servo still is: no step
    np.testing.assert_allclose(out.values[gap.stop :][:, right], ref[gap.stop :], atol=1e-9)

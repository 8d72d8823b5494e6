"""The pipeline's wiring and its safety rules, on constructed skeletons."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.filters import make_filter
from telearm.pipeline import HOLDING, IDLE, RESTING, TRACKING, Pipeline, run_live
from telearm.protocols.telearm_ascii import LineParser
from telearm.servo import parse_robot
from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, Skeleton, SkeletonSequence
from telearm.vectorize import PaperVectorizer

ROBOT = parse_robot(
    {
        "safety": {"rest_after_s": 0.5, "rest_speed": 20.0},
        "defaults": {"speed": 200.0},
        "servo": [
            {"id": i + 1, "angle": ch, "rest": 90.0}
            for i, ch in enumerate(PAPER_CHANNELS)
        ],
    }
)  # fmt: skip


def pose(t: float, phase: float = 0.0) -> Skeleton:
    pos = np.zeros((len(CANONICAL_JOINTS), 3))

    def put(n: str, p) -> None:
        pos[CANONICAL.index(n)] = p

    put("SpineBase", [0, 0, 2])
    put("SpineShoulder", [0, 0.5, 2])
    put("ShoulderLeft", [-0.18, 0.48, 2])
    put("ShoulderRight", [0.18, 0.48, 2])
    a = 0.6 + 0.5 * np.sin(phase)
    put("ElbowRight", [0.18 + 0.05, 0.48 - 0.3 * np.cos(a), 2 - 0.3 * np.sin(a)])
    put("WristRight", pos[CANONICAL.index("ElbowRight")] + [0.05, 0.1, -0.2])
    put("ElbowLeft", [-0.23, 0.2, 1.9])
    put("WristLeft", [-0.25, 0.3, 1.7])
    return Skeleton(t, pos, np.ones(len(CANONICAL_JOINTS)), CANONICAL)


def recording(n: int = 60) -> SkeletonSequence:
    return SkeletonSequence.from_frames([pose(i / 30, i / 10) for i in range(n)])


def pipeline(filter_name: str = "paper-lkf") -> Pipeline:
    return Pipeline(PaperVectorizer(), make_filter(filter_name), ROBOT)


def test_batch_and_live_send_the_same_bytes() -> None:
    seq = recording()
    batch = pipeline().run_batch(seq)
    live = pipeline()
    assert [live.process(sk).data for sk in seq] == batch.data
    assert all(d.endswith(b"\n") for d in batch.data)


def test_joint_smoother_runs_before_the_vectorizer_live_and_batch_alike() -> None:
    from telearm.filters import make_joint_smoother

    rng = np.random.default_rng(3)
    clean = recording(90)
    noisy = SkeletonSequence(clean.timestamps, clean.positions + rng.normal(0, 0.01, clean.positions.shape),
                             clean.confidence, clean.joint_set)  # fmt: skip

    def pipe() -> Pipeline:
        return Pipeline(
            PaperVectorizer(), make_filter("none"), ROBOT, joint_smoother=make_joint_smoother("holt:heavy")
        )

    batch = pipe().run_batch(noisy)
    live = pipe()
    assert [live.process(sk).data for sk in noisy] == batch.data
    plain = pipeline("none").run_batch(noisy)
    truth = PaperVectorizer().sequence(clean).values
    # the raw angles are the unsmoothed skeleton's; what was filtered (here: passed through) is smoother
    np.testing.assert_array_equal(batch.raw.values, plain.raw.values)
    jit = np.std(np.diff(batch.filtered.values - truth, axis=0))
    assert jit < 0.5 * np.std(np.diff(plain.filtered.values - truth, axis=0))


def test_joint_smoother_names_are_checked() -> None:
    from telearm.filters import make_joint_smoother

    assert make_joint_smoother("none") is None
    assert make_joint_smoother("holt", smoothing=0.2).params.smoothing == 0.2  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="unknown joint smoother 'kalman'"):
        make_joint_smoother("kalman")
    with pytest.raises(ValueError, match="unknown Holt preset 'silky'"):
        make_joint_smoother("holt:silky")
    with pytest.raises(ValueError, match="joint smoother 'holt'"):
        make_joint_smoother("holt", ExpM=2.0)


def test_every_line_is_valid_protocol() -> None:
    parser = LineParser(frozenset(range(1, 9)))
    for data in pipeline().run_batch(recording()).data:
        (line,) = parser.feed(data)
        assert line.error is None and len(line.moves) == 8


def test_missing_wrist_holds_only_the_forearm_servos() -> None:
    p = pipeline("none")
    for i in range(10):
        p.process(pose(i / 30, i / 10))
    before = p.safety.last_target.copy()
    sk = pose(10 / 30, 1.0)
    sk.positions[CANONICAL.index("WristRight")] = np.nan
    r = p.process(sk)
    assert r.states[2:4] == (HOLDING, HOLDING)
    assert r.states[:2] == (TRACKING, TRACKING)
    np.testing.assert_array_equal(r.servo[2:4], before[2:4])
    assert b"nan" not in r.data


def _robot_resting_after(rest_after_s: float):
    return parse_robot(
        {
            "safety": {"rest_after_s": rest_after_s, "rest_speed": 20.0},
            "defaults": {"speed": 200.0},
            "servo": [{"id": i + 1, "angle": ch, "rest": 90.0} for i, ch in enumerate(PAPER_CHANNELS)],
        }
    )


def _tracked_then_lost(n_tracked: int, n_lost: int, fps: float) -> SkeletonSequence:
    frames = [pose(i / fps, i / 10) for i in range(n_tracked)]
    lost = pose(0.0)
    lost.confidence[:] = 0.0
    lost_frames = range(n_tracked, n_tracked + n_lost)
    frames += [Skeleton(i / fps, lost.positions, lost.confidence, CANONICAL) for i in lost_frames]
    return SkeletonSequence.from_frames(frames)


@pytest.mark.parametrize("path", ["live", "batch"])
@pytest.mark.parametrize(("rest_after_s", "fps"), [(0.5, 30.0), (1.2, 30.0), (0.25, 100.0)])
def test_tracking_loss_rests_at_rest_after_s_within_one_frame(path: str, rest_after_s: float, fps: float) -> None:
    robot = _robot_resting_after(rest_after_s)
    p = Pipeline(PaperVectorizer(), make_filter("paper-lkf"), robot)
    seq = _tracked_then_lost(10, int(3 * rest_after_s * fps), fps)
    if path == "live":
        results = [p.process(sk) for sk in seq]
        states = [r.states for r in results]
        servo = np.array([r.servo for r in results])
    else:
        batch = p.run_batch(seq)
        states, servo = batch.states, batch.servo
    t_lost = seq.timestamps[9]  # the last confident frame
    first_rest = next(k for k, s in enumerate(states) if s[0] == RESTING)
    waited = seq.timestamps[first_rest] - t_lost
    # Rest starts on the first frame at or after rest_after_s: never before, and at most one frame late.
    assert rest_after_s - 1e-9 <= waited < rest_after_s + 1 / fps - 1e-9
    assert all(s == (HOLDING,) * 8 for s in states[10:first_rest])  # holding the last command until then
    assert all(s == (RESTING,) * 8 for s in states[first_rest:])
    np.testing.assert_array_equal(servo[10:first_rest], np.repeat(servo[9:10], first_rest - 10, axis=0))
    np.testing.assert_array_equal(servo[first_rest:], 90.0)


def test_tracking_loss_eases_to_rest_at_the_rest_speed_and_rejoins_at_once() -> None:
    p = pipeline()
    seq = _tracked_then_lost(10, 30, 30.0)
    r = [p.process(sk) for sk in seq][-1]
    assert r.states[0] == RESTING
    assert r.servo[0] == 90.0 and {c.speed for c in r.commands} == {20.0}
    # Tracking comes back: the servo follows again at once.
    back = p.process(pose(41 / 30, 4.1))
    assert back.states == (TRACKING,) * 8 and {c.speed for c in back.commands} == {200.0}


def test_servo_never_commanded_is_not_sent() -> None:
    p = pipeline()
    sk = pose(0.0)
    sk.confidence[CANONICAL.index("ElbowLeft")] = 0.0
    r = p.process(sk)
    assert r.states[4:] == (IDLE,) * 4
    assert {c.servo_id for c in r.commands} == {1, 2, 3, 4}


def test_out_of_range_values_are_clamped_and_counted() -> None:
    robot = parse_robot({"servo": [{"id": 1, "angle": "right.alpha", "limits": [60.0, 120.0], "rest": 90.0}]})
    p = Pipeline(PaperVectorizer(), make_filter("none"), robot)
    sk = pose(0.0)
    sk.positions[CANONICAL.index("ElbowRight")] = [0.18, 0.48, 1.7]  # arm straight at the sensor: alpha 180
    r = p.process(sk)
    assert r.servo[0] == 120.0 and r.clamped == 1 and p.safety.counters.clamped == 1
    assert r.data == b"<1,120.0,120>\n"


class Exploding(PaperVectorizer):
    def compute(self, positions, confidence, joint_set):  # type: ignore[override]
        if positions[0, 0] == 123.0:
            raise ValueError("corrupt frame")
        return super().compute(positions, confidence, joint_set)


def test_a_frame_that_breaks_a_stage_is_counted_and_held() -> None:
    p = Pipeline(Exploding(), make_filter("paper-lkf"), ROBOT)
    p.process(pose(0.0))
    bad = pose(1 / 30)
    bad.positions[0, 0] = 123.0
    r = p.process(bad)
    assert p.safety.counters.bad_frames == 1
    assert all(s == HOLDING for s in r.states)


def test_ctrl_c_brings_the_servos_to_rest() -> None:
    sent: list[bytes] = []

    class Sink:
        def write(self, data: bytes) -> None:
            sent.append(data)

    def frames():
        for i in range(5):
            yield pose(i / 30, i / 10)
        raise KeyboardInterrupt

    summary = run_live(pipeline(), frames(), Sink())
    assert summary.interrupted and summary.frames == 5
    (rest,) = LineParser(frozenset(range(1, 9))).feed(sent[-1])
    assert [(m.servo_id, m.angle, m.speed) for m in rest.moves] == [(i, 90.0, 20) for i in range(1, 9)]


def test_robot_needs_its_channels() -> None:
    robot = parse_robot({"servo": [{"id": 1, "angle": "right.wrist_roll"}]})
    with pytest.raises(ValueError, match=r"right\.wrist_roll"):
        Pipeline(PaperVectorizer(), make_filter("none"), robot)

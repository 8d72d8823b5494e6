"""The pipeline's wiring and its safety rules, on constructed skeletons."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.filters import make_filter
from telearm.pipeline import HOLDING, IDLE, RESTING, TRACKING, FrameResult, LiveSummary, Pipeline, run_live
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


def _mixed_stream() -> SkeletonSequence:
    """10 tracked frames, 20 with the left arm lost (it holds, then rests after 0.5 s), 5 tracked again."""
    frames = []
    for i in range(35):
        sk = pose(i / 30, i / 10)
        if 10 <= i < 30:
            for j in ("ElbowLeft", "WristLeft"):
                sk.confidence[CANONICAL.index(j)] = 0.0
        frames.append(sk)
    return SkeletonSequence.from_frames(frames)


def test_counters_count_every_frame_held_rested_and_clamped_servo_live_and_batch() -> None:
    robot = parse_robot(
        {
            "safety": {"rest_after_s": 0.5, "rest_speed": 20.0},
            "defaults": {"speed": 200.0},
            "servo": [{"id": i + 1, "angle": ch, "rest": 90.0, "limits": [0.0, 180.0] if i else [90.0, 91.0]}
                      for i, ch in enumerate(PAPER_CHANNELS)],
        }
    )  # fmt: skip
    seq = _mixed_stream()
    live = Pipeline(PaperVectorizer(), make_filter("none"), robot)
    results = [live.process(sk) for sk in seq]
    batch = Pipeline(PaperVectorizer(), make_filter("none"), robot).run_batch(seq)
    left = [r.states[4:] for r in results]
    held = sum(s.count(HOLDING) for s in left)
    rested = sum(s.count(RESTING) for s in left)
    # the left arm's 4 servos, lost 20 frames (29/30 - 9/30 = 0.67 s): hold 14 frames, then rest 6
    assert (held, rested) == (4 * 14, 4 * 6)
    clamped = sum(r.clamped for r in results)
    assert clamped == 35  # servo 1's 1-degree range clamps it on every frame; it is always tracked
    for counters in (live.safety.counters, batch.counters):
        assert (counters.frames, counters.held, counters.rested, counters.clamped) == (35, held, rested, clamped)
        assert counters.bad_frames == 0
    assert batch.states == [r.states for r in results]
    # While the left arm rests, the right arm keeps its own speed: the rest speed is only for the resting.
    resting = next(r for r in results if r.states[4] == RESTING)
    assert [c.speed for c in resting.commands] == [200.0] * 4 + [20.0] * 4
    np.testing.assert_array_equal(batch.speeds, [[c.speed for c in r.commands] for r in results])


def test_batch_result_carries_what_the_live_frames_carry() -> None:
    seq = recording(20)
    batch = pipeline().run_batch(seq)
    live = pipeline()
    for i, sk in enumerate(seq):
        r = live.process(sk)
        assert r.timestamp == sk.timestamp == r.raw.timestamp
        np.testing.assert_array_equal(r.raw.values, batch.raw.values[i])
        np.testing.assert_array_equal(r.raw.confidence, batch.raw.confidence[i])
        np.testing.assert_array_equal(r.filtered, batch.filtered.values[i])
        np.testing.assert_array_equal(r.servo, batch.servo[i])
    assert batch.servo_ids == tuple(range(1, 9)) and batch.servo.dtype == np.float64


def test_nothing_to_send_is_no_bytes_live_and_batch() -> None:
    lost = pose(0.0)
    lost.confidence[:] = 0.0
    frames = [Skeleton(i / 30, lost.positions, lost.confidence, CANONICAL) for i in (0, 1, 2)]
    seq = SkeletonSequence.from_frames(frames)
    batch = pipeline().run_batch(seq)
    assert batch.data == [b"", b"", b""] and np.all(np.isnan(batch.servo))
    r = pipeline().process(seq[0])
    assert r.data == b"" and r.commands == () and r.states == (IDLE,) * 8


@pytest.mark.parametrize("checksum", [False, True])
def test_the_robot_file_checksum_reaches_every_line(checksum: bool) -> None:
    from telearm.protocols.telearm_ascii import encode_batch

    robot = parse_robot({"robot": {"checksum": checksum}, "servo": [{"id": 1, "angle": "right.alpha"}]})
    p = Pipeline(PaperVectorizer(), make_filter("none"), robot)
    r = p.process(pose(0.0))
    assert r.data == encode_batch(r.commands, checksum)
    assert p.run_batch(recording(3)).data[0] == encode_batch(r.commands, checksum)
    assert p.shutdown_bytes() == encode_batch(p.safety.rest_commands(), checksum)
    assert (b"*" in r.data) == checksum


def test_a_given_protocol_is_used_for_every_line() -> None:
    from telearm.protocols import make_protocol

    calls: list[tuple[int, bool]] = []

    class Counting:
        """The telearm protocol, counting the commands of each line it encodes."""

        def __init__(self) -> None:
            self._inner = make_protocol("telearm-ascii")
            self.name, self.max_id = "counting", self._inner.max_id
            self.has_checksum, self.angle_range = self._inner.has_checksum, self._inner.angle_range

        def encode(self, commands, checksum: bool = False) -> bytes:  # type: ignore[no-untyped-def]
            calls.append((len(commands), checksum))
            return b"%d\n" % len(commands)

        def status_query(self, checksum: bool = False) -> bytes | None:
            return None

        def parse_reply(self, line: bytes):  # type: ignore[no-untyped-def]
            return None

    p = Pipeline(PaperVectorizer(), make_filter("none"), ROBOT, protocol=Counting())
    assert p.process(pose(0.0)).data == b"8\n" and p.shutdown_bytes() == b"8\n"
    assert p.run_batch(recording(2)).data == [b"8\n", b"8\n"]
    assert calls == [(8, False)] * 4


@pytest.mark.parametrize("filter_name", ["paper-lkf", "one-euro", "telearm", "kalman"])
def test_live_and_batch_agree_for_filters_that_use_time_on_irregular_frames(filter_name: str) -> None:
    rng = np.random.default_rng(7)
    t = np.cumsum(rng.uniform(0.01, 0.08, 40))
    seq = SkeletonSequence.from_frames([pose(float(ti), i / 7) for i, ti in enumerate(t)])
    batch = pipeline(filter_name).run_batch(seq)
    live = pipeline(filter_name)
    filtered = np.array([live.process(sk).filtered for sk in seq])
    np.testing.assert_allclose(filtered, batch.filtered.values, rtol=0, atol=1e-9)
    # and time matters to them: the same frames at twice the rate filter differently
    faster = SkeletonSequence(seq.timestamps / 2, seq.positions, seq.confidence, seq.joint_set)
    if filter_name != "paper-lkf":  # the paper's LKF counts frames, not seconds
        assert np.max(np.abs(pipeline(filter_name).run_batch(faster).filtered.values - filtered)) > 1e-3


def test_bad_frames_are_counted_one_by_one() -> None:
    p = Pipeline(Exploding(), make_filter("none"), ROBOT)
    for i in range(3):
        bad = pose(i / 30)
        bad.positions[0, 0] = 123.0
        p.process(bad)
    assert p.safety.counters.bad_frames == 3 and p.safety.counters.frames == 3


def test_live_summary_counts_frames_bytes_time_and_servo_range() -> None:
    sent: list[bytes] = []

    class Sink:
        def write(self, data: bytes) -> None:
            sent.append(data)

    ticks = iter(range(1000))
    seen: list[tuple[float, int]] = []
    seq = _mixed_stream()
    reference = pipeline("none")
    ref = [reference.process(sk) for sk in seq]

    def on_frame(r: FrameResult, s: LiveSummary) -> None:
        seen.append((r.timestamp, s.frames))

    summary = run_live(pipeline("none"), iter(seq), Sink(), on_frame=on_frame, clock=lambda: float(next(ticks)))
    assert sent[:-1] == [r.data for r in ref] and summary.bytes_sent == sum(map(len, sent))
    assert summary.frames == 35 and summary.tracked_frames == 35  # the right arm is tracked throughout
    assert summary.cost_s == [1.0] * 35  # one clock tick between a frame's arrival and its bytes
    assert (summary.first_t, summary.last_t) == (seq.timestamps[0], seq.timestamps[-1])
    assert seen == [(float(seq.timestamps[i]), i + 1) for i in range(35)]
    servo = np.array([r.servo for r in ref])
    np.testing.assert_array_equal(summary.min_servo, np.nanmin(servo, axis=0))
    np.testing.assert_array_equal(summary.max_servo, np.nanmax(servo, axis=0))
    assert summary.counters.frames == 35 and summary.counters.rested == 4 * 6

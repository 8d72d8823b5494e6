"""The per-frame paths on Python floats against their array forms: servo map, commands, safety rules, ASCII line.

The live loop runs these on floats (``ServoMap.apply_frame``, ``commands_frame``, ``Safety.step_frame``); the
array forms are what batch and the robot station call. Each pair must agree exactly."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.pipeline import HOLDING, IDLE, RESTING, STATES, TRACKING, Safety
from telearm.protocols.telearm_ascii import encode_batch, encode_move, encode_table
from telearm.servo import ServoMap, parse_robot
from telearm.servo_command import ServoCommand

ROBOT = parse_robot(
    {
        "safety": {"rest_after_s": 0.3, "rest_speed": 25.0},
        "servo": [
            {"id": i + 1, "angle": ch, "rest": 90.0, "limits": [10.0, 170.0], "trim": 1.5 * i,
             "invert": i % 3 == 0, "input_range": [0.0, 180.0 - 10 * i], "speed": 100.0 + i,
             "pulse_range_us": [500.0 + i, 2500.0 - i]}
            for i, ch in enumerate(PAPER_CHANNELS)
        ],
    }
)  # fmt: skip


def _angles(rng: np.random.Generator, n: int) -> np.ndarray:
    """Angles across and beyond the servos' ranges, with NaN and inf where a channel has nothing."""
    a = rng.uniform(-60.0, 240.0, (n, len(PAPER_CHANNELS)))
    a[rng.random(a.shape) < 0.1] = np.nan
    a[rng.random(a.shape) < 0.02] = np.inf
    return a


def test_apply_frame_is_apply_to_the_bit() -> None:
    m = ServoMap(ROBOT, PAPER_CHANNELS)
    values = _angles(np.random.default_rng(1), 500)
    deg, clamped = m.apply(values)
    for row, d, c in zip(values, deg, clamped, strict=True):
        fd, fc = m.apply_frame(row.tolist())
        np.testing.assert_array_equal(fd, d)
        assert fc == c.tolist()
    assert clamped.any() and np.isnan(deg).any()


def test_commands_frame_is_commands_and_only_finite_drops_what_is_not_sent() -> None:
    m = ServoMap(ROBOT, PAPER_CHANNELS)
    rng = np.random.default_rng(2)
    for row in m.apply(_angles(rng, 100))[0]:
        speeds = rng.uniform(0.0, 300.0, len(row))
        assert repr(m.commands_frame(row.tolist(), speeds.tolist())) == repr(m.commands(row, speeds))  # NaN too
        sent = m.commands_frame(row.tolist(), speeds.tolist(), only_finite=True)
        assert [c.servo_id for c in sent] == [int(i) for i, a in zip(m.ids, row, strict=True) if np.isfinite(a)]
        for c in sent:
            k = m.ids.tolist().index(c.servo_id)
            lo, hi = ROBOT.servos[k].pulse_range_us
            assert c.pulse_us == lo + (hi - lo) * c.angle / 180.0  # ServoSpec.pulse_us: the controller's formula


def _reference_step(s: dict, t: float, servo_deg: np.ndarray, valid: np.ndarray, m: ServoMap) -> tuple:
    """The safety rules as the pipeline's module docstring states them, on arrays (the form before floats)."""
    targets = np.where(valid, servo_deg, s["last_target"])
    speeds = m.speeds.copy()
    s["last_valid_t"] = np.where(valid, t, s["last_valid_t"])
    seen = np.isfinite(s["last_valid_t"])
    resting = ~valid & seen & (t - s["last_valid_t"] >= ROBOT.rest_after_s)
    targets = np.where(resting, m.rest, targets)
    speeds = np.where(resting, ROBOT.rest_speed, speeds)
    s["last_target"] = targets
    holding = ~valid & ~resting & np.isfinite(targets)
    states = np.select([valid, resting, holding], [TRACKING, RESTING, HOLDING], IDLE).tolist()
    s["held"] += int(holding.sum())
    s["rested"] += int(resting.sum())
    return targets, speeds, states


@pytest.mark.parametrize("seed", [3, 4])
def test_safety_step_frame_follows_the_rules(seed: int) -> None:
    """Tracking, holding, easing to rest after rest_after_s, never-commanded servos idle: step (arrays) and
    step_frame (floats) agree with the rules written on arrays, frame by frame, on an irregular clock."""
    m = ServoMap(ROBOT, PAPER_CHANNELS)
    rng = np.random.default_rng(seed)
    n = 400
    t = np.cumsum(rng.uniform(0.005, 0.12, n))
    deg = m.apply(_angles(rng, n))[0]
    # runs of lost tracking, long enough to rest, and servos that start out lost
    valid = np.isfinite(deg) & (rng.random(deg.shape) < 0.85) & (np.arange(n)[:, None] > rng.integers(0, 40, 8))
    valid[100:160, :4] = False
    ref = {"last_target": np.full(8, np.nan), "last_valid_t": np.full(8, -np.inf), "held": 0, "rested": 0}
    arrays, floats = (Safety(m, ROBOT.rest_after_s, ROBOT.rest_speed) for _ in range(2))
    seen_states: set[str] = set()
    for i in range(n):
        want = _reference_step(ref, float(t[i]), deg[i], valid[i], m)
        got_a = arrays.step(float(t[i]), deg[i], valid[i])
        got_f = floats.step_frame(float(t[i]), deg[i].tolist(), valid[i].tolist())
        for got in (got_a, (np.array(got_f[0]), np.array(got_f[1]), got_f[2])):
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])
            assert got[2] == want[2]
        seen_states |= set(want[2])
        np.testing.assert_array_equal(floats.last_target, ref["last_target"])
    assert seen_states == {TRACKING, HOLDING, RESTING, IDLE}
    for s in (arrays, floats):
        assert (s.counters.frames, s.counters.held, s.counters.rested) == (n, ref["held"], ref["rested"])


def _lost_runs(rng: np.random.Generator, deg: np.ndarray) -> np.ndarray:
    """Which servos are confident per frame: random drop-outs, runs long enough to rest, late starters."""
    n = len(deg)
    valid = np.isfinite(deg) & (rng.random(deg.shape) < 0.85) & (np.arange(n)[:, None] > rng.integers(0, 40, 8))
    valid[100:160, :4] = False
    valid[230:330, 5] = False
    return valid


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_safety_step_chunk_is_step_frame(seed: int) -> None:
    """The rules on a whole chunk at once (batch) give step_frame's targets, speeds, states and counters,
    with chunk borders anywhere (inside a hold, inside a rest), on an irregular clock with a NaN time."""
    m = ServoMap(ROBOT, PAPER_CHANNELS)
    rng = np.random.default_rng(seed)
    n = 400
    t = np.cumsum(rng.uniform(0.005, 0.12, n))
    t[rng.integers(0, n)] = np.nan  # a frame without a time: nothing rests on it, nothing crashes
    deg = m.apply(_angles(rng, n))[0]
    valid = _lost_runs(rng, deg)
    frames, chunks = (Safety(m, ROBOT.rest_after_s, ROBOT.rest_speed) for _ in range(2))
    want = [frames.step_frame(float(t[i]), deg[i].tolist(), valid[i].tolist()) for i in range(n)]
    borders = sorted({0, 120, 131, n, *rng.choice(np.arange(1, n), 12, replace=False).tolist()})  # 100-160: lost
    got_t, got_v, got_s = [], [], []
    for a, b in itertools.pairwise(borders):
        targets, speeds, codes = chunks.step_chunk(t[a:b], deg[a:b], valid[a:b])
        got_t += targets.tolist()
        got_v += speeds.tolist()
        got_s += [[STATES[c] for c in row] for row in codes.tolist()]
        np.testing.assert_array_equal(chunks.last_target, want[b - 1][0])  # what the next chunk holds
    np.testing.assert_array_equal(np.array(got_t), np.array([w[0] for w in want]))
    np.testing.assert_array_equal(np.array(got_v), np.array([w[1] for w in want]))
    assert got_s == [w[2] for w in want]
    assert {s for row in got_s for s in row} == {TRACKING, HOLDING, RESTING, IDLE}
    assert chunks.counters == frames.counters
    np.testing.assert_array_equal(chunks.last_valid_t, frames.last_valid_t)


def test_encode_table_is_encode_batch_to_the_byte() -> None:
    """The batch encoder (table look-ups over a chunk) writes encode_batch's line for every frame: halves,
    the range's ends, speeds that round half to even, servos left out (NaN), frames with nothing to send."""
    rng = np.random.default_rng(6)
    n, ids = 2000, [3, 0, 99, 12, 7]
    ties = rng.choice([45.55, 0.04, 179.96, 0.0, 180.0, 0.05, 179.95, 12.25], (n, len(ids)))
    angles = np.where(rng.random((n, len(ids))) < 0.3, ties, rng.uniform(0, 180, (n, len(ids))))
    angles[rng.random(angles.shape) < 0.15] = np.nan
    angles[5] = np.nan
    speeds = np.where(rng.random(angles.shape) < 0.3, rng.integers(0, 1000, angles.shape) + 0.5,
                      rng.uniform(0, 1000, angles.shape))  # fmt: skip
    for checksum in (False, True):
        lines = encode_table(ids, angles, speeds, checksum)
        assert lines is not None
        for line, a_row, v_row in zip(lines, angles.tolist(), speeds.tolist(), strict=True):
            moves = zip(ids, a_row, v_row, strict=True)
            cmds = [ServoCommand(i, a, 0.0, v) for i, a, v in moves if np.isfinite(a)]
            assert line.encode("ascii") == (encode_batch(cmds, checksum) if cmds else b"")


@pytest.mark.parametrize(("angle", "speed"), [(180.06, 10.0), (-0.06, 10.0), (90.0, 1000.6), (90.0, -0.6)])
def test_encode_table_hands_a_move_it_cannot_send_back(angle: float, speed: float) -> None:
    """A move encode_batch would refuse: no table (None), so the caller encodes frame by frame and raises."""
    angles, speeds = np.full((3, 2), 90.0), np.full((3, 2), 30.0)
    angles[1, 1], speeds[1, 1] = angle, speed
    assert encode_table([1, 2], angles, speeds) is None
    angles[1, 1] = np.nan  # not sent: nothing to refuse
    assert encode_table([1, 2], angles, speeds) is not None


def test_a_line_is_its_moves_in_order() -> None:
    """encode_batch without a checksum (one string) is every move's encode_move, in order, then LF."""
    rng = np.random.default_rng(5)
    for _ in range(300):
        n = int(rng.integers(1, 17))
        ties = rng.choice([45.55, 0.04, 179.96, 0.0, 180.0], n)  # halves, and the range's ends
        angles = np.where(rng.random(n) < 0.3, ties, rng.uniform(0, 180, n))
        ids, speeds = rng.integers(0, 100, n).tolist(), rng.uniform(0, 1000, n).tolist()
        cmds = [ServoCommand(i, a, 0.0, v) for i, a, v in zip(ids, angles.tolist(), speeds, strict=True)]
        for checksum in (False, True):
            want = b"".join(encode_move(c.servo_id, c.angle, c.speed, checksum) for c in cmds) + b"\n"
            assert encode_batch(cmds, checksum) == want


@pytest.mark.parametrize(
    ("cmd", "message"),
    [(ServoCommand(100, 90.0, 0.0, 10.0), "servo id 100"), (ServoCommand(1, 180.06, 0.0, 10.0), "angle 180.06"),
     (ServoCommand(1, 90.0, 0.0, 1000.6), "speed 1000.6")],
)  # fmt: skip
def test_a_move_out_of_range_is_refused_in_a_line_too(cmd: ServoCommand, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        encode_batch([ServoCommand(1, 90.0, 0.0, 10.0), cmd])

"""Kinect SDK double exponential smoothing: hand-computed steps, presets, radii, inferred/untracked joints."""

from __future__ import annotations

import math

import numpy as np
import pytest

from telearm.filters import make_filter
from telearm.filters.holt import PRESETS, HoltFilter, HoltJointSmoother, HoltParams
from telearm.skeleton import KINECT_V1, SkeletonSequence


def _run(f: HoltFilter, xs: list[float], dt: float = 1.0, conf: list[float] | None = None) -> list[float]:
    cs = conf or [1.0] * len(xs)
    pairs = enumerate(zip(xs, cs, strict=True))
    return [float(f.step(i * dt, np.array([x]), np.array([c]))[0]) for i, (x, c) in pairs]


def test_hand_computed_sdk_steps() -> None:
    """s = c = p = 0.5, j = 1, m = 0.3, inputs 10, 12, 12.5, 12.3 (worked by hand from the SDK equations):
    n0: F=10, B=0, P=10.
    n1: F=(12+10)/2=11, B=.5*1=.5, P=11.25; |P-X|=.75>.3 -> P=12-.3=11.7.
    n2: d=|12.5-11|=1.5>j -> X'=12.5; F=.5*12.5+.5*(11+.5)=12; B=.5*1+.5*.5=.75; P=12.375 (|.125|<=.3).
    n3: d=.3<=j -> X'=.3*12.3+.7*12=12.09; F=.5*12.09+.5*12.75=12.42; B=.5*.42+.5*.75=.585;
        P=12.42+.2925=12.7125; |P-X|=.4125>.3 -> P=12.3+.3=12.6.
    At 30 frames/s the outputs are the same (the trend is per second, the prediction per frame)."""
    for dt in (1.0, 1.0 / 30.0):
        f = HoltFilter(smoothing=0.5, correction=0.5, prediction=0.5, jitter_radius=1.0, max_deviation_radius=0.3)
        out = _run(f, [10.0, 12.0, 12.5, 12.3], dt)
        assert out == pytest.approx([10.0, 11.7, 12.375, 12.6], abs=1e-12)


def test_presets_carry_the_published_values() -> None:
    assert PRESETS["default"] == HoltParams(0.5, 0.5, 0.5, 0.05, 0.04)
    assert PRESETS["some"] == PRESETS["default"]
    assert PRESETS["moderate"] == HoltParams(0.5, 0.1, 0.5, 0.1, 0.1)
    assert PRESETS["heavy"] == HoltParams(0.7, 0.3, 1.0, 1.0, 1.0)
    assert PRESETS["kinect2-sample"] == HoltParams(0.25, 0.25, 0.25, 0.03, 0.05)
    f = make_filter("holt", preset="heavy", lever_arm=0.5)
    assert isinstance(f, HoltFilter)
    assert f.params.jitter_radius == pytest.approx(np.degrees(1.0 / 0.5))  # 1 m at 0.5 m, in degrees
    with pytest.raises(ValueError):
        HoltFilter(preset="extreme")


def _settled(jitter: float, conf: float = 1.0) -> tuple[HoltFilter, float]:
    """A filter with no smoothing/prediction (so only the jitter radius acts) settled at 10."""
    f = HoltFilter(smoothing=0.0, correction=0.5, prediction=0.0, jitter_radius=jitter, max_deviation_radius=100)
    for i in range(10):
        f.step(i / 30.0, np.array([10.0]), np.ones(1))
    return f, 10 / 30.0


def test_jitter_radius_damps_small_steps_and_passes_large_ones() -> None:
    f, t = _settled(1.0)
    small = f.step(t, np.array([10.5]), np.ones(1))[0]
    assert small == pytest.approx(10.0 + 0.5 * 0.5)  # weight d/j = 0.5
    f, t = _settled(1.0)
    large = f.step(t, np.array([13.0]), np.ones(1))[0]
    assert large == pytest.approx(13.0)


def test_max_deviation_clamps_the_output_to_the_raw_value() -> None:
    f = HoltFilter(smoothing=0.9, correction=0.5, prediction=0.0, jitter_radius=0.01, max_deviation_radius=2.0)
    for i in range(20):
        f.step(i / 30.0, np.array([0.0]), np.ones(1))
    out = f.step(20 / 30.0, np.array([50.0]), np.ones(1))[0]
    assert out == pytest.approx(48.0)  # heavily smoothed value pulled to within 2 of the raw 50


def test_inferred_doubles_the_radii() -> None:
    f, t = _settled(1.0)
    tracked = f.step(t, np.array([11.5]), np.ones(1))[0]
    f, t = _settled(1.0)
    inferred = f.step(t, np.array([11.5]), np.array([0.5]))[0]
    assert tracked == pytest.approx(11.5)  # 1.5 > j: passes
    assert inferred == pytest.approx(10.0 + (1.5 / 2.0) * 1.5)  # 1.5 <= 2j: damped


def test_untracked_holds_then_restarts_the_channel() -> None:
    f = HoltFilter(preset="heavy")
    for i in range(10):
        f.step(i / 30.0, np.array([10.0, 20.0]), np.ones(2))
    held = f.step(10 / 30.0, np.array([np.nan, 21.0]), np.array([0.0, 1.0]))
    assert held[0] == pytest.approx(10.0)
    restarted = f.step(11 / 30.0, np.array([40.0, 21.0]), np.ones(2))
    assert restarted[0] == 40.0  # n = 0 again: output is the raw sample
    assert np.isfinite(restarted).all()


def _skeletons(seed: int) -> tuple[SkeletonSequence, np.ndarray]:
    rng = np.random.default_rng(seed)
    n_t, j = 150, len(KINECT_V1)
    t = np.arange(n_t) / 30.0
    true = np.zeros((n_t, j, 3))
    true[:] = rng.uniform(-0.5, 0.5, (1, j, 3)) + np.array([0.0, 0.0, 2.0])
    true[:, 11, 0] += 0.3 * np.sin(2 * t)  # the right hand waves
    pos = true + rng.normal(0, 0.01, true.shape)
    conf = np.ones((n_t, j))
    conf[:, 7] = 0.5  # left hand inferred throughout
    conf[60:70, 3] = 0.0  # head lost for a while, written as zeros as the SDK does
    pos[60:70, 3] = 0.0
    return SkeletonSequence(t, pos, conf, KINECT_V1, "synthetic"), true


def test_position_smoother_on_a_skeleton_sequence() -> None:
    seq, true = _skeletons(0)
    out = HoltJointSmoother("default").run(seq)
    assert out.positions.shape == seq.positions.shape and out.joint_set is seq.joint_set
    assert np.array_equal(out.confidence, seq.confidence)
    # untracked joint stays missing (raw zeros), then restarts at the raw sample
    assert np.array_equal(out.positions[60:70, 3], seq.positions[60:70, 3])
    assert np.array_equal(out.positions[70, 3], seq.positions[70, 3])
    # jitter on still joints is reduced
    still = [0, 1, 2, 4, 5]
    raw_jit = np.std(np.diff(seq.positions[20:, still], axis=0))
    new_jit = np.std(np.diff(out.positions[20:, still], axis=0))
    assert new_jit < 0.5 * raw_jit
    raw_err = np.sqrt(np.mean((seq.positions[20:, still] - true[20:, still]) ** 2))
    new_err = np.sqrt(np.mean((out.positions[20:, still] - true[20:, still]) ** 2))
    assert new_err < raw_err
    # the inferred joint (doubled radii) is smoothed more than the same data marked tracked
    tracked = SkeletonSequence(seq.timestamps, seq.positions, np.ones_like(seq.confidence), KINECT_V1)
    as_tracked = HoltJointSmoother("default").run(tracked)
    jit_inferred = np.std(np.diff(out.positions[20:, 7], axis=0))
    jit_tracked = np.std(np.diff(as_tracked.positions[20:, 7], axis=0))
    assert jit_inferred < jit_tracked


def test_position_smoother_uses_euclidean_distance_and_matches_the_angle_core() -> None:
    """A 3-D step of length 0.05 m inside a 0.1 m jitter radius is damped by 0.05/0.1 on every axis."""
    n_t = 12
    t = np.arange(n_t) / 30.0
    pos = np.tile(np.array([0.1, 0.2, 2.0]), (n_t, len(KINECT_V1), 1))
    pos[-1, 0] += np.array([0.03, 0.04, 0.0])
    seq = SkeletonSequence(t, pos, np.ones((n_t, len(KINECT_V1))), KINECT_V1)
    sm = HoltJointSmoother("default", smoothing=0.0, prediction=0.0, jitter_radius=0.1, max_deviation_radius=1)
    out = sm.run(seq)
    assert out.positions[-1, 0] == pytest.approx([0.1 + 0.015, 0.2 + 0.02, 2.0])
    # one coordinate alone through the angle front end gives the same numbers when the move is 1-D
    f = HoltFilter(smoothing=0.5, correction=0.5, prediction=0.5, jitter_radius=0.05, max_deviation_radius=0.04)
    rng = np.random.default_rng(1)
    x = 1.0 + np.cumsum(rng.normal(0, 0.02, 40))
    p1 = np.zeros((40, len(KINECT_V1), 3)) + np.array([0.0, 0.0, 2.0])
    p1[:, 0, 0] = x
    s1 = SkeletonSequence(np.arange(40) / 30.0, p1, np.ones((40, len(KINECT_V1))), KINECT_V1)
    via_joints = HoltJointSmoother("default").run(s1).positions[:, 0, 0]
    via_angles = np.array(_run(f, list(x), 1.0 / 30.0))
    assert np.allclose(via_joints, via_angles, rtol=0, atol=1e-12)


def test_restricting_the_joints_smooths_those_exactly_as_before_and_passes_the_rest() -> None:
    seq, _ = _skeletons(3)
    full = HoltJointSmoother("moderate").run(seq)
    some = ("ShoulderLeft", "ElbowLeft", "HandLeft", "Head", "NoSuchJointHere")  # names a set lacks are skipped
    part = HoltJointSmoother("moderate", joints=[j for j in some if j != "NoSuchJointHere"]).run(seq)
    rows = [KINECT_V1.index(j) for j in some[:4]]
    others = [i for i in range(len(KINECT_V1)) if i not in rows]
    np.testing.assert_allclose(part.positions[:, rows], full.positions[:, rows], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(part.positions[:, others], seq.positions[:, others])


def test_steady_path_with_inferred_joints_matches_the_full_path() -> None:
    seq, _ = _skeletons(4)  # joint 7 inferred throughout; the lost head leaves the steady path for a while
    fast = HoltJointSmoother("default").run(seq)
    slow = HoltJointSmoother("default")
    ref = []
    for sk in seq:
        slow._core._steady = False  # force the general branch every frame
        ref.append(slow.step(sk).positions)
    np.testing.assert_allclose(fast.positions, np.array(ref), rtol=0, atol=1e-12)


def _reference_holt(
    t: np.ndarray, x: np.ndarray, conf: np.ndarray, s: float, c: float, p: float, j: float, m: float
) -> np.ndarray:
    """The module docstring's equations for HoltFilter, written out per channel and per frame in floats: the
    trend per second times the step (the step kept from the last frame that moved the clock forward, 1/30 s
    before any), n counted per channel and reset by an untracked sample, radii doubled when inferred, the last
    output held over untracked samples (NaN before the first)."""
    n_t, k = x.shape
    out = np.full((n_t, k), np.nan)
    dt, t_last = 1.0 / 30.0, None
    state = [{"n": 0, "x": 0.0, "f": 0.0, "b": 0.0} for _ in range(k)]
    for i in range(n_t):
        if t_last is not None and t[i] > t_last:
            dt = t[i] - t_last
        t_last = t[i] if t_last is None else max(t_last, t[i])
        for ch in range(k):
            st, xi, ci = state[ch], float(x[i, ch]), float(conf[i, ch])
            if not (ci > 0 and np.isfinite(xi)):
                st["n"] = 0
                out[i, ch] = out[i - 1, ch] if i else np.nan
                continue
            scale = 2.0 if ci < 1.0 else 1.0
            jr, mr = j * scale, m * scale
            f_prev, b_prev = st["f"], st["b"]
            if st["n"] == 0:
                f, b = xi, 0.0
            else:
                if st["n"] == 1:
                    f = (xi + st["x"]) / 2.0
                else:
                    d = abs(xi - f_prev)
                    xj = xi * d / jr + f_prev * (1.0 - d / jr) if d <= jr else xi
                    f = (1.0 - s) * xj + s * (f_prev + b_prev * dt)
                b = c * (f - f_prev) / dt + (1.0 - c) * b_prev
            pred = f + p * dt * b
            if abs(pred - xi) > mr:
                pred = xi + (pred - xi) * mr / abs(pred - xi)
            st.update(n=min(st["n"] + 1, 2), x=xi, f=f, b=b)
            out[i, ch] = pred
    return out


@pytest.mark.parametrize(
    "params",
    [
        {
            "smoothing": 0.5,
            "correction": 0.5,
            "prediction": 0.5,
            "jitter_radius": 2.0,
            "max_deviation_radius": 1.5,
        },
        {
            "smoothing": 0.7,
            "correction": 0.3,
            "prediction": 1.0,
            "jitter_radius": 0.5,
            "max_deviation_radius": 4.0,
        },
        {
            "smoothing": 0.2,
            "correction": 0.9,
            "prediction": 0.0,
            "jitter_radius": 5.0,
            "max_deviation_radius": 0.8,
        },
    ],
)
def test_every_frame_equals_the_plain_reference(params: dict[str, float]) -> None:
    """Three channels, variable dt with a repeated and a backward timestamp, inferred samples (0.5) and
    untracked ones (restarts, some of them long): every output as the docstring's equations give it, through
    the general and the steady paths."""
    rng = np.random.default_rng(21)
    n_t = 150
    t = np.cumsum(rng.uniform(0.02, 0.05, n_t))
    t[60] = t[59]
    t[61] = t[59] - 0.01
    x = 20.0 * np.sin(t[:, None] * np.array([1.0, 2.3, 0.7])) + rng.normal(0.0, 1.0, (n_t, 3))
    conf = np.ones((n_t, 3))
    conf[rng.random((n_t, 3)) < 0.15] = 0.5
    lost = rng.random((n_t, 3)) < 0.05
    lost[:6, 2] = True
    lost[100:110, 1] = True
    conf[lost] = 0.0
    x[lost[:, 0], 0] = np.nan
    f = HoltFilter(**params)
    got = np.array([f.step(float(t[i]), x[i], conf[i]) for i in range(n_t)])
    want = _reference_holt(t, x, conf, params["smoothing"], params["correction"], params["prediction"],
                           params["jitter_radius"], params["max_deviation_radius"])  # fmt: skip
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert np.allclose(got, want, rtol=1e-12, atol=1e-9, equal_nan=True)


def test_parameter_bounds_and_messages() -> None:
    for bad in ({"smoothing": 1.01}, {"smoothing": -0.01}, {"correction": 1.5}, {"correction": -0.5}):
        with pytest.raises(ValueError, match=r"^smoothing and correction must be in \[0, 1\]$"):
            HoltFilter(**bad)
    for bad in ({"prediction": -1.0}, {"jitter_radius": -0.1}, {"max_deviation_radius": -2.0}):
        with pytest.raises(ValueError, match=r"^prediction and the radii must be >= 0$"):
            HoltFilter(**bad)
    edge = HoltParams(0.0, 1.0, 0.0, 0.0, 0.0)  # every bound itself is legal
    assert (edge.smoothing, edge.correction) == (0.0, 1.0)
    with pytest.raises(ValueError, match=r"^unknown Holt preset 'extreme'; known: default, some, moderate, heavy"):
        HoltFilter(preset="extreme")
    with pytest.raises(ValueError, match=r"^lever_arm must be > 0 metres$"):
        HoltFilter(lever_arm=0.0)


def test_angle_radii_are_the_presets_metres_at_the_lever_arm() -> None:
    """Default lever arm 0.30 m: the default preset's 0.05 m jitter and 0.04 m deviation radii in degrees, its
    other parameters as published; explicit radii are degrees as given; the 0.1 mm floor scales the same way."""
    f = HoltFilter()
    got = (f.params.smoothing, f.params.correction, f.params.prediction)
    assert got == (0.5, 0.5, 0.5)
    assert f.params.jitter_radius == pytest.approx(math.degrees(0.05 / 0.30), rel=1e-12)
    assert f.params.max_deviation_radius == pytest.approx(math.degrees(0.04 / 0.30), rel=1e-12)
    g = HoltFilter("moderate", jitter_radius=3.0, max_deviation_radius=7.0, smoothing=0.9)
    assert g.params == HoltParams(0.9, 0.1, 0.5, 3.0, 7.0)
    floor = HoltFilter(jitter_radius=0.0, max_deviation_radius=100.0, smoothing=0.0, prediction=0.0)
    assert floor._core.jitter == pytest.approx(math.degrees(0.0001 / 0.30))


def test_position_smoother_along_one_axis_equals_the_angle_front_end_at_any_rate() -> None:
    """A joint moving along y only, at a varying frame rate, through the joint smoother with no arguments (the
    default preset, metres): exactly the angle front end given the same numbers, on that coordinate; the
    sequence keeps its timestamps, confidences and source."""
    rng = np.random.default_rng(5)
    n_t = 60
    t = np.cumsum(rng.uniform(0.02, 0.06, n_t))
    y = 0.2 + np.cumsum(rng.normal(0.0, 0.03, n_t))
    pos = np.zeros((n_t, len(KINECT_V1), 3)) + np.array([0.1, 0.0, 2.0])
    pos[:, 0, 1] = y
    seq = SkeletonSequence(t, pos, np.ones((n_t, len(KINECT_V1))), KINECT_V1, "one-axis")
    sm = HoltJointSmoother()
    assert sm.params == PRESETS["default"]
    out = sm.run(seq)
    assert out.source == "one-axis" and np.array_equal(out.timestamps, t)
    assert np.array_equal(out.confidence, seq.confidence)
    f = HoltFilter(jitter_radius=0.05, max_deviation_radius=0.04)
    via_angles = np.array([f.step(float(t[i]), y[i : i + 1], np.ones(1))[0] for i in range(n_t)])
    assert np.allclose(out.positions[:, 0, 1], via_angles, rtol=0, atol=1e-12)
    assert np.array_equal(out.positions[:, 0, [0, 2]], pos[:, 0, [0, 2]])
    stepped = HoltJointSmoother()
    first = stepped.step(seq[0])
    assert first.timestamp == t[0]

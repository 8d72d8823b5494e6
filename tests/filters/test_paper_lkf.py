"""The paper's LKF against hand-computed steps of its published equations (Sections 4 to 6)."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.angles import AngleSequence
from telearm.filters.paper_lkf import PaperLKF

W = 0.25 / (0.25 + 2.0)  # Err / (Err + ExpM) with Err = 0.25, ExpM = 2


def lkf(**kw) -> PaperLKF:
    params = {"minDetect": 27.5, "ExpM": 2.0, "Err": 0.25, "window": 2} | kw
    return PaperLKF(**params)


def feed(f: PaperLKF, ms: list[float]) -> list[float]:
    return [float(f.step(i / 30, np.array([m]), np.array([1.0]))[0]) for i, m in enumerate(ms)]


def test_three_steps_by_hand() -> None:
    out = feed(lkf(), [40.0, 40.0, 20.0])
    # Frame 0: the expectation starts at the measurement.
    assert out[0] == pytest.approx(40.0)
    # Frame 1: 40 > minDetect, so M = 42 (Section 4); R = (1-W)*40 + W*42 (Section 5);
    # DiffAlpha = R - 40, its moving average is itself, Exp = R + DiffAlpha (Section 6).
    r1 = (1 - W) * 40 + W * 42
    d1 = r1 - 40
    e1 = r1 + d1
    assert out[1] == pytest.approx(e1, abs=1e-12)
    # Frame 2: 20 < minDetect, so M = 18; R = (1-W)*e1 + W*18; DiffAlpha = R - r1 (negative);
    # the velocity is the mean of |d1| and |DiffAlpha| over window 2, applied in DiffAlpha's direction.
    r2 = (1 - W) * e1 + W * 18
    d2 = r2 - r1
    e2 = r2 - (abs(d1) + abs(d2)) / 2
    assert out[2] == pytest.approx(e2, abs=1e-12)


def test_blend_output_is_section_5_R() -> None:
    out = feed(lkf(output="blend"), [40.0, 40.0])
    assert out[1] == pytest.approx((1 - W) * 40 + W * 42)


def test_moving_average_forgets_beyond_its_window() -> None:
    f = lkf(window=1, ExpM=0.0, Err=1.0)  # W = 1: R = M exactly, so DiffAlpha is the measured change
    out = feed(f, [40.0, 50.0, 51.0])
    assert out[1] == pytest.approx(60.0)  # 50 + 10
    assert out[2] == pytest.approx(52.0)  # 51 + 1: only the last change counts with window 1


def test_bias_step_direction_around_min_detect() -> None:
    # With W = 1 the output shows M after Section 4 plus the velocity term; hold M still to read the bias.
    f = lkf(ExpM=3.0, Err=1e12, window=1)
    above = feed(f, [40.0, 40.0])[1]
    f.reset()
    below = feed(f, [10.0, 10.0])[1]
    assert above == pytest.approx(40.0 + 3.0 + 3.0, rel=1e-9)  # M + ExpM, then velocity +3
    assert below == pytest.approx(10.0 - 3.0 - 3.0, rel=1e-9)


def test_equal_to_min_detect_is_not_biased() -> None:
    f = lkf(ExpM=3.0, Err=1e12, window=1)
    assert feed(f, [27.5, 27.5])[1] == pytest.approx(27.5)


def test_channels_are_independent() -> None:
    rng = np.random.default_rng(3)
    data = rng.uniform(0, 180, size=(50, 3))
    seq = AngleSequence(np.arange(50) / 30, data, np.ones_like(data), ("a", "b", "c"))
    together = lkf().run(seq).values
    for k in range(3):
        alone = feed(lkf(), list(data[:, k]))
        np.testing.assert_allclose(together[:, k], alone, atol=1e-12)


def test_missing_samples_are_not_ingested() -> None:
    f = lkf()
    a = f.step(0.0, np.array([40.0, 40.0]), np.array([1.0, 1.0]))
    b = f.step(0.033, np.array([np.nan, 60.0]), np.array([0.0, 1.0]))
    assert b[0] == a[0]  # held
    assert b[1] != a[1]
    assert np.all(np.isfinite(b))
    # A channel never measured stays NaN rather than inventing a value.
    g = lkf()
    out = g.step(0.0, np.array([np.nan]), np.array([0.0]))
    assert np.isnan(out[0])


def test_smooths_noise_on_a_constant() -> None:
    rng = np.random.default_rng(0)
    noisy = 90 + rng.normal(0, 5, 600)
    out = np.array(feed(PaperLKF(), list(noisy)))
    assert np.std(out[100:]) < 0.5 * np.std(noisy[100:])


def test_validates_with_messages_that_name_the_parameter() -> None:
    for bad in ({"Err": 0.0}, {"ExpM": -0.1}):
        with pytest.raises(ValueError, match=r"^ExpM must be >= 0 and Err > 0$"):
            PaperLKF(**bad)
    with pytest.raises(ValueError, match=r"^window must be at least 1$"):
        PaperLKF(window=0)
    with pytest.raises(
        ValueError, match=r"^output must be 'predicted' \(Section 7\) or 'blend' \(Section 5's R\)$"
    ):
        PaperLKF(output="servo")
    assert PaperLKF(ExpM=0.0, window=1).W == 1.0  # the bounds are ">= 0" and ">= 1"


def test_defaults_are_the_documented_calibration() -> None:
    """docs/paper.md, "Evaluation readings": ExpM 4.0, Err 0.25, window 80; minDetect 27.5 (the paper's 25-30)."""
    f = PaperLKF()
    assert (f.minDetect, f.ExpM, f.Err, f.window, f.output) == (27.5, 4.0, 0.25, 80, "predicted")

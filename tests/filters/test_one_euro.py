"""One Euro filter: the authors' conformance file, and agreement with the PyPI reference package."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from telearm.filters import make_filter
from telearm.filters.one_euro import OneEuroFilter

DATA = Path(__file__).parent / "data" / "one_euro" / "groundTruth.csv"


def _load() -> np.ndarray:
    return np.genfromtxt(DATA, delimiter=",", names=True)


def _run(f: OneEuroFilter, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    one = np.ones(1)
    return np.array([f.step(float(ti), np.array([xi]), one)[0] for ti, xi in zip(t, x, strict=True)])


def test_conformance_every_row_within_0_001() -> None:
    d = _load()
    assert len(d) == 1200
    out = _run(OneEuroFilter(min_cutoff=1.0, beta=0.1, d_cutoff=1.0), d["timestamp"], d["noisy"])
    err = np.abs(out - d["filtered"])
    assert np.all(err <= 0.001), f"worst row {int(err.argmax())}: {err.max():.6f}"


def test_raw_derivative_variant_would_fail_conformance() -> None:
    """The 2012 listing's derivative (against the previous *raw* value) does not reproduce the file, so the
    conformance test tells the two variants apart."""
    d = _load()
    xh = dxh = xr = tp = 0.0
    out = []
    for i, (t, x) in enumerate(zip(d["timestamp"], d["noisy"], strict=True)):
        if i == 0:
            xh, dxh, xr, tp = x, 0.0, x, t
        else:
            rate = 1.0 / (t - tp)
            tp = t
            a_d = 1.0 / (1.0 + rate / (2 * math.pi * 1.0))
            dxh += a_d * ((x - xr) * rate - dxh)
            xr = x
            a = 1.0 / (1.0 + rate / (2 * math.pi * (1.0 + 0.1 * abs(dxh))))
            xh += a * (x - xh)
        out.append(xh)
    assert np.abs(np.array(out) - d["filtered"]).max() > 0.01


def _pypi():  # type: ignore[no-untyped-def]
    return pytest.importorskip("OneEuroFilter").OneEuroFilter


def test_agrees_with_pypi_package_where_algorithms_coincide() -> None:
    """PyPI OneEuroFilter 0.2.1 also differentiates against the previous filtered value. With timestamps
    that are all non-zero the two are the same algorithm: agreement to rounding."""
    ref_cls = _pypi()
    d = _load()
    t = d["timestamp"] + 1.0
    ref = ref_cls(120.0, 1.0, 0.1, 1.0)
    theirs = np.array([ref(x, ti) for ti, x in zip(t, d["noisy"], strict=True)])
    ours = _run(OneEuroFilter(1.0, 0.1, 1.0), t, d["noisy"])
    assert np.abs(ours - theirs).max() < 1e-12


@pytest.mark.parametrize(("min_cutoff", "beta", "d_cutoff"), [(1.0, 0.1, 4.0), (2.0, 0.5, 0.3)])
def test_agrees_with_pypi_package_when_d_cutoff_differs_from_min_cutoff(
    min_cutoff: float, beta: float, d_cutoff: float
) -> None:
    """The derivative is smoothed at ``d_cutoff`` and the value at ``min_cutoff + beta |dx|``: with the two
    cutoffs apart (above and below), the same outputs as PyPI OneEuroFilter to rounding, and visibly not those
    of the same filter with ``d_cutoff = min_cutoff`` (so the comparison tells the two apart)."""
    ref_cls = _pypi()
    d = _load()
    t = d["timestamp"] + 1.0
    ref = ref_cls(120.0, min_cutoff, beta, d_cutoff)
    theirs = np.array([ref(x, ti) for ti, x in zip(t, d["noisy"], strict=True)])
    ours = _run(OneEuroFilter(min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff), t, d["noisy"])
    assert np.abs(ours - theirs).max() < 1e-12
    same_cutoffs = _run(OneEuroFilter(min_cutoff=min_cutoff, beta=beta, d_cutoff=min_cutoff), t, d["noisy"])
    assert np.abs(same_cutoffs - theirs).max() > 1e-3


def test_masked_path_smooths_the_derivative_at_d_cutoff() -> None:
    """Two channels, one with gaps (so most frames take the masked path): each equals the PyPI filter run on
    its own measured samples, with min_cutoff != d_cutoff."""
    ref_cls = _pypi()
    d = _load()
    t = d["timestamp"][:300] + 1.0
    x = np.stack([d["noisy"][:300], d["noisy"][300:600]], axis=1)
    keep = np.ones_like(x, dtype=bool)
    keep[::7, 1] = False
    f = OneEuroFilter(min_cutoff=1.0, beta=0.2, d_cutoff=5.0)
    rows = zip(t, np.where(keep, x, np.nan), keep.astype(float), strict=True)
    ours = np.array([f.step(float(ti), xi, ci) for ti, xi, ci in rows])
    for j in range(2):
        ref = ref_cls(120.0, 1.0, 0.2, 5.0)
        theirs = np.array([ref(xi, ti) for ti, xi in zip(t[keep[:, j]], x[keep[:, j], j], strict=True)])
        assert np.abs(ours[keep[:, j], j] - theirs).max() < 1e-12


def test_pypi_package_ignores_a_zero_first_timestamp() -> None:
    """The one difference: PyPI tests ``if self.__lasttime and timestamp``, so a first timestamp of 0.0 is
    taken as "no timestamp" and its second step uses the constructor's ``freq`` instead of 1/dt. Given
    ``freq`` = the file's true first rate, the outputs coincide again; given 120 Hz they differ slightly."""
    ref_cls = _pypi()
    d = _load()
    ours = _run(OneEuroFilter(1.0, 0.1, 1.0), d["timestamp"], d["noisy"])
    first_rate = 1.0 / (d["timestamp"][1] - d["timestamp"][0])
    exact = ref_cls(first_rate, 1.0, 0.1, 1.0)
    nominal = ref_cls(120.0, 1.0, 0.1, 1.0)
    with_exact = np.array([exact(x, t) for t, x in zip(d["timestamp"], d["noisy"], strict=True)])
    with_nominal = np.array([nominal(x, t) for t, x in zip(d["timestamp"], d["noisy"], strict=True)])
    assert np.abs(ours - with_exact).max() < 1e-12
    diff = np.abs(ours - with_nominal).max()
    assert 0.0 < diff < 1e-6


def test_missing_samples_are_not_ingested_and_gap_lengthens_dt() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(60) / 30.0
    x = np.cumsum(rng.normal(0, 1, 60))
    keep = np.ones(60, dtype=bool)
    keep[[10, 11, 12, 40]] = False
    f = OneEuroFilter(1.0, 0.05, 1.0)
    full = []
    for ti, xi, k in zip(t, x, keep, strict=True):
        v = np.array([xi if k else np.nan])
        full.append(f.step(float(ti), v, np.array([1.0 if k else 0.0]))[0])
    full_arr = np.array(full)
    # Same as running on the kept samples only, holding the last value across the gaps.
    kept = _run(OneEuroFilter(1.0, 0.05, 1.0), t[keep], x[keep])
    assert np.allclose(full_arr[keep], kept, rtol=0, atol=1e-12)
    assert full_arr[10] == full_arr[9] == full_arr[12]
    assert np.isfinite(full_arr).all()


def test_nan_before_first_sample_then_never() -> None:
    f = make_filter("one-euro", min_cutoff=1.0, beta=0.1)
    out0 = f.step(0.0, np.array([np.nan, 5.0]), np.array([0.0, 1.0]))
    assert np.isnan(out0[0]) and out0[1] == 5.0
    out1 = f.step(0.1, np.array([2.0, np.nan]), np.array([1.0, 0.0]))
    assert out1[0] == 2.0 and out1[1] == 5.0


def test_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError):
        OneEuroFilter(min_cutoff=0.0)
    with pytest.raises(ValueError):
        OneEuroFilter(beta=-1.0)


def test_defaults_are_the_reference_implementations() -> None:
    """min_cutoff 1 Hz, beta 0, d_cutoff 1 Hz (PyPI OneEuroFilter's and the paper's), freq 30 Hz (Kinect)."""
    f = OneEuroFilter()
    assert (f.min_cutoff, f.beta, f.d_cutoff, f.freq) == (1.0, 0.0, 1.0, 30.0)


def test_each_bad_parameter_is_refused_by_name_and_the_bounds_are_exact() -> None:
    for bad in ({"min_cutoff": 0.0}, {"d_cutoff": 0.0}, {"freq": 0.0}, {"min_cutoff": -1.0, "freq": 5.0}):
        with pytest.raises(ValueError, match=r"^min_cutoff, d_cutoff and freq must be > 0$"):
            OneEuroFilter(**bad)
    with pytest.raises(ValueError, match=r"^beta must be >= 0$"):
        OneEuroFilter(beta=-0.01)
    # Small positive values are legal (the bounds are "> 0" and ">= 0", not ">= 1").
    f = OneEuroFilter(min_cutoff=0.5, beta=0.0, d_cutoff=0.5, freq=0.5)
    assert (f.min_cutoff, f.d_cutoff, f.freq) == (0.5, 0.5, 0.5)


def _scalar_one_euro(
    samples: list[tuple[float, float]], mc: float, beta: float, dc: float, freq: float
) -> list[float]:
    """The module docstring's equations for one channel, written out plainly: a step of zero length reuses the
    channel's last rate (``freq`` before it has one)."""
    out: list[float] = []
    xh = dxh = t_prev = 0.0
    rate = freq
    for i, (t, x) in enumerate(samples):
        if i == 0:
            xh, dxh, t_prev = x, 0.0, t
        else:
            if t > t_prev:
                rate = 1.0 / (t - t_prev)
            a_d = 1.0 / (1.0 + rate / (2 * math.pi * dc))
            dxh = a_d * (x - xh) * rate + (1 - a_d) * dxh
            fc = mc + beta * abs(dxh)
            a = 1.0 / (1.0 + rate / (2 * math.pi * fc))
            xh = a * x + (1 - a) * xh
            t_prev = t
        out.append(xh)
    return out


def test_a_repeated_timestamp_takes_the_sample_in_at_the_channels_last_rate() -> None:
    """Both channels at 0 and 0 again (no rate yet: ``freq``), then 0.1; channel 0 alone at 0.3 (the masked
    path), both at 0.3 (dt 0 on channel 0 only, so its rate is the one the masked step stored), both at 0.35
    twice, channel 0 alone at 0.5 twice (dt 0 on the masked path), both at 0.6."""
    times = [0.0, 0.0, 0.1, 0.3, 0.3, 0.35, 0.35, 0.5, 0.5, 0.6]
    x0 = [1.0, 3.0, 2.0, 6.0, 4.0, 9.0, 5.0, 7.0, 2.0, 3.0]
    x1 = [-2.0, -1.0, 0.5, np.nan, 3.0, -4.0, 2.0, np.nan, np.nan, 1.0]
    params = {"min_cutoff": 0.7, "beta": 0.3, "d_cutoff": 2.5, "freq": 12.0}
    f = OneEuroFilter(**params)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by a zero dt, even one thrown away
        rows = [
            f.step(t, np.array([a, b]), np.isfinite([a, b]).astype(float))
            for t, a, b in zip(times, x0, x1, strict=True)
        ]
    got = np.array(rows)
    p = (params["min_cutoff"], params["beta"], params["d_cutoff"], params["freq"])
    want0 = _scalar_one_euro(list(zip(times, x0, strict=True)), *p)
    kept1 = [(t, b) for t, b in zip(times, x1, strict=True) if np.isfinite(b)]
    want1 = _scalar_one_euro(kept1, *p)
    assert np.allclose(got[:, 0], want0, rtol=0, atol=1e-12)
    missing = ~np.isfinite(x1)
    assert np.allclose(got[~missing, 1], want1, rtol=0, atol=1e-12)
    assert got[3, 1] == got[2, 1] and got[7, 1] == got[8, 1] == got[6, 1]

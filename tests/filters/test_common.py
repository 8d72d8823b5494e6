"""What every registered filter must do, checked over every entry of ``FILTERS``.

Each filter runs with its defaults, and some with the parameters that switch on paths the defaults leave off.
The checks: NaN before a channel's first measurement and never after; channels independent; ``run`` starts
from a fresh state; a sample with confidence 0 is not taken in, whatever its value; only time differences
matter; unknown parameters are refused by name. Causality is checked by what a filter declares: a causal
filter's output up to a frame does not change with what comes later, and ``run`` equals stepping frame by
frame; an offline smoother (``causal = False``, the yardsticks ``rts`` and ``zero-phase``) has no ``step``
(live loops cannot use it), and its output does use the future, so the flag tells the truth.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest

from telearm.angles import AngleSequence
from telearm.filters import FILTERS, filter_class, make_filter

CASES: list[tuple[str, dict[str, Any]]] = [(name, {}) for name in FILTERS] + [
    ("one-euro", {"min_cutoff": 0.5, "beta": 0.05, "d_cutoff": 2.0}),
    ("kalman", {"model": "ca", "gate": 3.0, "adapt_window": 50, "lead": 0.05}),
    ("kalman", {"gate": 2.0, "gate_mode": "inflate"}),
    ("holt", {"preset": "heavy"}),
    ("paper-lkf", {"output": "blend"}),
    ("rts", {"model": "ca"}),
    ("telearm", {"model": "cv", "q": 40000.0, "r": 140.0, "lead": 0.05, "gate": 2.5}),
    ("telearm", {"gate": None, "steady_state": False, "fold_angles": False}),
]
IDS = [f"{name}{'-' + '-'.join(f'{k}={v}' for k, v in p.items()) if p else ''}" for name, p in CASES]


def _messy(seed: int, n_t: int = 300, k: int = 4) -> AngleSequence:
    """Variable dt, per-channel gaps of different lengths, inferred samples, one channel starting late; values
    around 0 on two channels, angles that cross 0 and 180 (folded as the VA folds them) on the others."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.02, 0.06, n_t))
    v = 40 * np.sin(t[:, None] * rng.uniform(0.5, 2.0, k)) + rng.normal(0, 2, (n_t, k))
    v[:, 2:] = 180.0 - np.abs(np.mod(90.0 + 3.0 * v[:, 2:], 360.0) - 180.0)
    c = rng.choice([1.0, 0.5], (n_t, k), p=[0.8, 0.2])
    lost = rng.random((n_t, k)) < 0.1
    lost[100:130, 0] = True
    lost[:20, 3] = True
    v[lost] = np.nan
    c[lost] = 0.0
    return AngleSequence(t, v, c, tuple(f"c{j}" for j in range(k)))


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_nan_before_a_channel_is_measured_and_never_after(name: str, params: dict[str, Any]) -> None:
    seq = _messy(0)
    out = make_filter(name, **params).run(seq).values
    for j in range(out.shape[1]):
        first = int(np.argmax(seq.confidence[:, j] > 0))
        assert np.isnan(out[:first, j]).all()
        assert np.isfinite(out[first:, j]).all(), (name, j)


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_multichannel_equals_per_channel(name: str, params: dict[str, Any]) -> None:
    seq = _messy(1)
    whole = make_filter(name, **params).run(seq).values
    for j, ch in enumerate(seq.channels):
        alone = make_filter(name, **params).run(seq.select((ch,))).values[:, 0]
        assert np.allclose(whole[:, j], alone, rtol=0, atol=1e-9, equal_nan=True), (name, ch)


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_run_starts_from_a_fresh_state(name: str, params: dict[str, Any]) -> None:
    """A filter that has already run on another recording gives what a new one gives."""
    seq = _messy(2)
    used = make_filter(name, **params)
    used.run(_messy(3))
    fresh = make_filter(name, **params).run(seq).values
    assert np.array_equal(used.run(seq).values, fresh, equal_nan=True)


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_confidence_zero_is_not_taken_in(name: str, params: dict[str, Any]) -> None:
    """Wild values flagged with confidence 0 give exactly what NaNs there give."""
    seq = _messy(4)
    wild = seq.values.copy()
    lost = seq.confidence == 0
    wild[lost] = np.random.default_rng(4).uniform(-1e4, 1e4, int(lost.sum()))
    a = make_filter(name, **params).run(seq).values
    b = make_filter(name, **params).run(AngleSequence(seq.timestamps, wild, seq.confidence, seq.channels)).values
    assert np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_only_time_differences_matter(name: str, params: dict[str, Any]) -> None:
    """The same recording starting 1000 s later gives the same output (to the rounding of the shifted
    timestamps)."""
    seq = _messy(5)
    a = make_filter(name, **params).run(seq).values
    later = AngleSequence(seq.timestamps + 1000.0, seq.values, seq.confidence, seq.channels)
    b = make_filter(name, **params).run(later).values
    assert np.allclose(a, b, rtol=0, atol=1e-6, equal_nan=True)


@pytest.mark.parametrize("name", FILTERS)
def test_unknown_parameters_are_refused_by_name(name: str) -> None:
    with pytest.raises(ValueError, match=f"filter '{name}' has no parameter 'bogus'"):
        make_filter(name, bogus=1)


@pytest.mark.parametrize(("name", "params"), CASES, ids=IDS)
def test_causal_filters_do_not_see_the_future(name: str, params: dict[str, Any]) -> None:
    """Causal: the output up to frame i is the same whatever follows, and ``run`` is stepping frame by frame.
    Offline: ``step`` raises (so no live loop can use the filter) and changing the future changes the past's
    output (so ``causal = False`` is true)."""
    seq = _messy(6)
    f = make_filter(name, **params)
    assert f.name == name and filter_class(name).causal == f.causal
    whole = f.run(seq).values
    cut = 150
    future = seq.values.copy()
    future[cut:] = np.where(np.isnan(future[cut:]), np.nan, 180.0 - future[cut:])
    changed = make_filter(name, **params).run(AngleSequence(seq.timestamps, future, seq.confidence, seq.channels))
    if f.causal:
        assert np.array_equal(changed.values[:cut], whole[:cut], equal_nan=True)
        g = make_filter(name, **params)
        stepped = np.array([g.step(float(t), v, c) for t, v, c in zip(seq.timestamps, seq.values, seq.confidence,
                                                                        strict=True)])  # fmt: skip
        assert np.array_equal(stepped, whole, equal_nan=True)
        h = make_filter(name, **params)  # a recording taken in chunks (telearm angles): the same values
        cuts = [0, 37, 110, 111, 250, len(seq)]
        pieces = [AngleSequence(seq.timestamps[a:b], seq.values[a:b], seq.confidence[a:b], seq.channels)
                  for a, b in itertools.pairwise(cuts)]  # fmt: skip
        parts = [h.run(p, fresh=k == 0).values for k, p in enumerate(pieces)]
        assert np.array_equal(np.concatenate(parts), whole, equal_nan=True)
    else:
        assert not np.allclose(changed.values[cut - 10 : cut], whole[cut - 10 : cut], equal_nan=True)
        with pytest.raises(TypeError, match="offline smoother"):
            f.step(0.0, seq.values[0], seq.confidence[0])

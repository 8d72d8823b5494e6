"""While the default filter adapts its noise, a frame with every channel confident still takes the short path."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.filters.fold_kalman import FoldKalman


def test_an_adapting_filter_takes_the_unmasked_path_on_confident_frames(monkeypatch: pytest.MonkeyPatch) -> None:
    """Module docstring, *Cost*, with ``adapt_frames``: R is recomputed every frame, but a frame with every
    channel measured and confident is still the fixed sequence; only a missing or new channel takes the masked
    update."""
    rng = np.random.default_rng(4)
    n, k = 60, 5
    t = np.arange(n) / 30.0
    z = 90.0 + 20.0 * np.sin(t[:, None] + np.arange(k)) + rng.normal(0.0, 1.0, (n, k))
    f = FoldKalman(adapt_frames=30)
    calls = [0]
    masked = f._update_masked

    def counted(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls[0] += 1
        return masked(*args, **kwargs)

    monkeypatch.setattr(f, "_update_masked", counted)
    for i in range(n):
        f.step(float(t[i]), z[i], np.ones(k))
    assert calls[0] == 1  # the first frame only: every channel starts there
    half = np.full(k, 0.5)  # inferred samples are still confident
    f.step(float(t[-1]) + 1 / 30, z[-1], half)
    assert calls[0] == 1
    f.step(float(t[-1]) + 2 / 30, z[-1], np.where(np.arange(k) == 2, 0.0, 1.0))
    assert calls[0] == 2

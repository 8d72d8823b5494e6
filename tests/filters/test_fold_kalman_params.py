"""The default filter's parameter edges and messages, and its short path while it adapts its noise."""

from __future__ import annotations

import re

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


def test_the_edges_of_the_parameters_load() -> None:
    FoldKalman(max_gap=0.0)  # hold at once
    FoldKalman(adapt_frames=1, adapt_bounds=(1.0, 1.0))  # adapting with no room is still adapting


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"gate_reset": 0}, "gate_reset must be >= 1, max_gap >= 0 and p0_rate > 0"),
        ({"max_gap": -0.1}, "gate_reset must be >= 1, max_gap >= 0 and p0_rate > 0"),
        ({"p0_rate": 0.0}, "gate_reset must be >= 1, max_gap >= 0 and p0_rate > 0"),
        ({"adapt_frames": -1}, "adapt_frames must be >= 0 (0: r fixed)"),
        ({"lead": 0.1}, "lead needs model='cv': a constant-position model has no rate to extrapolate (CV's q is "
                        "in deg^2/s^3, not deg^2/s: give q and r for it too, e.g. q=40000, r=140)"),
    ],
)  # fmt: skip
def test_what_the_parameter_errors_say(params: dict[str, object], message: str) -> None:
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        FoldKalman(**params)  # type: ignore[arg-type]


def test_one_frame_of_memory_adapts() -> None:
    """adapt_frames = 1 is adapting (the smallest memory): the estimate leaves r on noisy data."""
    rng = np.random.default_rng(6)
    f = FoldKalman(r=10.0, adapt_frames=1)
    for i in range(30):
        f.step(i / 30.0, 90.0 + rng.normal(0.0, 10.0, 3), np.ones(3))
    assert not np.allclose(f.r_estimate, 10.0)

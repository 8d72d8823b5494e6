"""A plain reference for ``telearm.filters.kalman.KalmanFilter``, for the tests to compare against.

Written from that module's docstring and its stated rules, one channel and one frame at a time: small
per-channel matrices built afresh each step (no stacked matmul, no cached transition, no fast path). A frame at
time ``t``:

1. If ``t`` is later than the latest frame so far, predict every channel by ``dt = t - t_latest``:
   ``x = F x``, ``P = F P F' + Q`` (F, Q of the docstring). An earlier or equal ``t`` predicts nothing.
2. Per channel, a measurement ``z`` counts only if ``confidence > 0`` and ``z`` is finite; ``R = r_c /
   confidence`` with ``r_c`` the channel's current base r (``r``, or its adapted value).
   * first measurement: ``x = (z, 0, 0)``, ``P = diag(R, p0_rate, p0_accel)``;
   * otherwise ``y = z - x0``, ``S = P00 + R``. With a gate and ``y^2 / S > gate^2``: in ``"reject"`` mode the
     sample is not taken in, and the channel's run of gated samples grows; at ``gate_reset`` the channel
     starts again at ``z`` (as a first measurement) and its run is 0; in ``"inflate"`` mode ``S = y^2 /
     gate^2`` and the update goes ahead. In ``"reject"`` mode any other frame (a sample within the gate, or
     none at all) sets the run to 0.
   * with ``adapt_window = N``, each sample taken in adds ``confidence (y^2 - P00)`` (``P00`` before the
     update) to the channel's last-N list; once the list holds ``min(N, 10)`` values, ``r_c`` becomes their
     mean, floored at ``r_min``, from the next frame on;
   * the update: ``K = P[:, 0] / S``, ``x += K y``, ``P -= K P[0, :]``.
3. Output ``x0 + lead x1 (+ lead^2 / 2 x2)``, NaN before a channel's first measurement.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np


def transition(model: str, dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    if model == "cv":
        f = np.array([[1.0, dt], [0.0, 1.0]])
        qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    else:
        f = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        qm = q * np.array(
            [[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2], [dt**3 / 6, dt**2 / 2, dt]]
        )
    return f, qm


@dataclass
class _Channel:
    n: int
    seen: bool = False
    x: np.ndarray = field(init=False)
    p: np.ndarray = field(init=False)
    r: float = 0.0
    gated_run: int = 0
    samples: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.x = np.zeros(self.n)
        self.p = np.zeros((self.n, self.n))


class ReferenceKalman:
    def __init__(
        self,
        model: str = "cv",
        q: float = 5000.0,
        r: float = 4.0,
        gate: float | None = None,
        gate_mode: str = "reject",
        gate_reset: int = 5,
        adapt_window: int = 0,
        r_min: float = 1e-3,
        lead: float = 0.0,
        p0_rate: float = 1.0e4,
        p0_accel: float = 1.0e6,
    ) -> None:
        self.model, self.q, self.r, self.gate, self.gate_mode = model, q, r, gate, gate_mode
        self.gate_reset, self.adapt_window, self.r_min, self.lead = gate_reset, adapt_window, r_min, lead
        self.p0 = [p0_rate, p0_accel]
        self.n = 2 if model == "cv" else 3
        self.channels: list[_Channel] = []
        self.t_latest: float | None = None
        #: how often each path ran: tests check that their streams take every path they mean to test
        self.counts: Counter[str] = Counter()

    def _start(self, ch: _Channel, z: float, c: float) -> None:
        ch.seen = True
        ch.x = np.zeros(self.n)
        ch.x[0] = z
        ch.p = np.diag([ch.r / c, *self.p0[: self.n - 1]])
        self.counts["start"] += 1

    def _measure(self, ch: _Channel, z: float, c: float) -> None:
        if not ch.seen:
            self._start(ch, z, c)
            return
        y = z - ch.x[0]
        p00 = ch.p[0, 0]
        s = p00 + ch.r / c
        if self.gate is not None and y * y / s > self.gate**2:
            if self.gate_mode == "reject":
                ch.gated_run += 1
                self.counts["rejected"] += 1
                if ch.gated_run >= self.gate_reset:
                    ch.gated_run = 0
                    self.counts["restart"] += 1
                    self._start(ch, z, c)
                return
            s = y * y / self.gate**2
            self.counts["inflated"] += 1
        elif self.gate is not None and self.gate_mode == "reject":
            ch.gated_run = 0
        if self.adapt_window:
            ch.samples = [*ch.samples, c * (y * y - p00)][-self.adapt_window :]
            if len(ch.samples) >= min(self.adapt_window, 10):
                ch.r = max(sum(ch.samples) / len(ch.samples), self.r_min)
                self.counts["adapted"] += 1
        gain = ch.p[:, 0] / s
        ch.x = ch.x + gain * y
        ch.p = ch.p - np.outer(gain, ch.p[0, :])

    def step(self, t: float, values: list[float], confidence: list[float]) -> list[float]:
        if not self.channels:
            self.channels = [_Channel(self.n, r=self.r) for _ in values]
        if self.t_latest is None:
            self.t_latest = t
        elif t > self.t_latest:
            f, qm = transition(self.model, t - self.t_latest, self.q)
            for ch in self.channels:
                ch.x = f @ ch.x
                ch.p = f @ ch.p @ f.T + qm
            self.t_latest = t
        out = []
        for ch, z, c in zip(self.channels, values, confidence, strict=True):
            if c > 0 and math.isfinite(z):
                self._measure(ch, z, c)
            elif self.gate is not None and self.gate_mode == "reject":
                ch.gated_run = 0
            if not ch.seen:
                out.append(math.nan)
                continue
            row = [1.0, self.lead, self.lead * self.lead / 2.0][: self.n]
            out.append(float(np.dot(row, ch.x)))
        return out


def reference_run(
    t: np.ndarray, values: np.ndarray, confidence: np.ndarray, **params: object
) -> tuple[np.ndarray, Counter[str]]:
    """The reference over a whole (T, K) stream from a fresh state, and how often it took each path."""
    f = ReferenceKalman(**params)  # type: ignore[arg-type]
    rows = [f.step(float(t[i]), values[i].tolist(), confidence[i].tolist()) for i in range(len(t))]
    return np.array(rows, dtype=np.float64), f.counts

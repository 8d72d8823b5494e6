"""A plain reference for ``telearm.filters.fold_kalman.FoldKalman``, for the tests to compare against.

Written from the equations in that module's docstring, one channel and one frame at a time, in plain Python
floats: no buffers, no stacked matmul, no fast path and no frozen steady-state gain. Each channel keeps the
unfolded angle ``theta``, its ``rate`` (0 in the constant-position model) and the covariance ``p00, p01,
p11``. A frame at time ``t``:

1. Predict every channel, if ``t`` is later than the last frame (``dt = t - t_last``):
   CV ``theta += dt rate``, ``P = F P F' + Q`` with ``F = [[1, dt], [0, 1]]`` and
   ``Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]]``; CP ``p00 += q dt``.
2. Per channel, a measurement ``m`` is taken in only if ``confidence > 0`` and ``m`` is finite, with
   ``R = r / confidence``:
   * first measurement: start there, ``theta = m``, ``rate = 0``, ``p00 = R``, ``p01 = 0``,
     ``p11 = p0_rate`` (CV) or 0 (CP);
   * otherwise the innovation ``y = s (m - fp)`` (``pm = theta mod 360``, ``fp = 180 - |pm - 180|``,
     ``s = +1`` if ``pm <= 180`` else -1; without the fold ``y = m - theta``), ``S = p00 + R``. If
     ``y^2 / S > gate^2`` the sample is gated: ``S = y^2 / gate^2`` (it sits on the gate), and the channel's
     count of consecutive gated samples goes up; at ``gate_reset`` the channel starts again at ``m`` (as
     above) and is updated with ``y = 0``, ``S = p00 + R``. A sample within the gate sets the count to 0.
   * the update: ``K = (p00, p01) / S``, ``theta += K0 y``, ``rate += K1 y``, ``p00 -= K0 p00``,
     ``p01 -= K0 p01``, ``p11 -= K1 p01`` (the old ``p01``).
   * with ``adapt_frames`` N > 0 each channel has its own ``r`` (``r`` at the first frame, kept through
     restarts): before the gate test, ``r += c (min(y^2, gate^2 S) / kappa - S) / N`` with the ``S`` above
     (the square is not clipped without a gate), then ``r`` is clipped to ``[lo r0, hi r0]``; ``kappa`` is
     ``E[min(z^2, gate^2)]`` of a unit normal z (1 without a gate).
   A channel with no measurement keeps its prediction and its gated count; once its last measurement is
   more than ``max_gap`` seconds old, ``rate = 0`` and ``p01 = 0`` (it holds).
3. Output ``fold(theta + lead rate)`` (``theta + lead rate`` without the fold), NaN before the first
   measurement.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np


def fold(theta: float) -> float:
    return 180.0 - abs(theta % 360.0 - 180.0)


@dataclass
class _Channel:
    seen: bool = False
    theta: float = 0.0
    rate: float = 0.0
    p00: float = 0.0
    p01: float = 0.0
    p11: float = 0.0
    gated_run: int = 0
    last_measured: float = -math.inf
    r: float = math.nan


class ReferenceFoldKalman:
    def __init__(
        self,
        q: float = 14000.0,
        r: float = 860.0,
        model: str = "cp",
        gate: float | None = 2.2,
        gate_reset: int = 4,
        lead: float = 0.0,
        fold_angles: bool = True,
        max_gap: float = 0.5,
        p0_rate: float = 1.0e4,
        adapt_frames: int = 0,
        adapt_bounds: tuple[float, float] = (1e-4, 100.0),
    ) -> None:
        self.q, self.r, self.model, self.gate, self.gate_reset = q, r, model, gate, gate_reset
        self.lead, self.fold_angles, self.max_gap, self.p0_rate = lead, fold_angles, max_gap, p0_rate
        self.adapt_frames, self.adapt_bounds = adapt_frames, adapt_bounds
        if gate is None:
            self.kappa = 1.0
        else:  # E[z^2; |z| < g] + g^2 P(|z| > g), by parts
            tail = math.erfc(gate / math.sqrt(2.0))
            self.kappa = 1.0 - tail - 2.0 * gate * math.exp(-gate * gate / 2.0) / math.sqrt(2.0 * math.pi)
            self.kappa += gate * gate * tail
        self.channels: list[_Channel] = []
        self.t_last: float | None = None
        #: how often each path ran ("start", "gated", "restart", "hold"): tests check their streams take them all
        self.counts: Counter[str] = Counter()

    def _predict(self, ch: _Channel, dt: float) -> None:
        q = self.q
        if self.model == "cp":
            ch.p00 += q * dt
            return
        ch.theta += dt * ch.rate
        p00 = ch.p00 + 2.0 * dt * ch.p01 + dt * dt * ch.p11 + q * dt**3 / 3.0
        p01 = ch.p01 + dt * ch.p11 + q * dt * dt / 2.0
        p11 = ch.p11 + q * dt
        ch.p00, ch.p01, ch.p11 = p00, p01, p11

    def _start(self, ch: _Channel, m: float, big_r: float) -> None:
        ch.seen = True
        ch.theta, ch.rate = m, 0.0
        ch.p00, ch.p01 = big_r, 0.0
        ch.p11 = self.p0_rate if self.model == "cv" else 0.0
        ch.gated_run = 0
        self.counts["start"] += 1

    def _innovation(self, ch: _Channel, m: float) -> float:
        if not self.fold_angles:
            return m - ch.theta
        pm = ch.theta % 360.0
        fp = 180.0 - abs(pm - 180.0)
        s = 1.0 if pm <= 180.0 else -1.0
        return s * (m - fp)

    def _update(self, ch: _Channel, y: float, s: float) -> None:
        k0, k1 = ch.p00 / s, ch.p01 / s
        ch.theta += k0 * y
        ch.rate += k1 * y
        ch.p00, ch.p01, ch.p11 = ch.p00 - k0 * ch.p00, ch.p01 - k0 * ch.p01, ch.p11 - k1 * ch.p01

    def _measure(self, ch: _Channel, m: float, c: float) -> None:
        if math.isnan(ch.r):
            ch.r = self.r
        big_r = ch.r / c
        if not ch.seen:
            self._start(ch, m, big_r)
            return
        y = self._innovation(ch, m)
        s = ch.p00 + big_r
        if self.adapt_frames > 0:
            yy = y * y if self.gate is None else min(y * y, self.gate**2 * s)
            ch.r += c * (yy / self.kappa - s) / self.adapt_frames
            ch.r = min(max(ch.r, self.adapt_bounds[0] * self.r), self.adapt_bounds[1] * self.r)
        if self.gate is not None and y * y / s > self.gate**2:
            ch.gated_run += 1
            self.counts["gated"] += 1
            if ch.gated_run >= self.gate_reset:
                self.counts["restart"] += 1
                big_r = ch.r / c  # the noise estimate of this frame, adapted already
                self._start(ch, m, big_r)
                y, s = 0.0, ch.p00 + big_r
            else:
                s = y * y / self.gate**2
        else:
            ch.gated_run = 0
        self._update(ch, y, s)

    def step(self, t: float, values: list[float], confidence: list[float]) -> list[float]:
        if not self.channels:
            self.channels = [_Channel() for _ in values]
        if self.t_last is None:
            self.t_last = t
        elif t > self.t_last:
            for ch in self.channels:
                self._predict(ch, t - self.t_last)
            self.t_last = t
        out = []
        for ch, m, c in zip(self.channels, values, confidence, strict=True):
            if c > 0 and math.isfinite(m):
                ch.last_measured = t
                self._measure(ch, m, c)
            elif ch.seen and t - ch.last_measured > self.max_gap:
                ch.rate, ch.p01 = 0.0, 0.0
                self.counts["hold"] += 1
            if not ch.seen:
                out.append(math.nan)
                continue
            a = ch.theta + self.lead * ch.rate
            out.append(fold(a) if self.fold_angles else a)
        return out


def reference_run(
    t: np.ndarray, values: np.ndarray, confidence: np.ndarray, **params: object
) -> tuple[np.ndarray, Counter[str]]:
    """The reference over a whole (T, K) stream from a fresh state, and how often it took each path."""
    f = ReferenceFoldKalman(**params)  # type: ignore[arg-type]
    rows = [f.step(float(t[i]), values[i].tolist(), confidence[i].tolist()) for i in range(len(t))]
    return np.array(rows, dtype=np.float64), f.counts

"""The default angle filter (``--filter telearm``): a fold-aware, confidence-weighted, outlier-robust Kalman
(constant position by default, constant velocity with a lead as an option).

Why each piece is there (how each was measured: docs/filters.md):

* **The fold.** The paper's VA returns unsigned angles in [0, 180] (Processing's ``angleBetween``), so an
  arm that sweeps through 0 or 180 reflects, and noise near those thresholds folds back into the range:
  the raw angle is biased inwards exactly where the paper's conclusion says noise peaks (VI). A filter on
  the folded values averages a folded (biased) distribution and turns every reversal at the fold into a
  sharp corner that a motion model must overshoot. We track the *unfolded* angle ``theta`` (a real number,
  fold(theta) is the VA's value) and reflect the measurement into theta's neighbourhood before the update:
  with ``pm = theta mod 360`` the folded prediction is ``fp = 180 - |pm - 180|`` and its local slope
  ``s = sign(180 - pm)``, so the innovation is ``y = s (m - fp)``. That picks, among every unfolding of m
  (``+-m + 360 k``), the one nearest to the prediction (shown in the tests). The output is
  ``fold(theta + lead * rate)``, always in [0, 180]. An arm that reverses at 180 and one that passes through
  it give the same output; the filter no longer needs to see a corner there.
* **Model.** Constant velocity per channel, continuous white-acceleration noise ``q`` (deg^2/s^3) discretised
  exactly for the step dt (Bar-Shalom, Li & Kirubarajan 2001, section 6.2.2), like ``kalman``: it tracks a
  ramp with no steady-state lag, which a low-pass (One Euro, the paper's LKF) cannot.
* **Or constant position** (``model="cp"``, the default): a random walk, ``theta' = theta``,
  ``P00' = P00 + q dt`` (``q`` in deg^2/s): a first-order smoother, with a ramp lag the CV model has not, and
  no overshoot (a convex blend of prediction and measurement). ``lead`` is refused there (no rate).
* **Confidence.** ``R = r / confidence``: an inferred sample (0.5) counts half; confidence 0 is not taken in.
* **Outliers** (``gate``, on by default; ``None`` turns it off). Kinect skeletons have gross errors (a joint
  snapping elsewhere). If the normalised innovation ``|y| / sqrt(S)`` exceeds ``gate`` the sample's R is
  inflated so that it sits exactly on the gate (a Huber-like bounded influence, cheaper and smoother than
  rejection). After ``gate_reset`` consecutive gated samples the channel restarts at the measurement: that
  was a real jump. The restart starts the channel as a first sample does (``theta = m``, no rate,
  ``P00 = R``) and then takes that sample in (innovation 0), so ``P00 = R / 2``.
* **Adaptive noise** (``adapt_frames`` N > 0; off by default). The measurement noise ``r`` is a property of
  the sensor (a quiet mocap, a Kinect, the paper's heavy noise preset differ by orders of magnitude), so
  each channel can estimate its own from its innovations: covariance matching with exponential forgetting
  (Sage & Husa 1969; Mehra 1970), ``r_i += c (min(y^2, gate^2 S) / kappa - S) / N`` with ``S`` the
  innovation's variance, bounded to ``[lo r, hi r]`` (``adapt_bounds``). At the right ``r`` the innovation's
  mean square is ``S``, so that is the fixed point. The squared innovation is clipped at the gate, so a
  gross error moves the estimate by a bounded step, and divided by ``kappa = E[min(z^2, gate^2)]`` of a unit
  normal, so the clipping leaves no bias on Gaussian noise. The estimate is the sensor's, not the motion's:
  a channel's restart keeps it; ``reset`` starts it again at ``r``. The gain then changes every frame, so
  the steady-state path is off.
* **Latency.** ``lead`` seconds of prediction (``theta + lead * rate``) cancel a known sensor delay (the
  Kinect v1 skeleton is about two frames late; our noise model's ``latency_frames``). The state is unchanged.
* **Missing data.** Predicted through for up to ``max_gap`` seconds, then the rate is zeroed so the output
  holds (a servo must not keep moving on a stale trend); a channel is NaN only before its first sample.

Cost: the state lives in a (2, K) mean and a (3, K) covariance (P00, P01, P11), stacked so that one matmul
predicts both. On a handful of channels numpy's per-call overhead is the cost, so the common frame (every
channel measured, gated or not) is a short fixed sequence of ufunc calls, the matmul included, on (K,) rows
into preallocated buffers (a call that allocates or broadcasts costs more), with no reductions, masks or
``np.where``; the gate's per-channel decisions and counters are plain Python over K floats (``_gate_test``,
``_gated``). The constant-position model skips what is zero there (the rate, P01 and P11: predict is
``P00 += q dt``, the update touches theta and P00 only). None of this changes the arithmetic, only where it
is done: tests/filters/reference_fold_kalman.py writes the same filter plainly, one channel at a time, and
the two agree to rounding.

**Steady state.** With a fixed frame interval and fixed confidences the covariance does not depend on the
data: the Riccati recursion converges to a fixed P and a fixed gain. Once P stops changing (relative change
at most ``STEADY_RTOL`` between two such frames) the filter keeps that gain and skips the covariance algebra
(a steady-state Kalman filter); any change of interval or confidence, a gated or missing sample, leaves it,
and the covariance continues from the converged value, so the output stays the full filter's up to the
covariance's last converging digits.
"""

from __future__ import annotations

import math

import numpy as np

from telearm.angles import AngleSequence
from telearm.filters.base import Filter, FloatArray

# The ufuncs of the hot path, bound once: a module global is a cheaper look-up than ``np.``'s attribute.
_add, _sub, _mul, _div = np.add, np.subtract, np.multiply, np.divide
_mod, _abs, _copysign, _matmul = np.mod, np.abs, np.copysign, np.matmul


def fold(theta: FloatArray) -> FloatArray:
    """The VA's unsigned angle of an unfolded angle: reflect at 0 and 180 (period 360)."""
    return 180.0 - _abs(_mod(theta, 360.0) - 180.0)


def clipped_unit_variance(gate: float | None) -> float:
    """``E[min(z^2, gate^2)]`` for a unit normal z (1 without a gate): what clipping at the gate leaves of a
    squared innovation's mean."""
    if gate is None:
        return 1.0
    g = float(gate)
    tail = math.erfc(g / math.sqrt(2.0))  # P(|z| > g)
    density = math.exp(-0.5 * g * g) / math.sqrt(2.0 * math.pi)
    return (1.0 - tail - 2.0 * g * density) + g * g * tail


class FoldKalman(Filter):
    """Fold-aware Kalman (CP or CV) over K angle channels (degrees, seconds); see the module docstring.

    Registered as ``telearm``, the project's default filter."""

    name = "telearm"
    #: Relative change of P between two plain frames below which the gain is frozen: small enough that the
    #: frozen gain is the full filter's to the last digits that matter (tests/filters/test_fold_kalman.py
    #: bounds the difference), large enough for P to settle again within a few frames after a gate.
    STEADY_RTOL = 1e-9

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
        steady_state: bool = True,
        adapt_frames: int = 0,
        adapt_bounds: tuple[float, float] = (1e-4, 100.0),
    ) -> None:
        """Defaults: ``model``, ``q``, ``r``, ``gate`` and ``gate_reset`` are the one parameter set
        ``bench/filters.py`` chooses for all data, rounded (on which data and why: docs/filters.md). The gate
        at 2.2 standard deviations bounds the influence of the Kinect's gross errors; ``gate_reset`` 4 gated
        frames in a row restart the channel at the measurement, so a real jump (an angle flipping from near
        180 to near 0 as its projection passes through zero) costs 4 frames.
        ``lead`` is 0: latency is a property of the sensor, set it per sensor (the bench tunes it; CV only).
        ``max_gap`` 0.5 s: 15 Kinect frames, longer than tracking blips, shorter than a real loss.
        ``p0_rate`` (100 deg/s)^2 is a loose prior on a new channel's rate.
        ``steady_state`` freezes the converged gain (see the module docstring); False recomputes it every frame.
        ``adapt_frames`` N > 0 estimates each channel's measurement noise online with a memory of about N
        updates, within ``adapt_bounds`` times ``r`` (module docstring); 0 keeps ``r`` fixed.
        """
        if q < 0 or r <= 0:
            raise ValueError("q must be >= 0 and r > 0")
        if model not in ("cv", "cp"):
            raise ValueError(f"model must be 'cv' (constant velocity) or 'cp' (constant position), got {model!r}")
        self.model = model
        if gate is not None and gate <= 0:
            raise ValueError("gate must be > 0 (standard deviations) or None")
        if gate_reset < 1 or max_gap < 0 or p0_rate <= 0:
            raise ValueError("gate_reset must be >= 1, max_gap >= 0 and p0_rate > 0")
        self.q = float(q)
        self.r = float(r)
        self.gate = None if gate is None else float(gate)
        self._g2 = np.inf if gate is None else float(gate) ** 2
        self.gate_reset = int(gate_reset)
        if lead != 0.0 and model == "cp":
            raise ValueError(
                "lead needs model='cv': a constant-position model has no rate to extrapolate (CV's q is in "
                "deg^2/s^3, not deg^2/s: give q and r for it too, e.g. q=40000, r=140)"
            )
        self.lead = float(lead)
        self.fold_angles = bool(fold_angles)
        self.max_gap = float(max_gap)
        self.p0_rate = float(p0_rate)
        if adapt_frames < 0:
            raise ValueError("adapt_frames must be >= 0 (0: r fixed)")
        lo, hi = (float(b) for b in adapt_bounds)
        if not 0.0 < lo <= 1.0 <= hi < math.inf:
            raise ValueError(f"adapt_bounds must be (lo, hi) with 0 < lo <= 1 <= hi, got {adapt_bounds!r}")
        self.adapt_frames = int(adapt_frames)
        self.adapt_bounds = (lo, hi)
        self._adapt = self.adapt_frames > 0
        self._kappa = clipped_unit_variance(self.gate)
        # an adapting R changes the gain every frame: there is no steady state to freeze
        self.steady_state = bool(steady_state) and not self._adapt
        self.reset()

    @property
    def r_estimate(self) -> FloatArray:
        """Each channel's measurement noise (deg^2 at confidence 1): ``r`` unless adapting."""
        return self._r_hat.copy() if self._k >= 0 else np.zeros(0)

    def reset(self) -> None:
        self._k = -1
        self._t: float | None = None
        self._dt = -1.0
        self._M = np.eye(5)  # the predict map of the stacked state [theta, rate, P00, P01, P11]
        self.x = np.zeros((2, 0))  #: (theta, rate) per channel, theta unfolded
        self.P = np.zeros((3, 0))  #: (P00, P01, P11) per channel
        self.seen = np.zeros(0, dtype=bool)
        self._all_seen = False
        self._steady = False

    @property
    def steady(self) -> bool:
        """True while the converged gain is frozen (the cheap path)."""
        return self._steady

    def _allocate(self, k: int) -> None:
        self._k = k
        self._Z = np.zeros((5, k))  # mean and covariance stacked, so that one matmul predicts both
        self.x = self._Z[:2]
        self.P = self._Z[2:]
        # Row views and work buffers: a ufunc on 1-D (K,) arrays into a preallocated buffer costs less than
        # one that allocates or broadcasts, and the hot path is nothing but such calls.
        self._x0, self._x1 = self._Z[0], self._Z[1]
        self._p00, self._p01, self._p11 = self._Z[2], self._Z[3], self._Z[4]
        self._zbuf = np.empty((5, k))
        self._QF = np.zeros((5, k))  # the noise term, written at full width once per interval, not every frame
        self._dt = -1.0  # so that the next step writes it
        self._c180 = np.full(k, 180.0)
        self._c360 = np.full(k, 360.0)
        self._one = np.ones(k)
        self._y = np.empty(k)  # the innovation (_innovation's result)
        self._yy, self._s0, self._d2 = np.empty(k), np.empty(k), np.empty(k)
        self._b1, self._b2, self._b3 = np.empty(k), np.empty(k), np.empty(k)
        self._cbytes = b""  # the last frame's confidences, and what they gave (see _confidences)
        self._c_ok = False
        self._rc = np.empty(k)
        self._r_hat = np.full(k, self.r)  # the measurement noise per channel (adapt_frames: estimated)
        self.seen = np.zeros(k, dtype=bool)
        self._all_seen = False
        self._last = np.full(k, -np.inf)  # time of each channel's last measurement
        self._n_out = [0] * k  # consecutive gated samples per channel (a list: the gate's logic is scalar)
        self._gain = np.zeros((2, k))  # the CP model never writes the rate's gain: it stays 0
        self._g0, self._g1 = self._gain[0], self._gain[1]
        self._any_out = False
        self._t_all = -np.inf  # last time every channel was measured (the fast path's _last)
        self._steady = False  # the gain is frozen (see _try_freeze)
        self._c_run = b""  # confidences of the last plain (fast, ungated) update
        self._p_run = np.full((3, k), np.nan)  # and the covariance it left
        self._dt_run = -1.0
        self._y2_gate: list[float] = []

    def _transition(self, dt: float) -> None:
        """Write the predict map M (5x5) and its noise term for a step of dt, in place.

        ``Z' = M Z + QF`` on the stacked state is ``x' = F x`` and, on the three distinct covariance entries
        ``[P00, P01, P11]``, ``P' = F P F' + Q``.
        """
        q, M, QF = self.q, self._M, self._QF
        self._dt = dt
        if self.model == "cp":  # random walk: theta' = theta, P00' = P00 + q dt; the rate stays 0
            QF[2] = q * dt
            return
        M[0, 1] = dt
        M[2, 3] = 2.0 * dt
        M[2, 4] = dt * dt
        M[3, 4] = dt
        QF[2] = q * dt**3 / 3.0
        QF[3] = q * dt * dt / 2.0
        QF[4] = q * dt

    def _predict(self) -> None:
        if self.model == "cp":  # M is the identity there: only P00 grows (the rate and its covariance stay 0)
            _add(self._p00, self._QF[2], self._p00)
            return
        _matmul(self._M, self._Z, self._zbuf)
        _add(self._zbuf, self._QF, self._Z)

    def _confidences(self, confidence: FloatArray) -> tuple[bool, FloatArray]:
        """Whether every channel is confident, and ``r / confidence``: recomputed only when they change."""
        if self._adapt:  # R moves every frame
            self._c_ok = bool(confidence.min() > 0)
            if self._c_ok:
                _div(self._r_hat, confidence, out=self._rc)
            return self._c_ok, self._rc
        cb = confidence.tobytes()
        if cb != self._cbytes:
            self._cbytes = cb
            self._c_ok = bool(confidence.min() > 0)
            if self._c_ok:
                _div(self._r_hat, confidence, out=self._rc)
        return self._c_ok, self._rc

    def _innovation(self, m: FloatArray) -> FloatArray:
        """Measurement minus prediction, with m reflected into the prediction's neighbourhood (the fold).

        The result is a work buffer, valid until the next call."""
        y = self._y
        if not self.fold_angles:
            return _sub(m, self._x0, y)  # type: ignore[no-any-return]
        # d > 0 on the rising half of the fold, where d(fold)/d(theta) = +1; there fold(p) = 180 - d, and
        # y = sign(d) (m - fold(p)) = d + sign(d) (m - 180).
        d, sgn, mc = self._b1, self._b2, self._b3
        _mod(self._x0, self._c360, d)
        _sub(self._c180, d, d)
        _copysign(self._one, d, sgn)
        _sub(m, self._c180, mc)
        _mul(sgn, mc, mc)
        return _add(d, mc, y)

    def _output(self) -> FloatArray:
        """A new array: ``fold(theta + lead * rate)`` (without the fold if ``fold_angles`` is off)."""
        src = self._x0
        if self.lead != 0.0:
            src = _mul(self._x1, self.lead, self._b1)
            _add(self._x0, src, src)
        if not self.fold_angles:
            out: FloatArray = src.copy()
            return out
        b = _mod(src, self._c360, self._b1)  # fold(), one buffer
        _sub(b, self._c180, b)
        _abs(b, b)
        return _sub(self._c180, b)  # type: ignore[no-any-return]

    def step(self, t: float, values: FloatArray, confidence: FloatArray) -> FloatArray:
        m = np.asarray(values, dtype=np.float64)
        if self._k != m.shape[0]:
            self._allocate(m.shape[0])
        if self._steady:
            out = self._steady_step(t, m, confidence)
            if out is not None:
                return out
        if self._t is not None:
            dt = t - self._t
            if dt > 0:
                if abs(dt - self._dt) > 1e-9 * dt:  # a steady frame rate reuses A (rounding aside)
                    self._transition(dt)
                self._predict()
                self._t = t
        else:
            self._t = t
        return self._full_step(t, m, confidence)

    def run(self, seq: AngleSequence, *, fresh: bool = True) -> AngleSequence:
        """``Filter.run``: the same values as ``step`` frame by frame (tests/filters/test_fold_kalman.py holds
        them equal to the bit). The constant-position model's common frames (steady, or a plain update: every
        channel confident and within the gate) run on Python floats, the same IEEE operations in the same
        order as ``step``'s numpy calls on (K,) rows, which on a handful of channels cost more than the
        arithmetic; any other frame goes to ``step`` itself."""
        if fresh:
            self.reset()
        n = len(seq)
        out = np.empty_like(seq.values)
        if n == 0:
            return AngleSequence(seq.timestamps, out, seq.confidence.copy(), seq.channels)
        times = seq.timestamps.tolist()
        values = np.asarray(seq.values, dtype=np.float64)
        conf = np.ascontiguousarray(seq.confidence, dtype=np.float64)
        rows, crow = values.tolist(), [c.tobytes() for c in conf]
        i = 0
        while i < n:
            if self._floats_apply(values.shape[1]):
                i = self._run_floats(i, times, rows, crow, out)
                if i >= n:
                    break
            out[i] = self.step(times[i], values[i], conf[i])
            i += 1
        return AngleSequence(seq.timestamps, out, seq.confidence.copy(), seq.channels)

    def _floats_apply(self, k: int) -> bool:
        """Whether the next frame may take the float path: the CP model on K channels all seen, fixed r."""
        return (
            self.model == "cp" and not self._adapt and self._k == k and self._all_seen and self._t is not None
            and self._dt > 0.0
        )  # fmt: skip

    def _run_floats(
        self, start: int, times: list[float], rows: list[list[float]], crow: list[bytes], out: FloatArray
    ) -> int:
        """Frames from ``start`` on Python floats while each is a steady or plain CP frame (``run``); returns
        the first frame it left untouched, with the state written back so that ``step`` continues from it."""
        assert self._t is not None
        fold_angles, g2, rtol = self.fold_angles, self._g2, self.STEADY_RTOL
        x0, x1, p00 = self._x0.tolist(), self._x1.tolist(), self._p00.tolist()
        g0, g1 = self._g0.tolist(), self._g1.tolist()
        rest_zero = not (self.P[1:].any() or self._gain[1].any())  # CP keeps the rate, P01 and P11 at 0
        if not rest_zero:
            return start
        q, qdt = self.q, float(self._QF[2, 0])
        t_prev, dt_model = self._t, self._dt
        cbytes, rc, c_ok = self._cbytes, self._rc.tolist(), self._c_ok
        dt_run, c_run = self._dt_run, self._c_run
        p_run = self._p_run[0].tolist()
        p_run_rest = bool((_abs(self.P[1:] - self._p_run[1:]) <= rtol * _abs(self.P[1:])).all())
        steady, y2_gate = self._steady, self._y2_gate
        r = self._r_hat.tolist()
        copysign = math.copysign
        done: list[list[float]] = []
        i, n = start, len(times)
        while i < n:
            t, m, cb = times[i], rows[i], crow[i]
            dt = t - t_prev
            if not dt > 0:
                break  # no interval: step decides
            new_dt = abs(dt - dt_model) > 1e-9 * dt
            if steady and not new_dt and cb == c_run:
                nx0, nx1, row = [], [], []
                for a, b, v, g, ga, gb in zip(x0, x1, m, y2_gate, g0, g1, strict=True):
                    a = a + b * dt  # the mean's predict
                    if fold_angles:
                        d = 180.0 - a % 360.0
                        e = d + copysign(1.0, d) * (v - 180.0)
                    else:
                        e = v - a
                    if not e * e <= g:
                        break  # gated, or NaN: step takes the frame from the steady state
                    a = a + ga * e
                    nx0.append(a)
                    nx1.append(b + gb * e)
                    row.append(180.0 - abs(a % 360.0 - 180.0) if fold_angles else a)
                else:
                    x0, x1 = nx0, nx1
                    done.append(row)
                    t_prev = t
                    self._t_all = t
                    i += 1
                    continue
                break
            # a new interval or new confidences leave the steady state (as _steady_step does)
            dt_m, q_dt = (dt, q * dt) if new_dt else (dt_model, qdt)  # _transition, for CP
            if cb != cbytes:
                c = np.frombuffer(cb).tolist()
                ok = all(v > 0 for v in c)
                new_rc = [a / v for a, v in zip(r, c, strict=True)] if ok else rc
            else:
                ok, new_rc = c_ok, rc
            if not ok:
                break
            nx0, np00, ng0, s0, row = [], [], [], [], []
            for a, v, pa, rca in zip(x0, m, p00, new_rc, strict=True):
                pp = pa + q_dt  # the CP predict: P00 grows, the mean stays
                if fold_angles:
                    d = 180.0 - a % 360.0
                    e = d + copysign(1.0, d) * (v - 180.0)
                else:
                    e = v - a
                sa = pp + rca
                if not e * e / sa <= g2:
                    break  # gated or missing: step's full path
                g = pp / sa
                a = a + g * e
                nx0.append(a)
                np00.append(pp - g * pp)
                ng0.append(g)
                s0.append(sa)
                row.append(180.0 - abs(a % 360.0 - 180.0) if fold_angles else a)
            else:
                x0, p00, g0 = nx0, np00, ng0
                cbytes, c_ok, rc = cb, ok, new_rc
                steady, dt_model, qdt = False, dt_m, q_dt
                if self.steady_state and not self._any_out:
                    if (
                        dt_run == dt_model and cb == c_run and p_run_rest
                        and all(abs(a - b) <= rtol * abs(a) for a, b in zip(p00, p_run, strict=True))
                    ):  # fmt: skip
                        steady, y2_gate = True, [g2 * v for v in s0]
                    else:
                        dt_run, c_run, p_run, p_run_rest = dt_model, cb, p00, True
                if self._any_out:
                    self._n_out = [0] * self._k
                    self._any_out = False
                done.append(row)
                t_prev = t
                self._t_all = t
                i += 1
                continue
            break
        if i > start:
            out[start:i] = done
            self._t, self._dt = t_prev, dt_model
            self._QF[2] = qdt
            self._x0[:], self._x1[:], self._p00[:] = x0, x1, p00
            self._g0[:], self._g1[:] = g0, g1
            self._cbytes, self._c_ok, self._rc[:] = cbytes, c_ok, rc
            self._dt_run, self._c_run = dt_run, c_run
            self._p_run[0] = p_run
            if p_run_rest:
                self._p_run[1:] = self.P[1:]
            self._steady, self._y2_gate = steady, y2_gate
        return i

    def _steady_step(self, t: float, m: FloatArray, confidence: FloatArray) -> FloatArray | None:
        """The frozen-gain frame; None if this frame must take the full path (untouched if its interval or
        confidences changed; predicted to ``t``, mean and covariance, if a sample is gated or missing)."""
        assert self._t is not None
        dt = t - self._t
        if not (dt > 0 and abs(dt - self._dt) <= 1e-9 * dt and confidence.tobytes() == self._c_run):
            self._steady = False
            return None
        self._t = t
        x0, x1, b = self._x0, self._x1, self._b1
        _add(x0, _mul(x1, dt, b), x0)
        y = self._innovation(m)
        yy = _mul(y, y, self._yy).tolist()
        if not all(v <= g for v, g in zip(yy, self._y2_gate, strict=True)):  # gated, or NaN: the full path decides
            self._steady = False  # the mean is predicted already: predict the covariance alone
            _matmul(self._M[2:, 2:], self.P, self._zbuf[2:])
            _add(self._zbuf[2:], self._QF[2:], self.P)
            return None
        _add(x0, _mul(self._g0, y, b), x0)
        _add(x1, _mul(self._g1, y, b), x1)
        self._t_all = t
        return self._output()

    def _try_freeze(self, confidence: FloatArray, s0: FloatArray) -> None:
        """After a plain update: freeze the gain if P is where the last plain update with the same interval and
        confidences left it."""
        if (
            self._dt_run == self._dt
            and confidence.tobytes() == self._c_run
            and bool((_abs(self.P - self._p_run) <= self.STEADY_RTOL * _abs(self.P)).all())
        ):
            self._steady = True
            self._y2_gate = (self._g2 * s0).tolist()  # the gate on y*y, s0 being constant from now on
            return
        self._dt_run = self._dt
        self._c_run = confidence.tobytes()
        self._p_run[:] = self.P

    def _gate_test(self, y: FloatArray, s0: FloatArray) -> tuple[float, list[float]]:
        """The largest normalised squared innovation ``y * y / s0`` (NaN if any is NaN) and all of them, as
        Python floats: the gate's decisions are then scalar work, cheaper than numpy calls on K values."""
        yy = _mul(y, y, self._yy)
        d2 = _div(yy, s0, self._d2)
        l2 = d2.tolist()
        total = sum(l2)  # NaN if some term is; then numpy's max, as max() alone does not propagate a NaN
        worst = max(l2) if total == total else float(d2.max())
        return worst, l2

    def _full_step(self, t: float, m: FloatArray, confidence: FloatArray) -> FloatArray:
        """Update with the covariance (state and covariance already predicted to t)."""
        done = False
        plain = False  # a fast, ungated update: the only kind the steady-state detection may compare
        c_ok, rc = self._confidences(confidence) if self._all_seen else (False, self._rc)
        if c_ok:
            # Every channel confident: innovations first; their normalised square's maximum is NaN if any
            # value is missing (-> masked path) and says whether any sample is gated.
            y = self._innovation(m)
            s0 = _add(self._p00, rc, self._s0)
            worst, d2 = self._gate_test(y, s0)
            if self._adapt and worst < np.inf:
                self._adapt_r(y, s0, confidence)
            if worst <= self._g2:
                self._apply(y, s0)
                done = plain = True
                if self.steady_state and not self._any_out:
                    self._try_freeze(confidence, s0)
            elif worst < np.inf:  # finite (NaN fails every comparison): some samples gated
                self._gated(m, confidence, y, s0, d2)
                done = True
        if not plain:
            self._dt_run = -1.0  # the next plain update starts a new comparison
        if not done:
            self._update_masked(m, confidence, (confidence > 0) & np.isfinite(m), t)
        else:
            self._t_all = t
        if done and self._any_out and worst <= self._g2:
            self._n_out = [0] * self._k
            self._any_out = False
        out = self._output()
        if not self._all_seen:
            out[~self.seen] = np.nan
        return out

    def _apply(self, y: FloatArray, s: FloatArray) -> None:
        """The Kalman update of every channel with innovation y and its variance s (row by row: see
        _allocate)."""
        x0, x1, p00, p01, p11 = self._x0, self._x1, self._p00, self._p01, self._p11
        g0, g1, b, k1p01 = self._g0, self._g1, self._b1, self._b2
        if self.model == "cp":  # rate, P01 and P11 are 0: their updates would add zeros
            _div(p00, s, g0)
            _add(x0, _mul(g0, y, b), x0)
            _sub(p00, _mul(g0, p00, b), p00)
            return
        _div(p00, s, g0)
        _div(p01, s, g1)
        _add(x0, _mul(g0, y, b), x0)
        _add(x1, _mul(g1, y, b), x1)
        _mul(g1, p01, k1p01)
        _sub(p00, _mul(g0, p00, b), p00)
        _sub(p01, _mul(g0, p01, b), p01)
        _sub(p11, k1p01, p11)

    def _gated(self, m: FloatArray, c: FloatArray, y: FloatArray, s0: FloatArray, d2: list[float]) -> None:
        """Some innovations beyond the gate (``d2`` from _gate_test): inflate their R onto the gate (s0 is
        overwritten); restart long runs of them."""
        g2 = self._g2
        self._any_out = True
        n_out, yy, s = self._n_out, self._yy, s0  # yy is y * y, from _gate_test
        restart = False
        for i, v in enumerate(d2):  # scalar work: usually one or two of the K channels are gated
            if v > g2:
                n_out[i] += 1
                s[i] = yy[i] / g2
                restart = restart or n_out[i] >= self.gate_reset
            else:
                n_out[i] = 0
        if restart:  # a real jump, not an outlier: start again at the measurement
            which = np.array([n >= self.gate_reset for n in n_out])
            self._restart(which, m, c)
            s = np.where(which, self.P[0] + self._r_hat / c, s)
            y = np.where(which, 0.0, y)
        self._apply(y, s)

    def _adapt_r(self, y: FloatArray, s0: FloatArray, c: FloatArray) -> None:
        """Covariance matching (module docstring): move each channel's r towards the value at which its
        innovation's mean square is its variance ``s0``, by 1/adapt_frames of the gap, within the bounds."""
        yy = np.minimum(y * y, self._g2 * s0)  # the gate bounds a gross error's pull
        step = c * (yy / self._kappa - s0) / self.adapt_frames
        lo, hi = self.adapt_bounds
        np.clip(self._r_hat + step, lo * self.r, hi * self.r, out=self._r_hat)

    def _update(self, m: FloatArray, c: FloatArray) -> None:
        """Update every channel (values finite, confidences > 0), gating as configured."""
        y = self._innovation(m)
        s0 = self.P[0] + self._r_hat / c
        worst, d2 = self._gate_test(y, s0)
        if self._adapt:
            self._adapt_r(y, s0, c)
        if worst > self._g2:
            self._gated(m, c, y, s0, d2)
        else:
            if self._any_out:  # every sample within the gate ends every run of gated ones, as on the fast path
                self._n_out = [0] * self._k
            self._apply(y, s0)

    def _update_masked(self, m: FloatArray, c: FloatArray, ok: np.ndarray, t: float) -> None:
        """Some channels missing or new: update the measured ones, start new ones, hold stale ones."""
        new = ok & ~self.seen
        upd = ok & self.seen
        cc = np.where(ok, c, 1.0)
        z = np.where(ok, m, 0.0)
        if upd.any():
            keep_x, keep_p, keep_n, keep_r = self.x.copy(), self.P.copy(), list(self._n_out), self._r_hat.copy()
            self._update(z, cc)
            self.x[...] = np.where(upd, self.x, keep_x)
            self.P[...] = np.where(upd, self.P, keep_p)
            self._r_hat[...] = np.where(upd, self._r_hat, keep_r)
            self._n_out = [a if u else b for a, b, u in zip(self._n_out, keep_n, upd.tolist(), strict=True)]
        self._last = np.where(ok, t, np.maximum(self._last, self._t_all))
        stale = ~ok & self.seen & (t - self._last > self.max_gap)
        if stale.any():
            self.x[1, stale] = 0.0  # hold: no trend extrapolated over a long loss
            self.P[1, stale] = 0.0
        if new.any():
            self._restart(new, z, cc)
            self.seen |= new
            self._all_seen = bool(self.seen.all())

    def _restart(self, which: np.ndarray, m: FloatArray, c: FloatArray) -> None:
        self.x[0, which] = m[which]
        self.x[1, which] = 0.0
        self.P[0, which] = self._r_hat[which] / c[which]
        self.P[1, which] = 0.0
        self.P[2, which] = self.p0_rate if self.model == "cv" else 0.0
        for i in np.flatnonzero(which).tolist():
            self._n_out[i] = 0

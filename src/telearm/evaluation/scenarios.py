"""The paper's experiments as reproducible synthetic scenarios: exact ground-truth angles and clean skeletons.

* ``fig5`` (paper IV.A, Fig. 5): 600 frames in which the elbow moves along X alone, so Alpha must not change.
  The arm keeps its length (the paper's "arm vector, which has a fixed magnitude"), so the elbow swings
  sideways on a cone of constant Alpha = ``alpha0``: its x changes most, and y, z shrink together in the same
  ratio ("similar right triangles").
* ``fig6`` / ``fig6-alpha`` (paper V, Fig. 6): Alpha commanded 0 -> 180 -> 0 twice over 800 frames (a
  triangle wave, 0.9 degrees a frame). ``fig6-beta``, ``fig6-gamma``, ``fig6-delta``: the same sweep for the
  other three angles, as separate scenarios (the paper: "this exact same method is used with ... Beta, Gamma
  and Delta").

Both arms perform the same motion mirrored. Every path keeps the companion angles reachable (see
telearm.evaluation.operator): the swept segment moves in a plane tilted by ``TILT`` degrees off the body
planes, so no projection ever vanishes. Frames are sampled at 30 frames/s (the Kinect v1 rate); with
``timing_jitter`` (s) the true sample instants are jittered and the ground truth follows them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from telearm.angles import PAPER_ANGLES, PAPER_CHANNELS, AngleSequence
from telearm.evaluation.operator import ArmCommand, Operator, pose_sequence
from telearm.skeleton import SkeletonSequence

FloatArray = NDArray[np.float64]

FPS = 30.0  # Kinect v1 skeleton rate
#: Tilt of each sweep's plane off the body planes (degrees); keeps every projection non-zero.
TILT = 30.0
#: Fixed upper-arm pose while the forearm sweeps (gamma, delta scenarios): Alpha on the tilted cone.
HOLD_ALPHA = 100.0
#: Fig. 5's constant Alpha (the paper's plot is not legible enough to read a value; forward and down).
FIG5_ALPHA = 120.0


@dataclass(frozen=True)
class Scenario:
    """A synthetic experiment: ground truth angles, the clean skeleton, and the channels it is about."""

    name: str
    truth: AngleSequence
    skeleton: SkeletonSequence
    primary: tuple[str, ...]
    seed: int


def triangle(phase: FloatArray) -> FloatArray:
    """0 -> 180 -> 0 per unit of phase (the paper's Fig. 6 command)."""
    f = np.mod(phase, 1.0)
    return 180.0 * (1.0 - np.abs(2.0 * f - 1.0))


def _from_z(p: FloatArray, z: FloatArray) -> FloatArray:
    """Angle (degrees) of the 2-D vector (p, z) from +z: the VA's angleBetween, well conditioned."""
    return np.degrees(np.arctan2(np.abs(p), z))


def _from_y(x: FloatArray, y: FloatArray) -> FloatArray:
    return np.degrees(np.arctan2(np.abs(x), y))


def _angles_of(u: FloatArray, f: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    return (
        _from_z(u[:, 1], u[:, 2]),
        _from_y(u[:, 0], u[:, 1]),
        _from_z(f[:, 0], f[:, 2]),
        _from_z(f[:, 1], f[:, 2]),
    )


def _cone_alpha(alpha: FloatArray, tilt: FloatArray | float) -> FloatArray:
    """Right-arm unit vectors below the shoulder with VA Alpha = ``alpha``, tilted ``tilt`` degrees outward."""
    a, t = np.radians(alpha), np.radians(np.broadcast_to(tilt, np.shape(alpha)))
    return np.stack([np.sin(t), -np.cos(t) * np.sin(a), np.cos(t) * np.cos(a)], axis=-1)


def _paths(name: str, t: FloatArray) -> tuple[FloatArray, FloatArray, dict[str, FloatArray | float], str]:
    """Right-arm upper-arm and forearm unit vectors over time, the FK tilts, and the swept angle."""
    n = len(t)
    frame = t * FPS
    tilt = np.radians(TILT)
    if name == "fig5":
        # Elbow moving along X: the lateral angle swings -35..35 degrees, three times over 600 frames.
        lateral = 35.0 * np.sin(2.0 * np.pi * 3.0 * frame / 600.0)
        u = _cone_alpha(np.full(n, FIG5_ALPHA), lateral)
        inward = np.where(lateral < 0, -1.0, 1.0)  # the elbow crosses in front of the body
        return u, u.copy(), {"upper_sx": inward, "fore_sx": inward}, "alpha"
    sweep = triangle(frame / 400.0)  # 0 -> 180 -> 0 every 400 frames: twice in 800 (Fig. 6)
    s = np.radians(sweep)
    if name in ("fig6", "fig6-alpha"):
        u = _cone_alpha(sweep, TILT)
        return u, u.copy(), {"upper_tilt": TILT, "fore_tilt": TILT}, "alpha"
    if name == "fig6-beta":
        # Abduction in a plane tilted TILT degrees forward (towards the sensor, -z): 0 up, 90 out, 180 down.
        u = np.stack([np.cos(tilt) * np.sin(s), np.cos(tilt) * np.cos(s), np.full(n, -np.sin(tilt))], axis=-1)
        return u, u.copy(), {"upper_tilt": 90.0 - TILT, "fore_sy": np.where(u[:, 1] >= 0, 1.0, -1.0)}, "beta"
    hold = _cone_alpha(np.full(n, HOLD_ALPHA), TILT)
    if name == "fig6-gamma":
        # Forearm turning in a plane tilted TILT degrees below the horizontal: back, out, forward.
        f = np.stack([np.cos(tilt) * np.sin(s), np.full(n, -np.sin(tilt)), np.cos(tilt) * np.cos(s)], axis=-1)
        return hold, f, {"upper_tilt": TILT, "fore_tilt": 90.0 - TILT}, "gamma"
    if name == "fig6-delta":
        # Forearm swinging back, down, forward in a plane tilted TILT degrees outward.
        f = _cone_alpha(sweep, TILT)
        return hold, f, {"upper_tilt": TILT, "fore_tilt": TILT}, "delta"
    raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")


def _frames(name: str) -> int:
    return 600 if name == "fig5" else 800  # the paper's 600 (Fig. 5) and 800 (Fig. 6) iterations


def make_scenario(
    name: str, seed: int = 0, timing_jitter: float = 0.0, operator: Operator | None = None
) -> Scenario:
    """Scenario ``name`` sampled at 30 frames/s; ``timing_jitter`` (s, std) perturbs the true instants."""
    rng = np.random.default_rng(seed)
    n = _frames(name)
    t = np.arange(n) / FPS
    if timing_jitter > 0:
        t = np.sort(t + rng.normal(0.0, timing_jitter, n))
        t -= t[0]
    u, f, kw, swept = _paths(name, t)
    a, b, g, d = _angles_of(u, f)
    if name != "fig5":
        exact = triangle(t * FPS / 400.0)  # the commanded sweep itself, not recomputed
        a, b, g, d = (exact if swept == k else v for k, v in zip(PAPER_ANGLES, (a, b, g, d), strict=True))
    else:
        a = np.full(n, FIG5_ALPHA)
    cmd = ArmCommand(a, b, g, d, **kw)
    skel = pose_sequence(t, cmd, cmd, operator)
    values = np.column_stack([a, b, g, d, a, b, g, d])
    truth = AngleSequence(t, values, np.ones_like(values), PAPER_CHANNELS)
    primary = (f"right.{swept}", f"left.{swept}")
    return Scenario(name, truth, skel, primary, seed)


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    k: (lambda k=k, **kw: make_scenario(k, **kw))
    for k in ("fig5", "fig6", "fig6-alpha", "fig6-beta", "fig6-gamma", "fig6-delta")
}

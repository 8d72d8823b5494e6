"""The solver's one-pose entry on floats (the pipeline's): the same poses as ArmChain.solve, with or without
the error pass that an exact closed-form solution does not need."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from telearm.kinematics import load_robot_model
from telearm.kinematics.ik import solve_floats

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def _targets(rng: np.random.Generator, n: int, axis: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Random directions, and the singular ones: a straight elbow, the upper arm along the first axis."""
    out = []
    for k in range(n):
        u = rng.normal(size=3) if k % 3 else axis + rng.normal(0.0, 0.03, 3)
        f = rng.normal(size=3) if k % 2 else u + rng.normal(0.0, 0.03, 3)
        out.append((u, f))
    return out


@pytest.mark.parametrize("robot", ["telebot.toml", "poppy_humanoid/poppy.toml"])
def test_solve_floats_is_arm_chain_solve_and_need_error_changes_nothing_else(robot: str) -> None:
    if robot.startswith("poppy"):
        pytest.importorskip("urchin", reason="the 'urdf' extra (urchin) is not installed")
    model = load_robot_model(ROBOTS / robot)
    rng = np.random.default_rng(11)
    skipped = 0
    for arm in model.arms.values():
        prev = arm.zero.copy()
        for u, f in _targets(rng, 120, arm.axes[0]):
            r = arm.solve(u, f, prev)
            q, reached, err = solve_floats(arm.solver, tuple(u.tolist()), tuple(f.tolist()), prev.tolist())
            assert q == r.q.tolist() and reached == bool(r.reachable) and err == float(r.error)
            q2, reached2, err2 = solve_floats(
                arm.solver, tuple(u.tolist()), tuple(f.tolist()), prev.tolist(), need_error=False
            )
            assert q2 == q and reached2 == reached
            if math.isnan(err2):  # skipped: only where the pose was reached exactly
                skipped += 1
                assert reached and err < 1e-9
            else:
                assert err2 == err
            prev = r.q
    assert (skipped > 0) == bool(model.arms["right"].solver.exact)  # Poppy's closed form only seeds: never skipped

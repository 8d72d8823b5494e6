"""The kinematic retargeter with and without its joint-space continuity rule, in one run.

    .venv/bin/python bench/ik_continuity.py [--json out.json]

For each case the issue's pose-fidelity figures (the robot's segments against the motion capture, pooled over
both arms' upper arm and forearm), the flips (a robot segment turning over 30 degrees while the operator's turns
under 5), and what the servos were told: commanded steps over 60 degrees in one frame, the largest step, and the
arm-frames out of reach. Cases: KERAAL CTK (Kinect v2 against Vicon), DHP19's test takes with the kinect-v1 and
the paper noise models, and the mocap skeletons as perfect input (no filter). The rule is switched by the solver's
default (``telearm.kinematics.ik.DEFAULT_CONTINUITY``, off in the project), read when a robot's chains are loaded.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from telearm.evaluation import pose_fidelity as pf
from telearm.evaluation.groundtruth import DHP19_SPLITS, dhp19_skeleton, vicon_joint_skeleton
from telearm.evaluation.noise import preset
from telearm.evaluation.results import PoseRow
from telearm.formats import read_dhp19, read_keraal_vicon, read_keraal_vicon_orientations, read_skeletons
from telearm.kinematics import ik
from telearm.skeleton import SkeletonSequence

ROOT = Path(__file__).resolve().parents[1]
ROBOT = ROOT / "robots" / "telebot.toml"
KINECT = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
VICON = ROOT / "data" / "keraal" / "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"
DHP19 = ROOT.parent / "shared" / "data" / "mocap" / "dhp19"
BIG_STEP_DEG = 60.0
RULES: dict[str, ik.Continuity | None] = {
    "nearest candidate": None,
    "continuity, 45 deg a frame": ik.Continuity(),
    "continuity, 30 deg a frame": ik.Continuity(max_step=math.radians(30.0)),
}


@contextmanager
def rule(continuity: ik.Continuity | None) -> Iterator[None]:
    saved = ik.DEFAULT_CONTINUITY
    ik.DEFAULT_CONTINUITY = continuity
    try:
        yield
    finally:
        ik.DEFAULT_CONTINUITY = saved


def servo_steps(seq: SkeletonSequence, filter_name: str) -> dict[str, Any]:
    r, model = pf._robot_and_model(ROBOT)
    d = pf.drive(seq, r, model, "kinematic", filter_name)
    step = np.abs(np.diff(d.batch.servo, axis=0))
    step = step[np.isfinite(step)]
    return {
        f"steps_over_{BIG_STEP_DEG:.0f}": int((step > BIG_STEP_DEG).sum()),
        "max_step_deg": float(step.max()) if step.size else 0.0,
    }


def pooled(row: PoseRow) -> dict[str, Any]:
    p = row.score.pooled
    return {"median_deg": p.median_deg, "rms_deg": p.rms_deg, "p90_deg": p.p90_deg, "over_30": p.over_30,
            "flips": row.flips, "unreachable_arm_frames": row.unreachable_arm_frames}  # fmt: skip


def cases(dhp19: Path) -> dict[str, tuple[Callable[[], dict[str, Any]], SkeletonSequence, str]]:
    """name -> (the fidelity figures, the input the servos are driven from, its filter)."""
    out: dict[str, tuple[Callable[[], dict[str, Any]], SkeletonSequence, str]] = {
        "KERAAL CTK": (
            lambda: pooled(pf.evaluate_pose_pair(KINECT, VICON, ROBOT, ("kinematic",)).rows["kinematic"]),
            read_skeletons(KINECT),
            pf.DEFAULT_FILTER,
        )
    }
    vicon, _ = vicon_joint_skeleton(read_keraal_vicon(VICON), read_keraal_vicon_orientations(VICON))
    perfect = {"KERAAL CTK Vicon": vicon}
    if dhp19.is_dir():
        for noise in ("kinect-v1", "paper"):
            for name in DHP19_SPLITS["test"]:
                clean = dhp19_skeleton(read_dhp19(dhp19 / name))
                noisy = preset(noise).apply(clean, np.random.default_rng([0, 11]))  # as evaluate_pose_mocap_noise
                out[f"DHP19 {name}, {noise} noise"] = (
                    partial(_noisy, dhp19 / name, noise),
                    noisy,
                    pf.DEFAULT_FILTER,
                )
        for name in DHP19_SPLITS["test"]:
            perfect[f"DHP19 {name}"] = dhp19_skeleton(read_dhp19(dhp19 / name))
    for label, seq in perfect.items():
        out[f"{label}, perfect input"] = (partial(_perfect, seq), seq, "none")
    return out


def _noisy(path: Path, noise: str) -> dict[str, Any]:
    return pooled(pf.evaluate_pose_mocap_noise(path, ROBOT, ("kinematic",), noise).rows["kinematic"])


def _perfect(seq: SkeletonSequence) -> dict[str, Any]:
    r = pf.evaluate_perfect_input(seq, ROBOT, "kinematic", "none")
    p = r.reachable.pooled
    return {"median_deg": p.median_deg, "rms_deg": p.rms_deg, "p90_deg": p.p90_deg, "over_30": p.over_30,
            "flips": r.flips, "unreachable_arm_frames": r.unreachable_arm_frames,
            "rms_all_frames_deg": r.all_frames.pooled.rms_deg, "reachable_share": r.reachable_share}  # fmt: skip


def run(dhp19: Path = DHP19) -> dict[str, dict[str, dict[str, Any]]]:
    res: dict[str, dict[str, dict[str, Any]]] = {}
    for name, (fidelity, seq, filt) in cases(dhp19).items():
        res[name] = {}
        for label, cont in RULES.items():
            print(f"{name}: {label}", file=sys.stderr, flush=True)
            with rule(cont):
                res[name][label] = fidelity() | servo_steps(seq, filt)
    return res


def markdown(res: dict[str, dict[str, dict[str, Any]]]) -> str:
    keys = ["median_deg", "rms_deg", "p90_deg", "over_30", "flips", f"steps_over_{BIG_STEP_DEG:.0f}",
            "max_step_deg", "unreachable_arm_frames", "rms_all_frames_deg"]  # fmt: skip
    lines = ["| case | solver | " + " | ".join(keys) + " |", "| --- | --- |" + " --- |" * len(keys)]
    for name, rows in res.items():
        for label, row in rows.items():
            cells = []
            for k in keys:
                v = row.get(k, "")
                cells.append(f"{v:.3f}" if k == "over_30" else f"{v:.2f}" if isinstance(v, float) else str(v))
            lines.append(f"| {name} | {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    res = run()
    print(markdown(res))
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()

"""The mocap reader's self-check: implausible arm segments, and the targets to suspect.

Real Vicon exports sometimes swap a pair of targets (KERAAL's own repository has a take where a left upper-arm
and forearm target are swapped). Nothing in the file says so: the positions are all plausible on their own.
What gives it away is the skeleton the targets make:

* an upper arm shorter than half its forearm (adults: the upper arm is the longer of the two, about 1.2 times
  the forearm), or
* a joint centre that the two targets on either side of it do not agree on: a functional centre
  (``groundtruth.functional_centre``) whose residual is several centimetres (``RESIDUAL_LIMIT_M``; on the CTK
  take the six centres fit to 2-15 mm) means the two targets do not share a joint, i.e. one is not where its
  name says.

Each finding is a :class:`MocapWarning` (``warnings.warn``) that names the targets, so a user sees it once per
file without the evaluation stopping.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

import numpy as np

from telearm.pose.arm_pose import arm_joints
from telearm.skeleton import SkeletonSequence

#: A functional joint centre fitting worse than this (metres, RMS) is suspect.
RESIDUAL_LIMIT_M = 0.03
#: An upper arm shorter than this fraction of its forearm is suspect.
UPPER_TO_FORE_MIN = 0.5

#: The KERAAL targets on either side of each joint centre, per side (``groundtruth._FUNCTIONAL_JOINTS``).
KERAAL_TARGETS: dict[str, tuple[str, str]] = {
    "Shoulder": ("Shoulder", "Arm"),
    "Elbow": ("Arm", "Forearm"),
    "Wrist": ("Forearm", "Hand"),
}


class MocapWarning(UserWarning):
    """A mocap recording whose skeleton is implausible; the message names the suspect targets."""


def arm_findings(
    skeleton: SkeletonSequence, residuals_m: Mapping[str, float] | None = None, targets: bool = True
) -> list[str]:
    """What is implausible about the arms of a mocap skeleton (canonical joints; ``residuals_m``: joint centre
    name, e.g. ``"ElbowLeft"``, -> RMS residual in metres). ``targets``: name KERAAL's targets in the text."""
    found: list[str] = []
    joints, _ = arm_joints(skeleton.positions, skeleton.confidence, skeleton.joint_set)
    for k, side in enumerate(("Right", "Left")):
        s, e, w = joints[:, 3 * k], joints[:, 3 * k + 1], joints[:, 3 * k + 2]
        upper = np.nanmedian(np.linalg.norm(e - s, axis=-1)) if np.isfinite(e - s).any() else np.nan
        fore = np.nanmedian(np.linalg.norm(w - e, axis=-1)) if np.isfinite(w - e).any() else np.nan
        if np.isfinite(upper) and np.isfinite(fore) and upper < UPPER_TO_FORE_MIN * fore:
            who = f" (targets {side}Arm and {side}Forearm may be swapped)" if targets else ""
            found.append(
                f"{skeleton.source}: the {side.lower()} upper arm is {upper * 100:.1f} cm, shorter than half its "
                f"forearm ({fore * 100:.1f} cm){who}"
            )
    for name, res in (residuals_m or {}).items():
        if np.isfinite(res) and res > RESIDUAL_LIMIT_M:
            side = "Right" if name.endswith("Right") else "Left"
            joint = name[: -len(side)]
            pair = KERAAL_TARGETS.get(joint)
            who = f"targets {side}{pair[0]} and {side}{pair[1]}" if targets and pair else "its two segments"
            found.append(
                f"{skeleton.source}: the {side.lower()} {joint.lower()} centre fits {res * 100:.1f} cm apart "
                f"between {who} (expected under {RESIDUAL_LIMIT_M * 100:.0f} cm): one of them is not where its "
                "name says"
            )
    return found


def warn_arm_findings(
    skeleton: SkeletonSequence, residuals_m: Mapping[str, float] | None = None, targets: bool = True
) -> list[str]:
    """:func:`arm_findings`, each also issued as a :class:`MocapWarning`; returns them."""
    found = arm_findings(skeleton, residuals_m, targets)
    for msg in found:
        warnings.warn(msg, MocapWarning, stacklevel=3)
    return found

"""Pose fidelity: does the robot's arm point where the operator's arm points?

The robot's segments come from forward kinematics of the servo commands the pipeline actually sent
(``RobotModel.servo_to_joints`` then ``ArmChain.fk``), so every stage counts: retargeter, filter, servo map,
limits, the safety rules. They are compared with the operator's segments from motion capture, direction by
direction (the angle between two unit vectors, degrees), per arm and segment and pooled:
median, RMS, p90, and the share of frames over 30 degrees.

Beside the robot driven by each retargeter (``kinematic``, the default, and the paper's VA through the same
robot), the raw Kinect segments themselves: what a perfect retargeter fed the sensor would score (the
sensor's own floor).

Torso frames. The Kinect's is ``telearm.pose.body_frame`` (spine and hip line). KERAAL's Vicon has rigid
targets with orientations; its torso frame is the pelvis ("Hips") target's, which does not turn with the arms
(against the Kinect's hip frame it turns by 3.6 degrees median, 9 at p95, over the CTK take; the chest target
by 5.7 and 11.5). The two definitions differ by a fixed rotation (where each puts its axes), so ONE constant
rotation per take is fitted by least squares (``scipy.spatial.transform.Rotation.align_vectors``) between the
raw Kinect's segment directions and the mocap's, over every frame and segment, and applied to the mocap's:
it depends on the sensor only, never on a retargeter, and is reported (degrees). DHP19 with the noise model
needs none: the noisy and the clean skeleton use the same frame definition.

Frames are scored where the mocap's segment is valid; the robot's segment is NaN (and counted in ``n_nan``,
scored as missing, not as right) only before a servo was ever commanded.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from telearm.evaluation.groundtruth import (
    _rotations,
    align,
    dhp19_skeleton,
    hand_height,
    resample_index,
    vicon_joint_skeleton,
)
from telearm.evaluation.noise import KinectNoise, preset
from telearm.evaluation.results import (
    ErrorSummary,
    PerfectInputResult,
    PoseNoiseResult,
    PosePairResult,
    PoseRow,
    PoseScore,
)
from telearm.filters import make_joint_smoother
from telearm.kinematics import RobotModel, load_robot_model
from telearm.kinematics.model import robot_directions
from telearm.pipeline import BatchResult, Pipeline
from telearm.pose import SEGMENTS, arm_pose
from telearm.pose.arm_pose import SEG_END, SEG_START, arm_joints
from telearm.pose.body_frame import unit
from telearm.servo import Robot, load_robot
from telearm.skeleton import SkeletonSequence, to_canonical
from telearm.vectorize import make_retargeter

FloatArray = NDArray[np.float64]

#: The pipeline's default angle filter (what a user gets), used here unless told otherwise.
DEFAULT_FILTER = "telearm"
#: A frame-to-frame jump of the robot's segment over this many degrees ...
FLIP_ROBOT_DEG = 30.0
#: ... while the operator's segment moved less than this is a flip (issue 12).
FLIP_OPERATOR_DEG = 5.0
#: The share of frames over this error is reported.
OVER_DEG = 30.0


# -- geometry -------------------------------------------------------------------------------------------------


def angle_deg(a: FloatArray, b: FloatArray) -> FloatArray:
    """Angle (degrees) between unit vectors on the last axis; NaN where either is NaN."""
    dot = np.clip(np.einsum("...i,...i->...", a, b), -1.0, 1.0)
    return np.degrees(np.arccos(dot))  # type: ignore[no-any-return]


def fit_rotation(reference: FloatArray, moving: FloatArray) -> Rotation:
    """The rotation ``C`` minimising ``sum |reference - C moving|^2`` over every pair of directions (..., 3)
    where both are finite (Wahba's problem, least squares)."""
    a = reference.reshape(-1, 3)
    b = moving.reshape(-1, 3)
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b).all(axis=1)
    if ok.sum() < 2:
        raise ValueError("fewer than two pairs of valid directions to fit the torso rotation on")
    rot, _ = Rotation.align_vectors(a[ok], b[ok])
    return rot


def flips(robot: FloatArray, operator: FloatArray) -> NDArray[np.int64]:
    """Per segment, frames where the robot's segment jumped over ``FLIP_ROBOT_DEG`` from the previous frame
    while the operator's moved under ``FLIP_OPERATOR_DEG`` (frames where either is missing are not counted)."""
    dr = angle_deg(robot[1:], robot[:-1])
    do = angle_deg(operator[1:], operator[:-1])
    with np.errstate(invalid="ignore"):
        return np.sum((dr > FLIP_ROBOT_DEG) & (do < FLIP_OPERATOR_DEG), axis=0)  # type: ignore[no-any-return]


# -- scores ---------------------------------------------------------------------------------------------------


def summarise(errors: FloatArray) -> ErrorSummary:
    """Median, RMS, p90 (degrees) and share over ``OVER_DEG`` of finite errors; ``n`` frames scored."""
    e = np.asarray(errors, dtype=np.float64).ravel()
    e = e[np.isfinite(e)]
    if e.size == 0:
        return ErrorSummary(np.nan, np.nan, np.nan, np.nan, 0)
    return ErrorSummary(
        median_deg=float(np.median(e)),
        rms_deg=float(np.sqrt(np.mean(e * e))),
        p90_deg=float(np.percentile(e, 90)),
        over_30=float(np.mean(e > OVER_DEG)),
        n=int(e.size),
    )


def score(directions: FloatArray, truth: FloatArray, mask: NDArray[np.bool_] | None = None) -> PoseScore:
    """Errors of ``directions`` against ``truth`` (T, 4, 3): pooled and per segment, over frames where the
    truth is valid (and ``mask``, (T, 4), if given). A missing direction where the truth is valid counts in
    ``n_nan``."""
    valid = np.isfinite(truth).all(axis=-1)
    if mask is not None:
        valid &= mask
    err = np.where(valid, angle_deg(directions, truth), np.nan)
    missing = valid & ~np.isfinite(directions).all(axis=-1)
    segments = {s: summarise(err[:, k]) for k, s in enumerate(SEGMENTS)}
    return PoseScore(summarise(err), int(missing.sum()), segments)


# -- the pipelines --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Driven:
    """What a retargeter made the robot do: the batch result and the robot's segment directions."""

    retarget: str
    batch: BatchResult
    directions: FloatArray


def drive(
    seq: SkeletonSequence,
    robot: Robot,
    model: RobotModel,
    retarget: str,
    filter_name: str = DEFAULT_FILTER,
    params: Mapping[str, Any] | None = None,
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> Driven:
    """``seq`` through the whole pipeline with ``retarget``, and FK of the commands it sent."""
    va, angle_filter = make_retargeter(retarget, robot, filter_name, params)
    joints = None
    if joint_filter != "none":
        joints = make_joint_smoother(joint_filter, **({"joints": va.inputs} | dict(joint_params or {})))
    pipe = Pipeline(va, angle_filter, robot, joint_smoother=joints)
    batch = pipe.run_batch(seq)
    return Driven(retarget, batch, robot_directions(model, batch.servo))


def _robot_and_model(robot: str | Path | Robot) -> tuple[Robot, RobotModel]:
    r = robot if isinstance(robot, Robot) else load_robot(robot)
    return r, load_robot_model(r)


def _rows(
    seq: SkeletonSequence,
    truth: FloatArray,
    raw: FloatArray,
    robot: Robot,
    model: RobotModel,
    retargets: Sequence[str],
    smoothing: Mapping[str, Any],
    raw_name: str = "kinect",
) -> dict[str, PoseRow]:
    rows = {raw_name: PoseRow(score(raw, truth), int(flips(raw, truth).sum()))}
    for name in retargets:
        d = drive(seq, robot, model, name, **smoothing)
        rows[name] = PoseRow(
            score(d.directions, truth),
            flips=int(flips(d.directions, truth).sum()),
            unreachable_arm_frames=int(d.batch.unreachable.sum()) if len(d.batch.unreachable) else 0,
            rejected_joints=int(d.batch.counters.rejected),
        )
    return rows


def _smoothing(
    filter_name: str, params: Mapping[str, Any] | None, joint_filter: str, joint_params: Mapping[str, Any] | None
) -> dict[str, Any]:
    return {
        "filter_name": filter_name,
        "params": dict(params or {}),
        "joint_filter": joint_filter,
        "joint_params": dict(joint_params or {}),
    }


# -- KERAAL: a Kinect against its Vicon -----------------------------------------------------------------------


def mocap_directions(vicon: SkeletonSequence, orientations: FloatArray) -> tuple[FloatArray, dict[str, float]]:
    """The Vicon's segment directions (T, 4, 3) in its pelvis target's frame, from functional joint centres,
    and the centres' residuals (m)."""
    skel, residuals = vicon_joint_skeleton(vicon, orientations)
    joints, conf = arm_joints(skel.positions, skel.confidence, skel.joint_set)
    segs = joints[:, SEG_END] - joints[:, SEG_START]
    pelvis = _rotations(orientations[:, vicon.joint_set.names.index("Hips")])
    dirs = unit(np.einsum("tji,tsj->tsi", pelvis, segs))
    ok = (np.minimum(conf[:, SEG_START], conf[:, SEG_END]) > 0) & np.isfinite(dirs).all(axis=-1)
    return np.where(ok[..., None], dirs, np.nan), residuals


def evaluate_pose_pair(
    kinect_path: str | Path,
    mocap_path: str | Path,
    robot: str | Path | Robot,
    retargets: Sequence[str] = ("kinematic", "paper"),
    filter_name: str = DEFAULT_FILTER,
    params: Mapping[str, Any] | None = None,
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> PosePairResult:
    """KERAAL: the robot's segments (each retargeter) and the raw Kinect's against the Vicon's (module doc)."""
    from telearm.formats import read_keraal_vicon, read_keraal_vicon_orientations, read_skeletons

    sensor = read_skeletons(kinect_path)
    vicon = read_keraal_vicon(mocap_path)
    orientations = read_keraal_vicon_orientations(mocap_path)
    mocap, residuals = mocap_directions(vicon, orientations)
    skel, _ = vicon_joint_skeleton(vicon, orientations)
    al = align(hand_height(to_canonical(sensor)), hand_height(skel))
    shift = al.lag_frames if np.isfinite(al.lag_frames) else 0.0
    mocap_k = unit(resample_index(mocap, len(sensor), shift=shift))
    raw = arm_pose(sensor.positions, sensor.confidence, sensor.joint_set).directions
    c = fit_rotation(raw, mocap_k)
    truth = unit(np.einsum("ij,tsj->tsi", c.as_matrix(), mocap_k))
    r, model = _robot_and_model(robot)
    rows = _rows(
        sensor, truth, raw, r, model, retargets, _smoothing(filter_name, params, joint_filter, joint_params)
    )
    return PosePairResult(
        sensor=str(kinect_path),
        mocap=str(mocap_path),
        robot=r.name,
        frames=len(sensor),
        alignment=al,
        torso_rotation_deg=float(np.degrees(c.magnitude())),
        joint_centre_residual_mm={k: 1000.0 * v for k, v in residuals.items()},
        filter_name=filter_name,
        rows=rows,
    )


# -- DHP19: exact mocap, the noise model on it, and the mocap as perfect input ------------------------------


def evaluate_pose_mocap_noise(
    path: str | Path,
    robot: str | Path | Robot,
    retargets: Sequence[str] = ("kinematic", "paper"),
    noise: str | KinectNoise = "paper",
    seed: int = 0,
    filter_name: str = DEFAULT_FILTER,
    params: Mapping[str, Any] | None = None,
) -> PoseNoiseResult:
    """DHP19 with the Kinect noise model: the robot's and the noisy skeleton's segments against the clean
    mocap's (one frame definition for both: no rotation fitted)."""
    from telearm.formats import read_dhp19

    clean = dhp19_skeleton(read_dhp19(path))
    model_noise = preset(noise) if isinstance(noise, str) else noise
    noisy = model_noise.apply(clean, np.random.default_rng([seed, 11]))
    truth = arm_pose(clean.positions, clean.confidence, clean.joint_set).directions
    raw = arm_pose(noisy.positions, noisy.confidence, noisy.joint_set).directions
    r, model = _robot_and_model(robot)
    rows = _rows(noisy, truth, raw, r, model, retargets, _smoothing(filter_name, params, "none", None), "noisy")
    return PoseNoiseResult(file=str(path), noise=str(noise), seed=seed, robot=r.name, frames=len(clean),
                           filter_name=filter_name, rows=rows)  # fmt: skip


def evaluate_perfect_input(
    seq: SkeletonSequence,
    robot: str | Path | Robot,
    retarget: str = "kinematic",
    filter_name: str = "none",
    params: Mapping[str, Any] | None = None,
) -> PerfectInputResult:
    """A mocap skeleton fed to the pipeline as it is: the robot's segments against that skeleton's own, on
    frames where the retargeter reached the pose (per arm), and the flips."""
    truth = arm_pose(seq.positions, seq.confidence, seq.joint_set).directions
    r, model = _robot_and_model(robot)
    d = drive(seq, r, model, retarget, filter_name, params)
    events = d.batch.unreachable
    reach = np.ones(truth.shape[:2], dtype=bool)
    if retarget == "kinematic":
        reach = np.repeat(_per_arm_reachable(d), 2, axis=1)
    all_frames = score(d.directions, truth)
    reachable = score(d.directions, truth, reach)
    return PerfectInputResult(
        source=seq.source,
        robot=r.name,
        retarget=retarget,
        filter_name=filter_name,
        frames=len(seq),
        reachable_share=float(reach.mean()),
        all_frames=all_frames,
        reachable=reachable,
        flips=int(flips(d.directions, truth).sum()),
        unreachable_arm_frames=int(events.sum()) if len(events) else 0,
    )


def _per_arm_reachable(d: Driven) -> NDArray[np.bool_]:
    """(T, 2) right, left: the retargeter reached that arm's pose this frame."""
    out = np.ones((len(d.batch.raw), 2), dtype=bool)
    for k, side in enumerate(("right", "left")):
        v = d.batch.events.get(f"unreachable.{side}")
        if v is not None:
            out[:, k] = np.asarray(v) == 0
    return out


# -- tables ---------------------------------------------------------------------------------------------------

#: Columns of the pose tables, in order.
POSE_KEYS: tuple[str, ...] = ("median_deg", "rms_deg", "p90_deg", "over_30", "n")


def row_label(name: str) -> str:
    """How a row of ``rows`` is named in tables."""
    return {"kinect": "raw Kinect segments (sensor floor)", "noisy": "raw noisy segments (sensor floor)"}.get(
        name, f"robot, {name} retargeter"
    )


def pose_rows(rows: Mapping[str, PoseRow], order: Sequence[str] | None = None) -> dict[str, dict[str, Any]]:
    """Table rows of an ``evaluate_pose_*`` result's ``rows``: per source, pooled then each segment."""
    names = list(order) if order else list(rows)
    names += [n for n in rows if n not in names]
    out: dict[str, dict[str, Any]] = {}
    for name in names:
        row = rows[name]
        out[f"{row_label(name)}: pooled"] = row.score.pooled.to_json() | row.extra()
        for seg, m in row.score.segments.items():
            out[f"    {name} {seg}"] = m.to_json()
    return out


def markdown_table(rows: Mapping[str, Mapping[str, Any]], keys: Sequence[str]) -> str:
    """A GitHub-markdown table of ``rows`` (one row each) and ``keys`` (one column each)."""
    keys = [k for k in keys if any(k in r for r in rows.values())]

    def cell(v: Any) -> str:
        if isinstance(v, float):
            return "nan" if v != v else f"{v:.2f}"
        return str(v)

    lines = ["| | " + " | ".join(keys) + " |", "| --- " * (len(keys) + 1) + "|"]
    for name, r in rows.items():
        lines.append("| " + name.strip() + " | " + " | ".join(cell(r.get(k, "")) for k in keys) + " |")
    return "\n".join(lines)

"""Real ground truth: Kinect against Vicon (KERAAL), mocap with the noise model (DHP19), and recordings with
no truth at all scored against a zero-phase reference of themselves (MSR Action3D, MSRC-12, ...).

Vicon arm angles (KERAAL). The ART targets sit on segments, not on joints: "Right Shoulder" on the shoulder
girdle, "Right Arm" on the upper arm, "Right Forearm" on the forearm, "Right Hand" on the hand. Each target
has a full pose (position and orientation), so the joint between two neighbouring targets is found where it
is, functionally: the point fixed in both targets' frames over the whole recording (SCoRE, Ehrig et al.,
J. Biomech. 39, 2006: least squares over ``R_a c_a + t_a = R_b c_b + t_b``, one ``c`` per target). Shoulder
= shoulder-girdle target x upper-arm target, elbow = upper arm x forearm, wrist = forearm x hand. How well
the two targets agree on each centre is ``functional_centre``'s residual, reported with the truth, so a bad
fit shows. Chest and hips targets stand for
SpineShoulder and SpineBase, so the VA's torso compensation works as on the Kinect (the hip centres are not
used: the subject sits, and the thigh targets move too little to fix them).

``vicon_arm_skeleton`` builds stand-ins that need no orientations: directions from target to target, elbow
= shoulder + 2 (arm - shoulder), wrist = elbow + (hand - forearm). They carry the targets' offsets from the
bones, which is why the truth uses the functional centres.

Only defined angles are scored: a paper angle is measured on a 2-D projection of its segment, and where that
projection is short (Gamma with the forearm hanging down, Beta with the arm pointing forward) the angle is
not defined, two systems' joint definitions put it anywhere, and its error says nothing about the sensor or
the filter. The truth is NaN (unscored) where its projection keeps less than ``DEFINED_RATIO`` of the
segment's length. The same holds for DHP19 with the noise model (``defined_angles``): there the truth is
exact, but near zero projection a few centimetres of joint noise turn the measured angle anywhere, so an
undefined channel would score the noise's geometry, not the filter.

Time alignment (no timestamps): the mocap is resampled onto the Kinect's frame count over the same span, then
the residual delay is the cross-correlation peak of hand height (the mean of both hands' y); the peak's value
is reported as the alignment quality.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.signal import butter, filtfilt
from scipy.spatial.transform import Rotation

from telearm.angles import PAPER_CHANNELS, AngleSequence
from telearm.evaluation.metrics import jitter_residual, lag_xcorr, metrics
from telearm.evaluation.mocap_check import warn_arm_findings
from telearm.evaluation.noise import KinectNoise, preset
from telearm.evaluation.results import (
    Alignment,
    ChannelScores,
    FileResult,
    KeraalTruth,
    Metrics,
    MocapNoiseResult,
    PairResult,
    PairSeries,
)
from telearm.evaluation.smoothing import smoothed
from telearm.skeleton import CANONICAL, CANONICAL_JOINTS, SkeletonSequence, to_canonical
from telearm.vectorize import make_vectorizer
from telearm.vectorize.paper import PaperVectorizer

FloatArray = NDArray[np.float64]

#: DHP19 files (../shared/data/mocap/dhp19) per split, for tuning on some and reporting on the others.
DHP19_SPLITS: dict[str, tuple[str, ...]] = {
    "train": ("S1_1_1.mat", "S1_1_2.mat"),
    "test": ("S1_1_3.mat", "S1_1_4.mat"),
}


#: KERAAL has one pair: its frames are split in time (fractions of the recording). The filter always runs over
#: the whole recording; only the frames of the split are scored.
KERAAL_SPLITS: dict[str, tuple[float, float]] = {"all": (0.0, 1.0), "train": (0.0, 0.5), "test": (0.5, 1.0)}

#: Score a truth angle only where its projection keeps at least this fraction of the segment's length: the
#: segment is then at least 19.5 degrees off the axis the projection drops, and a joint error of a twentieth
#: of the segment moves the angle by at most about 9 degrees (instead of anything, at 0).
DEFINED_RATIO = 1.0 / 3.0

#: Target pairs whose common joint is each canonical joint (module doc), per side.
_FUNCTIONAL_JOINTS = (("Shoulder", "Shoulder", "Arm"), ("Elbow", "Arm", "Forearm"), ("Wrist", "Forearm", "Hand"))


def _canonical(n: int) -> tuple[FloatArray, FloatArray]:
    return np.full((n, len(CANONICAL_JOINTS), 3), np.nan), np.zeros((n, len(CANONICAL_JOINTS)))


def functional_centre(
    pos_a: FloatArray, rot_a: FloatArray, pos_b: FloatArray, rot_b: FloatArray
) -> tuple[FloatArray, float]:
    """The joint between two rigid bodies, (N, 3), and the RMS distance (m) at which they disagree on it.

    ``pos_*`` (N, 3) and ``rot_*`` (N, 3, 3) are each body's pose per frame (rotation: body axes to world).
    SCoRE: the local offsets ``c_a``, ``c_b`` minimising ``sum |R_a c_a + t_a - R_b c_b - t_b|^2`` over the
    frames where both are finite, by linear least squares; the centre is the mean of the two world points.
    Rows with a missing pose are NaN. Needs motion in the joint: with none, every point along the bodies'
    common axis fits and the offsets are the least-norm ones.
    """
    ok = np.isfinite(pos_a).all(1) & np.isfinite(pos_b).all(1)
    ok &= np.isfinite(rot_a).all((1, 2)) & np.isfinite(rot_b).all((1, 2))
    out = np.full(pos_a.shape, np.nan)
    if ok.sum() < 2:
        return out, float("nan")
    n = int(ok.sum())
    a = np.concatenate([rot_a[ok], -rot_b[ok]], axis=2).reshape(3 * n, 6)
    offsets = np.linalg.lstsq(a, (pos_b[ok] - pos_a[ok]).reshape(3 * n), rcond=None)[0]
    wa = np.einsum("nij,j->ni", rot_a[ok], offsets[:3]) + pos_a[ok]
    wb = np.einsum("nij,j->ni", rot_b[ok], offsets[3:]) + pos_b[ok]
    out[ok] = 0.5 * (wa + wb)
    return out, float(np.sqrt(np.mean(np.sum((wa - wb) ** 2, axis=1))))


def _rotations(quaternions: FloatArray) -> FloatArray:
    """(N, 4) ``(x, y, z, w)`` quaternions as (N, 3, 3) matrices; NaN where a quaternion is zero or NaN."""
    q = np.asarray(quaternions, dtype=np.float64)
    norm = np.linalg.norm(q, axis=1)
    ok = np.isfinite(norm) & (norm > 1e-9)
    out = np.full((len(q), 3, 3), np.nan)
    if ok.any():
        out[ok] = Rotation.from_quat(q[ok]).as_matrix()
    return out


def _targets(vicon: SkeletonSequence) -> Callable[[str], tuple[FloatArray, FloatArray]]:
    """Look-up of one target's positions (NaN where untracked) and confidences."""

    def target(name: str) -> tuple[FloatArray, FloatArray]:
        i = vicon.joint_set.names.index(name)
        ok = vicon.confidence[:, i] > 0
        return np.where(ok[:, None], vicon.positions[:, i], np.nan), vicon.confidence[:, i]

    return target


def _skeleton(
    vicon: SkeletonSequence, joints: dict[str, tuple[FloatArray, FloatArray]], how: str
) -> SkeletonSequence:
    """A canonical skeleton of ``joints`` (name -> positions, confidences) plus the torso and head stand-ins."""
    pos, conf = _canonical(len(vicon))
    target = _targets(vicon)
    for canon, own in (("SpineShoulder", "Chest"), ("SpineBase", "Hips"), ("Head", "Head")):
        joints[canon] = target(own)
    for name, (p, c) in joints.items():
        k = CANONICAL.index(name)
        pos[:, k] = p
        conf[:, k] = np.where(np.isfinite(p).all(axis=1), c, 0.0)
    return SkeletonSequence(vicon.timestamps, pos, conf, CANONICAL, f"{vicon.source} ({how})")


def vicon_arm_skeleton(vicon: SkeletonSequence) -> SkeletonSequence:
    """Stand-ins that need no target orientations: elbows and wrists placed from target-to-target directions
    (module doc)."""
    target = _targets(vicon)
    joints = {}
    for side in ("Right", "Left"):
        s, cs = target(f"{side}Shoulder")
        a, ca = target(f"{side}Arm")
        f, cf = target(f"{side}Forearm")
        h, ch = target(f"{side}Hand")
        elbow = s + 2.0 * (a - s)
        joints[f"Shoulder{side}"] = (s, cs)
        joints[f"Elbow{side}"] = (elbow, np.minimum(cs, ca))
        joints[f"Wrist{side}"] = (elbow + (h - f), np.minimum(cf, ch))
        joints[f"Hand{side}"] = (h, ch)
    return _skeleton(vicon, joints, "arm stand-ins")


def vicon_joint_skeleton(
    vicon: SkeletonSequence, orientations: FloatArray
) -> tuple[SkeletonSequence, dict[str, float]]:
    """A canonical skeleton with functional shoulder, elbow and wrist centres from KERAAL's target poses
    (``orientations`` (T, 17, 4), module doc), and each centre's residual in metres."""
    target = _targets(vicon)
    joints = {}
    residuals: dict[str, float] = {}
    for side in ("Right", "Left"):
        joints[f"Hand{side}"] = target(f"{side}Hand")
        for joint, first, second in _FUNCTIONAL_JOINTS:
            (p1, c1), (p2, c2) = target(f"{side}{first}"), target(f"{side}{second}")
            q1 = orientations[:, vicon.joint_set.names.index(f"{side}{first}")]
            q2 = orientations[:, vicon.joint_set.names.index(f"{side}{second}")]
            centre, residuals[f"{joint}{side}"] = functional_centre(p1, _rotations(q1), p2, _rotations(q2))
            joints[f"{joint}{side}"] = (centre, np.minimum(c1, c2))
    skeleton = _skeleton(vicon, joints, "functional joint centres")
    warn_arm_findings(skeleton, residuals)  # swapped targets (mocap_check): a warning that names them
    return skeleton, residuals


def _angles_and_ratios(
    truth: SkeletonSequence, vectorizer: PaperVectorizer | None
) -> tuple[FloatArray, FloatArray]:
    va = vectorizer or PaperVectorizer()
    return va.sequence(truth).values, va.projection_ratios(truth.positions, truth.confidence, truth.joint_set)


def _where_defined(values: FloatArray, ratio: FloatArray) -> FloatArray:
    with np.errstate(invalid="ignore"):
        return np.where(ratio >= DEFINED_RATIO, values, np.nan)


def defined_angles(truth: SkeletonSequence, vectorizer: PaperVectorizer | None = None) -> FloatArray:
    """The VA's angles of ``truth`` at its own frames, NaN where an angle is not defined enough to score (its
    projection ratio below ``DEFINED_RATIO``): the truth of a mocap recording the noise model is applied to."""
    return _where_defined(*_angles_and_ratios(truth, vectorizer))


def defined_truth(
    truth: SkeletonSequence, n_out: int, shift: float = 0.0, vectorizer: PaperVectorizer | None = None
) -> FloatArray:
    """The VA's angles of ``truth`` resampled onto ``n_out`` frames (``resample_index``), NaN where an angle
    is not defined enough to score (its resampled projection ratio below ``DEFINED_RATIO``)."""
    values, ratio = _angles_and_ratios(truth, vectorizer)
    return _where_defined(resample_index(values, n_out, shift=shift), resample_index(ratio, n_out, shift))


def keraal_truth(sensor: SkeletonSequence, mocap_path: str | Path) -> tuple[FloatArray, KeraalTruth]:
    """The KERAAL Vicon's defined paper angles on the sensor's frames, and how they were obtained: the
    alignment (lag, peak), the joint centres' residuals, the fraction of frames scored per channel."""
    from telearm.formats import read_keraal_vicon, read_keraal_vicon_orientations

    vicon, residuals = vicon_joint_skeleton(
        read_keraal_vicon(mocap_path), read_keraal_vicon_orientations(mocap_path)
    )
    al = align(hand_height(to_canonical(sensor)), hand_height(vicon))
    shift = al.lag_frames if np.isfinite(al.lag_frames) else 0.0
    truth = defined_truth(vicon, len(sensor), shift)
    info = KeraalTruth(
        alignment=al,
        mocap_frames=len(vicon),
        joint_centre_residual_mm={k: 1000.0 * v for k, v in residuals.items()},
        defined_fraction={c: float(np.isfinite(truth[:, k]).mean()) for k, c in enumerate(PAPER_CHANNELS)},
    )
    return truth, info


def resample_index(values: FloatArray, n_out: int, shift: float = 0.0, max_gap: float = 2.0) -> FloatArray:
    """Rows of ``values`` (N, ...) resampled onto ``n_out`` frames spanning the same interval, delayed by
    ``shift`` output frames (out[i] = values at output time i - shift); NaN outside the span, and NaN between
    two valid source rows more than ``max_gap`` frames apart (the default, 2, bridges one missing row
    linearly; a longer gap would be a made-up truth). Valid rows themselves are always kept."""
    v = np.asarray(values, dtype=np.float64)
    n = v.shape[0]
    pos = (np.arange(n_out) - shift) * (n - 1) / max(n_out - 1, 1)
    flat = v.reshape(n, -1)
    out = np.full((n_out, flat.shape[1]), np.nan)
    src = np.arange(n)
    for k in range(flat.shape[1]):
        ok = np.isfinite(flat[:, k])
        if ok.sum() >= 2:
            xs = src[ok]
            out[:, k] = np.interp(pos, xs, flat[ok, k], left=np.nan, right=np.nan)
            j = np.clip(np.searchsorted(xs, pos), 1, len(xs) - 1)  # xs[j - 1] < pos <= xs[j] inside the span
            inside = (pos > xs[j - 1]) & (pos < xs[j])  # strictly between the two valid rows
            out[(xs[j] - xs[j - 1] > max_gap) & inside, k] = np.nan
    return out.reshape((n_out, *v.shape[1:]))


def align(target: FloatArray, other: FloatArray, max_lag: int = 30) -> Alignment:
    """Delay (target frames) of ``target`` behind ``other`` after resampling ``other`` onto its frame count,
    and the cross-correlation peak (1 = perfect)."""
    rs = resample_index(other, len(target))
    lag, peak = lag_xcorr(np.asarray(target, dtype=np.float64), rs, max_lag)
    return Alignment(lag, peak)


def hand_height(seq: SkeletonSequence) -> FloatArray:
    """Mean height (y) of the two hands (wrists where a set has no hands, as BlazePose), NaN where neither is
    usable: a clear signal every sensor sees."""
    ys = []
    for side in ("Right", "Left"):
        name = f"Hand{side}" if np.any(seq.joint_confidence(f"Hand{side}") > 0) else f"Wrist{side}"
        p, c = seq.joint(name), seq.joint_confidence(name)
        ys.append(np.where(c > 0, p[:, 1], np.nan))
    y = np.stack(ys)
    out = np.full(len(seq), np.nan)
    ok = np.isfinite(y).any(axis=0)
    out[ok] = np.nanmean(y[:, ok], axis=0)
    return out


def _score_channels(est: AngleSequence, truth: FloatArray, fps: float) -> ChannelScores:
    return ChannelScores({c: metrics(est.values[:, k], truth[:, k], fps=fps) for k, c in enumerate(est.channels)})


def evaluate_pair(
    kinect_path: str | Path,
    mocap_path: str | Path,
    filter_name: str = "paper-lkf",
    params: Mapping[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    kinect: SkeletonSequence | None = None,
    split: str = "all",
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> PairResult:
    """A sensor recording (Kinect v2 or BlazePose) scored against the KERAAL Vicon, raw VA and filtered.

    ``split`` (KERAAL_SPLITS) scores only that part of the recording, for tuning on one half and reporting
    on the other."""
    from telearm.formats import read_skeletons

    sensor = kinect if kinect is not None else read_skeletons(kinect_path)
    truth, info = keraal_truth(sensor, mocap_path)
    if progress:
        progress(f"read {len(sensor)} sensor frames and {info.mocap_frames} mocap frames")
    va = make_vectorizer("paper")
    raw = va.sequence(sensor)
    filtered = smoothed(sensor, raw, va, filter_name, params, joint_filter, joint_params)
    dt = np.diff(sensor.timestamps)
    fps = float(1.0 / np.median(dt)) if dt.size and np.median(dt) > 0 else 30.0
    lo, hi = KERAAL_SPLITS[split]
    keep = np.zeros(len(sensor), dtype=bool)
    keep[round(lo * len(sensor)) : round(hi * len(sensor))] = True
    truth = np.where(keep[:, None], truth, np.nan)
    defined = {c: float(np.isfinite(truth[keep, k]).mean()) for k, c in enumerate(PAPER_CHANNELS)}
    return PairResult(
        split=split,
        sensor=str(kinect_path),
        mocap=str(mocap_path),
        frames=len(sensor),
        truth=replace(info, defined_fraction=defined),
        filter_name=filter_name,
        params=dict(params or {}),
        joint_filter=joint_filter,
        joint_params=dict(joint_params or {}),
        raw=_score_channels(raw, truth, fps),
        filtered=_score_channels(filtered, truth, fps),
        series=PairSeries(truth, raw.values, filtered.values, raw.channels),
    )


def dhp19_skeleton(seq: SkeletonSequence, fps: float = 30.0, distance: float = 2.0) -> SkeletonSequence:
    """DHP19 mocap as a canonical skeleton at ``fps``, hips ``distance`` m in front of a virtual sensor.

    DHP19 has hand markers but no wrists: the wrist stands on the hand marker (the forearm direction is
    elbow -> hand). Mid-shoulders and mid-hips stand for SpineShoulder and SpineBase.
    """
    c = to_canonical(seq)
    pos = c.positions.copy()
    conf = c.confidence.copy()
    idx = CANONICAL.index
    for side in ("Right", "Left"):
        pos[:, idx(f"Wrist{side}")] = pos[:, idx(f"Hand{side}")]
        conf[:, idx(f"Wrist{side}")] = conf[:, idx(f"Hand{side}")]
    for name, (a, b) in {
        "SpineShoulder": ("ShoulderLeft", "ShoulderRight"),
        "SpineBase": ("HipLeft", "HipRight"),
    }.items():
        pos[:, idx(name)] = 0.5 * (pos[:, idx(a)] + pos[:, idx(b)])
        conf[:, idx(name)] = np.minimum(conf[:, idx(a)], conf[:, idx(b)])
    pos = np.where(conf[..., None] > 0, pos, np.nan)
    t = c.timestamps
    n_out = int(np.floor((t[-1] - t[0]) * fps)) + 1
    t_out = t[0] + np.arange(n_out) / fps
    flat = pos.reshape(len(t), -1)
    out = np.full((n_out, flat.shape[1]), np.nan)
    for k in range(flat.shape[1]):
        ok = np.isfinite(flat[:, k])
        if ok.sum() >= 2:
            out[:, k] = np.interp(t_out, t[ok], flat[ok, k], left=np.nan, right=np.nan)
    joints = out.reshape(n_out, len(CANONICAL_JOINTS), 3)
    base = np.nanmean(joints[:, idx("SpineBase")], axis=0)
    joints = joints - base + np.array([0.0, 0.0, distance])
    conf_out = np.isfinite(joints).all(axis=-1).astype(np.float64)
    return SkeletonSequence(t_out - t_out[0], joints, conf_out, CANONICAL, seq.source + f" @ {fps:g}/s")


def evaluate_mocap_noise(
    path: str | Path,
    filter_name: str = "paper-lkf",
    params: Mapping[str, Any] | None = None,
    noise: str | KinectNoise = "paper",
    seed: int = 0,
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> MocapNoiseResult:
    """DHP19 motion: exact angles from the mocap, the Kinect noise model on the positions, raw and filtered;
    scored where the clean angle is defined (``defined_angles``: some DHP19 takes hold a forearm straight down
    throughout, so one Gamma is undefined on every frame)."""
    from telearm.formats import read_dhp19

    clean = dhp19_skeleton(read_dhp19(path))
    model = preset(noise) if isinstance(noise, str) else noise
    noisy = model.apply(clean, np.random.default_rng([seed, 11]))
    va = PaperVectorizer()
    truth = defined_angles(clean, va)
    raw = va.sequence(noisy)
    filtered = smoothed(noisy, raw, va, filter_name, params, joint_filter, joint_params)
    return MocapNoiseResult(
        file=str(path),
        frames=len(clean),
        defined_fraction={c: float(np.isfinite(truth[:, k]).mean()) for k, c in enumerate(raw.channels)},
        raw=_score_channels(raw, truth, 30.0),
        filtered=_score_channels(filtered, truth, 30.0),
    )


def zero_phase_reference(values: FloatArray, fps: float, cutoff_hz: float = 2.0, order: int = 2) -> FloatArray:
    """Offline reference: Butterworth low-pass run forwards and backwards (scipy.signal.filtfilt), per channel.

    Gaps (NaN) are bridged by linear interpolation for the reference only; they stay NaN in the output.
    """
    v = np.asarray(values, dtype=np.float64)
    b, a = butter(order, cutoff_hz / (0.5 * fps))
    out = np.full(v.shape, np.nan)
    idx = np.arange(v.shape[0])
    for k in range(v.shape[1]):
        ok = np.isfinite(v[:, k])
        if ok.sum() < 3 * max(len(a), len(b)) + 1:
            continue
        filled = np.interp(idx, idx[ok], v[ok, k])
        out[:, k] = np.where(ok, filtfilt(b, a, filled), np.nan)
    return out


def evaluate_file(
    path: str | Path,
    filter_name: str = "paper-lkf",
    params: Mapping[str, Any] | None = None,
    cutoff_hz: float = 2.0,
    seq: SkeletonSequence | None = None,
    joint_filter: str = "none",
    joint_params: Mapping[str, Any] | None = None,
) -> FileResult:
    """A recording without truth: jitter of raw and filtered, and the filter's lag, against the reference."""
    from telearm.formats import read_skeletons

    s = seq if seq is not None else read_skeletons(path)
    va = make_vectorizer("paper")
    raw = va.sequence(s)
    dt = np.diff(s.timestamps)
    fps = float(1.0 / np.median(dt[dt > 0])) if np.any(dt > 0) else 30.0
    ref = zero_phase_reference(raw.values, fps, cutoff_hz)
    filtered = smoothed(s, raw, va, filter_name, params, joint_filter, joint_params)
    channels: dict[str, Metrics] = {}
    for k, c in enumerate(raw.channels):
        m = metrics(filtered.values[:, k], ref[:, k], fps=fps, max_lag=int(fps))
        m["jitter_deg"] = jitter_residual(filtered.values[:, k], ref[:, k])
        m["jitter_raw_deg"] = jitter_residual(raw.values[:, k], ref[:, k])
        channels[c] = m
    return FileResult(file=str(path), frames=len(s), fps=fps, cutoff_hz=cutoff_hz, channels=channels)

"""What the evaluations return, as typed values, and the JSON each one is written as.

``runner.evaluate``, ``groundtruth.evaluate_*`` and ``pose_fidelity.evaluate_*`` return these; the CLI's
``--json``, the report and the benches write ``to_json()``. The JSON's keys and their order are a file format
that scripts read, so each ``to_json`` spells them out rather than deriving them from the field names.
One channel's metrics stay a flat mapping (``Metrics``): its keys are ``metrics.metrics``'s, one per metric,
and tables pick columns from it by name.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

#: One channel's metrics (``metrics.metrics``): metric name -> value.
Metrics = dict[str, float]
#: A JSON object as ``json.dumps`` takes it.
JsonObject = dict[str, Any]


# -- angles against a truth (runner, groundtruth) ---------------------------------------------------------------


@dataclass(frozen=True)
class Alignment:
    """How a sensor recording was aligned in time to its mocap: the residual delay and how well they agree."""

    #: delay of the sensor behind the mocap, sensor frames (NaN when no peak was found)
    lag_frames: float
    #: cross-correlation peak of the aligned signals (1 = perfect)
    peak: float

    def to_json(self) -> JsonObject:
        return {"lag_frames": self.lag_frames, "peak": self.peak}


@dataclass(frozen=True)
class ChannelScores:
    """One series (raw or filtered) scored channel by channel."""

    channels: dict[str, Metrics]

    def to_json(self) -> JsonObject:
        return {"channels": self.channels}


@dataclass(frozen=True)
class ScenarioScores:
    """One series scored on a synthetic scenario: per channel, and ``overall`` over the primary channels."""

    overall: Metrics
    channels: dict[str, Metrics]

    def to_json(self) -> JsonObject:
        return {"overall": self.overall, "channels": self.channels}


@dataclass(frozen=True)
class ScenarioResult:
    """``runner.evaluate``: a filter on a synthetic scenario over some seeds, raw VA beside it."""

    scenario: str
    filter_name: str
    params: dict[str, Any]
    joint_filter: str
    joint_params: dict[str, Any]
    #: the noise preset's name, or the model's parameters when a model was given
    noise: str | dict[str, float]
    seeds: tuple[int, ...]
    #: the channels ``overall`` averages (the scenario's swept ones)
    primary: tuple[str, ...]
    raw: ScenarioScores
    filtered: ScenarioScores

    def to_json(self) -> JsonObject:
        return {
            "scenario": self.scenario,
            "filter": self.filter_name,
            "params": self.params,
            "joint_filter": self.joint_filter,
            "joint_params": self.joint_params,
            "noise": self.noise,
            "seeds": list(self.seeds),
            "primary": list(self.primary),
            "raw": self.raw.to_json(),
            "filtered": self.filtered.to_json(),
        }


@dataclass(frozen=True)
class KeraalTruth:
    """How the KERAAL Vicon truth was obtained (``groundtruth.keraal_truth``), reported with every score."""

    alignment: Alignment
    mocap_frames: int
    #: per functional joint centre, the RMS distance (mm) at which its two targets disagree on it
    joint_centre_residual_mm: dict[str, float]
    #: per channel, the share of frames where the truth angle is defined (scored)
    defined_fraction: dict[str, float]

    def to_json(self) -> JsonObject:
        return {
            "alignment": self.alignment.to_json(),
            "mocap_frames": self.mocap_frames,
            "joint_centre_residual_mm": self.joint_centre_residual_mm,
            "defined_fraction": self.defined_fraction,
        }


@dataclass(frozen=True)
class PairSeries:
    """The angle series a pair was scored on (frames x channels, degrees), for plots."""

    truth: FloatArray
    raw: FloatArray
    filtered: FloatArray
    channels: tuple[str, ...]

    def to_json(self) -> JsonObject:
        return {
            "truth": self.truth.tolist(),
            "raw": self.raw.tolist(),
            "filtered": self.filtered.tolist(),
            "channels": list(self.channels),
        }


@dataclass(frozen=True)
class PairResult:
    """``groundtruth.evaluate_pair``: a sensor recording against the KERAAL Vicon, raw VA and filtered."""

    split: str
    sensor: str
    mocap: str
    frames: int
    truth: KeraalTruth
    filter_name: str
    params: dict[str, Any]
    joint_filter: str
    joint_params: dict[str, Any]
    raw: ChannelScores
    filtered: ChannelScores
    series: PairSeries

    def to_json(self) -> JsonObject:
        return {
            "split": self.split,
            "sensor": self.sensor,
            "mocap": self.mocap,
            "frames": self.frames,
            **self.truth.to_json(),
            "filter": self.filter_name,
            "params": self.params,
            "joint_filter": self.joint_filter,
            "joint_params": self.joint_params,
            "raw": self.raw.to_json(),
            "filtered": self.filtered.to_json(),
            "series": self.series.to_json(),
        }


@dataclass(frozen=True)
class MocapNoiseResult:
    """``groundtruth.evaluate_mocap_noise``: DHP19 mocap with the noise model, raw VA and filtered."""

    file: str
    frames: int
    defined_fraction: dict[str, float]
    raw: ChannelScores
    filtered: ChannelScores

    def to_json(self) -> JsonObject:
        return {
            "file": self.file,
            "frames": self.frames,
            "defined_fraction": self.defined_fraction,
            "raw": self.raw.to_json(),
            "filtered": self.filtered.to_json(),
        }


@dataclass(frozen=True)
class FileResult:
    """``groundtruth.evaluate_file``: a recording without truth, against a zero-phase reference of itself."""

    file: str
    frames: int
    fps: float
    cutoff_hz: float
    #: the filter's metrics against the reference, plus ``jitter_deg`` and ``jitter_raw_deg``
    channels: dict[str, Metrics]

    def to_json(self) -> JsonObject:
        return {
            "file": self.file,
            "frames": self.frames,
            "fps": self.fps,
            "cutoff_hz": self.cutoff_hz,
            "channels": self.channels,
        }


@dataclass(frozen=True)
class LkfGridPoint:
    """One point of ``calibrate.calibrate_lkf``'s grid: the paper LKF's parameters, the mean accuracy and lag
    they reach on Fig. 6 (train seeds)."""

    ExpM: float
    Err: float
    window: int
    accuracy: float
    lag_frames: float

    def to_json(self) -> JsonObject:
        return {
            "ExpM": self.ExpM,
            "Err": self.Err,
            "window": self.window,
            "accuracy": self.accuracy,
            "lag_frames": self.lag_frames,
        }


# -- segment directions against mocap (pose_fidelity) ---------------------------------------------------------


@dataclass(frozen=True)
class ErrorSummary:
    """Angle errors (degrees) summarised: median, RMS, p90, the share over 30 degrees; ``n`` frames scored."""

    median_deg: float
    rms_deg: float
    p90_deg: float
    over_30: float
    n: int

    def to_json(self) -> JsonObject:
        return {
            "median_deg": self.median_deg,
            "rms_deg": self.rms_deg,
            "p90_deg": self.p90_deg,
            "over_30": self.over_30,
            "n": self.n,
        }


@dataclass(frozen=True)
class PoseScore:
    """Segment directions against the truth: pooled and per segment; ``n_nan`` missing where the truth is
    valid."""

    pooled: ErrorSummary
    n_nan: int
    segments: dict[str, ErrorSummary]

    def to_json(self) -> JsonObject:
        return {
            "pooled": self.pooled.to_json(),
            "n_nan": self.n_nan,
            "segments": {s: e.to_json() for s, e in self.segments.items()},
        }


@dataclass(frozen=True)
class PoseRow:
    """One source of segments (the raw sensor, or the robot driven by one retargeter) and its score."""

    score: PoseScore
    #: frames where the segment jumped while the operator's held (``pose_fidelity.flips``)
    flips: int
    #: robot rows only: arm-frames the retargeter could not reach, and joints the safety rules rejected
    unreachable_arm_frames: int | None = None
    rejected_joints: int | None = None

    def extra(self) -> JsonObject:
        """The row's counts beside its score, as table columns."""
        out: JsonObject = {"flips": self.flips}
        if self.unreachable_arm_frames is not None:
            out["unreachable_arm_frames"] = self.unreachable_arm_frames
        if self.rejected_joints is not None:
            out["rejected_joints"] = self.rejected_joints
        return out

    def to_json(self) -> JsonObject:
        return self.score.to_json() | self.extra()


def _rows_json(rows: dict[str, PoseRow]) -> JsonObject:
    return {name: row.to_json() for name, row in rows.items()}


@dataclass(frozen=True)
class PosePairResult:
    """``pose_fidelity.evaluate_pose_pair``: KERAAL, the robot's and the raw Kinect's segments against the
    Vicon's."""

    sensor: str
    mocap: str
    robot: str
    frames: int
    alignment: Alignment
    #: the one constant rotation fitted between the two torso definitions
    torso_rotation_deg: float
    joint_centre_residual_mm: dict[str, float]
    filter_name: str
    rows: dict[str, PoseRow]

    def to_json(self) -> JsonObject:
        return {
            "kind": "pair",
            "sensor": self.sensor,
            "mocap": self.mocap,
            "robot": self.robot,
            "frames": self.frames,
            "alignment": self.alignment.to_json(),
            "torso_rotation_deg": self.torso_rotation_deg,
            "joint_centre_residual_mm": self.joint_centre_residual_mm,
            "filter": self.filter_name,
            "rows": _rows_json(self.rows),
        }


@dataclass(frozen=True)
class PoseNoiseResult:
    """``pose_fidelity.evaluate_pose_mocap_noise``: DHP19 with the noise model, against the clean mocap."""

    file: str
    noise: str
    seed: int
    robot: str
    frames: int
    filter_name: str
    rows: dict[str, PoseRow]

    def to_json(self) -> JsonObject:
        return {
            "kind": "mocap-noise",
            "file": self.file,
            "noise": self.noise,
            "seed": self.seed,
            "robot": self.robot,
            "frames": self.frames,
            "filter": self.filter_name,
            "rows": _rows_json(self.rows),
        }


@dataclass(frozen=True)
class PerfectInputResult:
    """``pose_fidelity.evaluate_perfect_input``: a mocap skeleton fed to the pipeline as it is."""

    source: str
    robot: str
    retarget: str
    filter_name: str
    frames: int
    #: the share of arm-frames the retargeter reached (``reachable`` is scored on those)
    reachable_share: float
    all_frames: PoseScore
    reachable: PoseScore
    flips: int
    unreachable_arm_frames: int

    def to_json(self) -> JsonObject:
        return {
            "kind": "perfect",
            "source": self.source,
            "robot": self.robot,
            "retarget": self.retarget,
            "filter": self.filter_name,
            "frames": self.frames,
            "reachable_share": self.reachable_share,
            "all": self.all_frames.to_json(),
            "reachable": self.reachable.to_json(),
            "flips": self.flips,
            "unreachable_arm_frames": self.unreachable_arm_frames,
        }

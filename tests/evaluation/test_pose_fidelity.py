"""Pose fidelity: FK of the commands sent against mocap, the torso rotation fit, flips, the CLI columns."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from telearm.cli import main
from telearm.evaluation.groundtruth import vicon_joint_skeleton
from telearm.evaluation.pose_fidelity import (
    angle_deg,
    evaluate_perfect_input,
    evaluate_pose_pair,
    fit_rotation,
    flips,
    robot_directions,
    summarise,
)
from telearm.formats import read_keraal_vicon, read_keraal_vicon_orientations, read_skeletons
from telearm.kinematics import load_robot_model
from telearm.pose import arm_pose, direction_columns
from telearm.servo import load_robot

ROOT = Path(__file__).resolve().parents[2]
ROBOT = ROOT / "robots" / "telebot.toml"
KINECT = ROOT / "data" / "keraal" / "G3-Kinect-CTK-P1T1-Unknown-C-0.txt"
VICON = ROOT / "data" / "keraal" / "G3-Vicon-CTK-P1T1-Unknown-C-0.txt"


def test_robot_directions_at_the_rest_pose_hang_down_and_nan_before_any_command() -> None:
    robot = load_robot(ROBOT)
    model = load_robot_model(robot)
    zero = model.joints_to_servo({s: a.zero for s, a in model.arms.items()})
    d = robot_directions(model, np.stack([zero, np.full_like(zero, np.nan)]))
    np.testing.assert_allclose(d[0], [[0, -1, 0]] * 4, atol=1e-12)
    assert np.isnan(d[1]).all()


def test_fit_rotation_recovers_a_known_rotation_and_flips_are_counted() -> None:
    rng = np.random.default_rng(3)
    moving = rng.normal(size=(50, 4, 3))
    moving /= np.linalg.norm(moving, axis=-1, keepdims=True)
    c = Rotation.from_euler("xyz", [170.0, 10.0, -30.0], degrees=True)
    ref = c.apply(moving.reshape(-1, 3)).reshape(moving.shape)
    ref[3, 1] = np.nan  # a missing pair is skipped
    assert (fit_rotation(ref, moving) * c.inv()).magnitude() < 1e-9
    operator = np.repeat(moving[:1], 6, axis=0)  # holding still
    robot = operator.copy()
    robot[3, 0] = -robot[3, 0]  # one frame the robot's upper arm turns round: two jumps (there and back)
    assert flips(robot, operator).tolist() == [2, 0, 0, 0]
    assert summarise(np.array([0.0, 10.0, 40.0, np.nan])).over_30 == pytest.approx(1 / 3)


def test_keraal_ctk_kinematic_beats_the_paper_and_the_sensor_floor_on_rms_and_p90() -> None:
    # The claims, measured on the take shipped with the project (docs/results.md has the numbers).
    res = evaluate_pose_pair(KINECT, VICON, ROBOT)
    rows = res.rows
    kin, raw, paper = rows["kinematic"].score.pooled, rows["kinect"].score.pooled, rows["paper"].score.pooled
    assert kin.n == raw.n == paper.n == 4 * 196  # every frame with a valid mocap pose, four segments
    assert kin.rms_deg < raw.rms_deg and kin.p90_deg < raw.p90_deg
    assert paper.median_deg > 3 * kin.median_deg and paper.over_30 > 0.5  # the folds
    assert rows["kinematic"].flips == 0 and rows["paper"].flips > 0


def test_the_mocap_itself_as_perfect_input_is_reproduced_where_reachable() -> None:
    vicon, _ = vicon_joint_skeleton(read_keraal_vicon(VICON), read_keraal_vicon_orientations(VICON))
    res = evaluate_perfect_input(vicon, ROBOT, "kinematic", "none")
    assert res.reachable.pooled.rms_deg <= 2.0 and res.flips == 0
    assert 0.5 < res.reachable_share < 1.0  # Telebot's elbow bends 90 degrees: hands to the face are out


def test_angles_writes_operator_and_robot_directions(tmp_path: Path) -> None:
    out = tmp_path / "a.csv"
    assert main(["angles", "--input", str(KINECT), "--out", str(out), "--filter", "none"]) == 0
    rows = list(csv.DictReader(out.open()))
    for prefix in ("operator", "robot"):
        assert all(c in rows[0] for c in direction_columns(prefix))
    seq = read_skeletons(KINECT)
    want = arm_pose(seq.positions, seq.confidence, seq.joint_set).flat()
    got = np.array([[float(r[c]) for c in direction_columns("operator")] for r in rows])
    np.testing.assert_allclose(got, want, atol=1e-5)
    robot = np.array([[float(r[c] or "nan") for c in direction_columns("robot")] for r in rows]).reshape(-1, 4, 3)
    err = angle_deg(robot, got.reshape(-1, 4, 3))
    assert np.nanmedian(err) < 1.0  # unfiltered: the robot points where the operator does
    assert sum(int(r["rejected"]) for r in rows) > 0 and {r["unreachable"] for r in rows} <= {"0", "1", "2"}


def test_eval_pose_prints_the_three_rows(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    rc = main(["eval", "pose", "--kinect", str(KINECT), "--mocap", str(VICON), "--json", str(tmp_path / "p.json")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "robot, kinematic retargeter: pooled" in out and "raw Kinect segments" in out
    assert "robot, paper retargeter: pooled" in out and "fitted by least squares" in out
    assert (tmp_path / "p.json").stat().st_size > 1000

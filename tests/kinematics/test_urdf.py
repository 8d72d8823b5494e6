"""Poppy Humanoid from its URDF: our chains against the URDF library's own FK, IK on its arms, bad sections."""

import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("urchin", reason="the 'urdf' extra (urchin) is not installed")

from telearm.errors import ExtraMissingError
from telearm.kinematics import load_robot_model, model_from_robot, solve_path
from telearm.kinematics.urdf import urdf_arms
from telearm.servo import RobotFileError, ServoMap, parse_robot

POPPY = Path(__file__).resolve().parents[2] / "robots" / "poppy_humanoid"
FILE = POPPY / "poppy.toml"


@pytest.fixture(scope="module")
def poppy():
    return load_robot_model(FILE)


@pytest.fixture(scope="module")
def urdf_and_frame():
    data = tomllib.loads(FILE.read_text())
    return urdf_arms(data["urdf"], data["arm"], str(FILE), POPPY)


def test_poppy_arms_are_the_urdfs_four_joints(poppy):
    for side, prefix in (("right", "r"), ("left", "l")):
        arm = poppy.arms[side]
        assert arm.joint_names == tuple(f"{side}.{j}" for j in ("shoulder_y", "shoulder_x", "arm_z", "elbow_y"))
        assert arm.native_names == tuple(f"{prefix}_{j}" for j in ("shoulder_y", "shoulder_x", "arm_z", "elbow_y"))
        assert arm.n_upper == 3
    # The URDF's limits; the servos' limits are the same ones, so they narrow nothing.
    np.testing.assert_allclose(np.degrees(poppy.arms["right"].lower), [-155.0, -110.0, -105.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(np.degrees(poppy.arms["right"].upper), [120.0, 105.0, 105.0, 148.0], atol=1e-6)
    np.testing.assert_allclose(np.degrees(poppy.arms["left"].lower), [-120.0, -105.0, -105.0, -148.0], atol=1e-6)
    np.testing.assert_allclose(np.degrees(poppy.arms["left"].upper), [155.0, 110.0, 105.0, 1.0], atol=1e-6)


def test_poppy_is_driven_over_dynamixel_inside_the_urdf_limits(poppy):
    robot = poppy.robot
    assert (robot.protocol, robot.model) == ("dynamixel1", "MX-28")
    assert sorted(s.id for s in robot.servos) == [41, 42, 43, 44, 51, 52, 53, 54]
    # Every servo's limits are exactly its joint's URDF limits through the joint drive.
    lo = np.array([s.limits[0] for s in robot.servos])
    hi = np.array([s.limits[1] for s in robot.servos])
    for side, arm in poppy.arms.items():
        ends = poppy.joints_to_servo({s: (np.stack([arm.lower, arm.upper]) if s == side else np.zeros((2, 4)))
                                      for s in ("right", "left")})  # fmt: skip
        k = [i for i, s in enumerate(robot.servos) if s.joint and s.joint.startswith(side)]
        np.testing.assert_allclose(np.sort(ends[:, k], axis=0), np.stack([lo[k], hi[k]]), atol=1e-9)


def test_body_frame_of_poppy(urdf_and_frame):
    # Poppy faces -y of its pelvis link with z up: body x (to its right) is -x, y is z, z (backward) is +y.
    np.testing.assert_allclose(urdf_and_frame.B, [[-1, 0, 0], [0, 0, 1], [0, 1, 0]], atol=1e-9)


def test_chain_fk_matches_the_urdf_librarys_fk(urdf_and_frame):
    """Elbow and wrist positions from ArmChain.fk against urchin's own FK of the whole robot."""
    u = urdf_and_frame
    rng = np.random.default_rng(11)
    for _ in range(40):
        cfg = {}
        qs = {}
        for side, arm in u.arms.items():
            q = rng.uniform(arm.lower, arm.upper)
            qs[side] = q
            cfg.update(zip(arm.native_names, q.tolist(), strict=True))
        fk = u.urdf.link_fk(cfg=cfg, use_names=True)
        for side, arm in u.arms.items():
            T = fk[f"{side[0]}_forearm"]
            elbow = u.B @ (T[:3, 3] - u.origin)
            wrist = u.B @ (T[:3, :3] @ [0.0, 0.21, 0.0] + T[:3, 3] - u.origin)
            seg = arm.fk(qs[side])
            np.testing.assert_allclose(seg.elbow, elbow, atol=1e-12)
            np.testing.assert_allclose(seg.wrist, wrist, atol=1e-12)


def test_poppy_hangs_its_arms_at_the_rest_servo_values(poppy):
    rest = np.array([s.rest for s in poppy.robot.servos])
    q = poppy.servo_to_joints(rest)
    for side in ("right", "left"):
        seg = poppy.arms[side].fk(q[side])
        # down, within the 3.3 degrees by which Poppy's elbow sits off its upper-arm axis
        assert np.degrees(np.arccos(-seg.upper[1])) < 3.5
        assert np.degrees(np.arccos(-seg.fore[1])) < 1e-6


@pytest.mark.parametrize("side", ["right", "left"])
def test_ik_round_trip_on_poppy(poppy, side):
    arm = poppy.arms[side]
    assert arm.solver.closed_form and not arm.solver.exact  # offsets: closed-form seed, least squares
    rng = np.random.default_rng(12)
    q = rng.uniform(arm.lower, arm.upper, size=(1500, 4))
    seg = arm.fk(q)
    # Away from the singular poses (elbow within 10 degrees of straight, upper arm within 10 of the first
    # shoulder axis), the round trip is exact.
    bend = np.arccos(np.clip(np.sum(seg.upper * seg.fore, axis=-1), -1, 1))
    lock = np.linalg.norm(np.cross(seg.upper, arm.axes[0]), axis=-1)
    regular = (np.abs(np.sin(bend)) > np.sin(np.radians(10))) & (lock > np.sin(np.radians(10)))
    near = q[regular] + rng.normal(0, 0.05, (regular.sum(), 4))
    r = arm.solve(seg.upper[regular], seg.fore[regular], q_prev=near)
    assert arm.within_limits(r.q).all() and r.reachable.all()
    assert r.error.max() < 1e-6
    # Everywhere, from the zero pose: inside the limits always, held angles cost little.
    r = arm.solve(seg.upper, seg.fore)
    assert arm.within_limits(r.q).all()
    assert r.reachable.mean() > 0.995
    assert np.sqrt(np.mean(r.error**2)) < np.radians(1.0)


def test_poppy_follows_a_smooth_path_without_jumps(poppy):
    """The right arm rises from hanging to forward while the elbow bends and straightens."""
    arm = poppy.arms["right"]
    t = np.linspace(0, 1, 200)
    th = np.radians(80.0) * t
    upper = np.stack([0.1 * np.sin(np.pi * t), -np.cos(th), -np.sin(th)], axis=-1)
    bend = np.radians(70.0) * np.sin(np.pi * t)
    fore = np.stack([np.zeros_like(t), -np.cos(th + bend), -np.sin(th + bend)], axis=-1)
    q0 = poppy.servo_to_joints(np.array([s.rest for s in poppy.robot.servos]))["right"]
    r = solve_path(arm, upper, fore, q0=q0)
    assert r.reachable.all()
    seg = arm.fk(r.q)
    jumps = np.degrees(np.arccos(np.clip(np.sum(seg.fore[1:] * seg.fore[:-1], axis=-1), -1, 1)))
    assert jumps.max() < 3.0  # the operator's forearm moves about 1 degree a frame
    assert np.degrees(np.abs(np.diff(r.q[:, [0, 1, 3]], axis=0))).max() < 5.0


def test_poppy_servos_map_joint_channels(poppy):
    m = ServoMap(poppy.robot, poppy.joint_channels)
    assert m.by_joint
    q = {side: np.zeros(4) for side in ("right", "left")}
    servo, clamped = m.apply(np.zeros(8))
    assert not clamped.any()
    np.testing.assert_allclose(servo, poppy.joints_to_servo(q))


def _paper(seg):
    from telearm.vectorize.paper import PAPER_AXIS, angle_between

    u, f = seg.upper, seg.fore
    return np.stack([
        angle_between(u[..., [1, 2]], PAPER_AXIS), angle_between(u[..., [0, 1]], PAPER_AXIS),
        angle_between(f[..., [0, 2]], PAPER_AXIS), angle_between(f[..., [1, 2]], PAPER_AXIS),
    ], axis=-1)  # fmt: skip


#: From the hanging arm, the sign of each joint's motion that the paper's angle follows (forward swing, out to
#: the side, forearm turned outward, elbow bent forward); Poppy's left joints turn the other way.
SIGNS = {"right": (1.0, -1.0, 1.0, 1.0), "left": (-1.0, -1.0, -1.0, -1.0)}


@pytest.mark.parametrize("side", ["right", "left"])
@pytest.mark.parametrize("joint", [0, 1, 2, 3])
def test_poppy_paper_angles_and_joints_send_the_same_servo_value(poppy, side, joint):
    """From the hanging arm, each servo's own motion sends the same value through the paper's map() as through
    the joint drive, up to Poppy's 3.3-degree elbow offset (the Servo-3 sweep has the elbow bent 60 forward)."""
    arm = poppy.arms[side]
    sign = SIGNS[side]
    q = poppy.servo_to_joints(np.array([s.rest for s in poppy.robot.servos]))[side]
    d = np.radians(np.linspace(5.0, 80.0, 16))
    qs = np.tile(q, (d.size, 1))
    if joint == 2:
        qs[:, 3] += sign[3] * np.radians(60.0)
    qs[:, joint] += sign[joint] * d
    k = (0 if side == "right" else 4) + joint
    both = {s: (qs if s == side else np.zeros_like(qs)) for s in ("right", "left")}
    by_joint = poppy.joints_to_servo(both)[:, k]
    channels = tuple(f"{s}.{a}" for s in ("right", "left") for a in ("alpha", "beta", "gamma", "delta"))
    by_paper = ServoMap(poppy.robot, channels).unclamped(np.tile(_paper(arm.fk(qs)), 2))[:, k]
    np.testing.assert_allclose(by_paper, by_joint, atol=3.5)


def _poppy_data(change):
    data = tomllib.loads(FILE.read_text())
    change(data)
    return data


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d["urdf"].update(file="nope.urdf"), r"\[urdf\]: 'file': no such file"),
        (lambda d: d["urdf"].update(up=[0, 0]), r"\[urdf\]: 'up' must be \[x, y, z\]"),
        (lambda d: d["urdf"].update(up=[1, 0, 0]), r"\[urdf\]: 'up' .* must not be zero or run along"),
        (lambda d: d["arm"]["right"]["urdf_joints"].__setitem__(1, "r_knee_y"), r"'r_knee_y' does not follow"),
        (lambda d: d["arm"]["right"]["urdf_joints"].__setitem__(1, "r_wing"), r"the URDF has no joint 'r_wing'"),
        (lambda d: d["arm"]["right"].update(elbow="r_shoulder_y"), r"\[arm.right\]: 'elbow' must be a later"),
        (lambda d: d["arm"]["right"].pop("wrist"), r"\[arm.right\]: 'wrist' must be \[x, y, z\]"),
        (lambda d: d["arm"]["right"].update(names=["a", "b"]), r"\[arm.right\]: 'names' must be 4 distinct"),
        (lambda d: d["arm"].pop("left"), r"needs \[arm.right\] and \[arm.left\]"),
        (lambda d: d["urdf"].update(mesh="x"), r"\[urdf\]: unknown keys \['mesh'\]"),
    ],
)
def test_bad_urdf_sections_name_the_file_and_key(change, message):
    with pytest.raises(RobotFileError, match=message) as e:
        model_from_robot(parse_robot(_poppy_data(change), str(FILE)))
    assert str(e.value).startswith(str(FILE))


def test_a_missing_urdf_extra_gives_a_one_line_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "urchin", None)
    with pytest.raises(ExtraMissingError, match=r"pip install 'telearm\[urdf\]'") as e:
        load_robot_model(FILE)
    assert "\n" not in str(e.value)

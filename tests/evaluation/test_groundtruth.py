"""Real ground truth: Vicon angle extraction on a constructed body, alignment of a known shift, KERAAL sample."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from telearm.angles import PAPER_CHANNELS
from telearm.evaluation import groundtruth as gt
from telearm.evaluation.operator import ArmCommand, pose_sequence
from telearm.skeleton import KERAAL_VICON, SkeletonSequence
from telearm.vectorize.paper import PaperVectorizer


def _vicon_from_operator(n=50):
    """KERAAL-like targets placed on a synthetic body: arm target halfway down the upper arm, forearm target
    halfway down the forearm, hand target beyond the wrist."""
    rng = np.random.default_rng(0)
    alpha = rng.uniform(20, 160, n)
    beta = rng.uniform(100, 170, n)
    gamma = rng.uniform(100, 170, n)
    delta = rng.uniform(100, 170, n)
    cmd = ArmCommand(alpha, beta, gamma, delta)
    body = pose_sequence(np.arange(n) / 30.0, cmd, cmd)
    pos = np.zeros((n, len(KERAAL_VICON), 3))
    for side in ("Right", "Left"):
        s, e, w = body.joint(f"Shoulder{side}"), body.joint(f"Elbow{side}"), body.joint(f"Wrist{side}")
        pos[:, KERAAL_VICON.names.index(f"{side}Shoulder")] = s
        pos[:, KERAAL_VICON.names.index(f"{side}Arm")] = 0.5 * (s + e)
        pos[:, KERAAL_VICON.names.index(f"{side}Forearm")] = 0.5 * (e + w)
        pos[:, KERAAL_VICON.names.index(f"{side}Hand")] = w + 0.3 * (w - e)
    pos[:, KERAAL_VICON.names.index("Chest")] = body.joint("SpineShoulder")
    pos[:, KERAAL_VICON.names.index("Hips")] = body.joint("SpineBase")
    pos[:, KERAAL_VICON.names.index("Head")] = body.joint("Head")
    vicon = SkeletonSequence(body.timestamps, pos, np.ones(pos.shape[:2]), KERAAL_VICON)
    return vicon, np.column_stack([alpha, beta, gamma, delta] * 2)


def test_vicon_angle_extraction_recovers_constructed_angles():
    vicon, truth = _vicon_from_operator()
    angles = PaperVectorizer().sequence(gt.vicon_arm_skeleton(vicon))
    assert angles.channels == PAPER_CHANNELS
    np.testing.assert_allclose(angles.values, truth, atol=1e-9)


def _bone_frames(direction, twist):
    """(N, 3, 3) rotations whose z axis is ``direction`` (N, 3), turned by ``twist`` (N,) about it: a target
    strapped to a bone turns with the bone's own rotation."""
    z = direction / np.linalg.norm(direction, axis=1, keepdims=True)
    helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    frames = np.stack([x, y, z], axis=-1)
    return frames @ Rotation.from_euler("z", twist[:, None]).as_matrix()


def _vicon_with_poses(n=80):
    """KERAAL-like targets strapped off the bones (3-6 cm), with orientations, on a synthetic moving body:
    the functional centres must find the body's exact joints."""
    _, truth = _vicon_from_operator(n)
    rng = np.random.default_rng(1)
    cmd = ArmCommand(*(truth[:, k] for k in range(4)))
    body = pose_sequence(np.arange(n) / 30.0, cmd, cmd)
    pos = np.zeros((n, len(KERAAL_VICON), 3))
    quat = np.zeros((n, len(KERAAL_VICON), 4))

    def strap(name, origin, frames, offset):
        i = KERAAL_VICON.names.index(name)
        pos[:, i] = origin + frames @ np.asarray(offset)
        quat[:, i] = Rotation.from_matrix(frames).as_quat()

    torso = np.repeat(np.eye(3)[None], n, axis=0)
    for side in ("Right", "Left"):
        s, e, w = body.joint(f"Shoulder{side}"), body.joint(f"Elbow{side}"), body.joint(f"Wrist{side}")
        hand_dir = (w - e) + 0.6 * rng.normal(size=(n, 3)) * np.linalg.norm(w - e, axis=1, keepdims=True)
        strap(f"{side}Shoulder", s, torso, [0.01, 0.05, 0.03])
        strap(f"{side}Arm", s, _bone_frames(e - s, rng.uniform(-1, 1, n)), [0.04, 0.0, 0.12])
        strap(f"{side}Forearm", e, _bone_frames(w - e, rng.uniform(-1, 1, n)), [0.0, 0.05, 0.10])
        strap(f"{side}Hand", w, _bone_frames(hand_dir, rng.uniform(-1, 1, n)), [0.03, 0.02, 0.06])
    for name, joint in (("Chest", "SpineShoulder"), ("Hips", "SpineBase"), ("Head", "Head")):
        strap(name, body.joint(joint), torso, [0.0, 0.0, 0.0])
    return SkeletonSequence(body.timestamps, pos, np.ones(pos.shape[:2]), KERAAL_VICON), quat, body, truth


def test_functional_centre_finds_the_joint_of_two_rigid_bodies():
    rng = np.random.default_rng(2)
    n = 60
    joint = rng.normal(size=(n, 3))
    ra, rb = Rotation.random(n, random_state=3).as_matrix(), Rotation.random(n, random_state=4).as_matrix()
    ca, cb = np.array([0.1, -0.05, 0.2]), np.array([-0.03, 0.08, 0.0])
    pa, pb = joint - ra @ ca, joint - rb @ cb  # joint = R_a c_a + t_a = R_b c_b + t_b
    pa[5] = np.nan  # a missing pose is not a frame of the fit, and its centre is NaN
    centre, residual = gt.functional_centre(pa, ra, pb, rb)
    assert np.isnan(centre[5]).all()
    keep = np.arange(n) != 5
    np.testing.assert_allclose(centre[keep], joint[keep], atol=1e-9)
    assert residual < 1e-9
    noisy, res_noisy = gt.functional_centre(pa + rng.normal(0, 0.003, pa.shape), ra, pb, rb)
    assert 1e-3 < res_noisy < 1e-2  # 3 mm of marker noise shows in the residual
    assert np.nanmax(np.linalg.norm(noisy - joint, axis=1)) < 0.02


def test_vicon_joint_skeleton_recovers_joints_and_angles_from_offset_targets():
    vicon, quat, body, truth = _vicon_with_poses()
    skel, residuals = gt.vicon_joint_skeleton(vicon, quat)
    for side in ("Right", "Left"):
        for joint in ("Shoulder", "Elbow", "Wrist"):
            np.testing.assert_allclose(skel.joint(f"{joint}{side}"), body.joint(f"{joint}{side}"), atol=1e-7)
            assert residuals[f"{joint}{side}"] < 1e-7
    np.testing.assert_allclose(PaperVectorizer().sequence(skel).values, truth, atol=1e-5)
    # The direction stand-ins cannot: their targets sit off the bones.
    stand_in = PaperVectorizer().sequence(gt.vicon_arm_skeleton(vicon)).values
    assert np.abs(stand_in - truth).max() > 5.0


def test_defined_truth_leaves_undefined_angles_unscored():
    n = 20
    cmd = ArmCommand(np.full(n, 60.0), np.full(n, 150.0), np.full(n, 120.0), np.full(n, 120.0))
    body = pose_sequence(np.arange(n) / 30.0, cmd, cmd)
    pos = body.positions.copy()
    e, w = body.joint_set.index("ElbowRight"), body.joint_set.index("WristRight")
    pos[10:, w] = pos[10:, e] + [0.01, -0.25, 0.0]  # from frame 10 the right forearm hangs: Gamma undefined
    body = SkeletonSequence(body.timestamps, pos, body.confidence, body.joint_set)
    gamma, delta = PAPER_CHANNELS.index("right.gamma"), PAPER_CHANNELS.index("right.delta")
    for truth in (gt.defined_truth(body, n), gt.defined_angles(body)):  # resampled onto n frames, or as it is
        assert np.isfinite(truth[:10]).all()
        assert np.isnan(truth[10:, gamma]).all()  # its XZ projection keeps 4 % of the forearm
        assert np.isfinite(truth[10:, delta]).all()  # its YZ projection is the whole forearm
    plain = PaperVectorizer().sequence(body).values
    np.testing.assert_array_equal(gt.defined_angles(body)[:, delta], plain[:, delta])
    ratios = PaperVectorizer().projection_ratios(body.positions, body.confidence, body.joint_set)
    assert ratios[15, gamma] == pytest.approx(0.01 / np.hypot(0.01, 0.25))


def test_keraal_functional_truth_is_closer_to_the_kinect(project_data):
    """On the shipped sample the joint centres fit (mm residuals) and the Kinect's angles sit far closer to
    them than to the older stand-ins (which are offset by the targets' distance from the bones)."""
    from telearm.formats import read_keraal_vicon, read_skeletons

    folder = project_data / "keraal"
    kin, vic = sorted(folder.glob("G3-Kinect-*.txt")), sorted(folder.glob("G3-Vicon-*.txt"))
    if not kin or not vic:
        pytest.skip("KERAAL sample not in data/keraal")
    sensor = read_skeletons(kin[0])
    truth, info = gt.keraal_truth(sensor, vic[0])
    assert max(info.joint_centre_residual_mm.values()) < 20.0
    assert all(0.1 < f <= 1.0 for f in info.defined_fraction.values())
    raw = PaperVectorizer().sequence(sensor).values
    stand_in = gt.resample_index(
        PaperVectorizer().sequence(gt.vicon_arm_skeleton(read_keraal_vicon(vic[0]))).values,
        len(sensor),
        shift=info.alignment.lag_frames,
    )
    for c in ("right.alpha", "left.alpha", "right.delta", "left.delta"):
        k = PAPER_CHANNELS.index(c)
        new = np.sqrt(np.nanmean((raw[:, k] - truth[:, k]) ** 2))
        old = np.sqrt(np.nanmean((raw[:, k] - stand_in[:, k]) ** 2))
        assert new < 0.8 * old, (c, new, old)


@pytest.mark.parametrize("shift", [0.0, 3.0, -4.5])
def test_alignment_finds_a_known_shift(shift):
    n_k, n_m = 200, 397
    t_k = np.arange(n_k)
    signal = lambda t: np.sin(2 * np.pi * t / 70.0) + 0.5 * np.sin(2 * np.pi * t / 23.0)  # noqa: E731
    mocap = signal(np.linspace(0, n_k - 1, n_m))
    kinect = signal(t_k - shift)  # the Kinect sees the same motion ``shift`` frames later
    al = gt.align(kinect, mocap)
    assert al.lag_frames == pytest.approx(shift, abs=0.1)
    assert al.peak > 0.99


def test_resample_index_spans_and_shifts():
    v = np.arange(11.0)[:, None]
    np.testing.assert_allclose(gt.resample_index(v, 21)[:, 0], np.linspace(0, 10, 21))
    gappy = np.arange(11.0)[:, None]
    gappy[3] = np.nan  # one missing row: bridged
    gappy[6:9] = np.nan  # three: not
    out = gt.resample_index(gappy, 21)[:, 0]
    assert out[6] == pytest.approx(3.0) and np.isnan(out[12:17]).all() and out[18] == pytest.approx(9.0)
    edge = np.arange(11.0)[:, None]
    edge[1:4] = np.nan  # a long gap right after the first row: the first row is still a sample
    out = gt.resample_index(edge, 11)[:, 0]
    assert out[0] == 0.0 and np.isnan(out[1:4]).all() and out[4] == 4.0
    shifted = gt.resample_index(v, 21, shift=2.0)[:, 0]
    assert np.isnan(shifted[:2]).all() and shifted[2] == 0.0


def test_zero_phase_reference_has_no_lag():
    t = np.arange(600) / 30.0
    x = 40 * np.sin(2 * np.pi * 0.4 * t)[:, None]
    ref = gt.zero_phase_reference(x + np.random.default_rng(1).normal(0, 3, x.shape), 30.0, 2.0)
    assert gt.lag_xcorr(ref[:, 0], x[:, 0])[0] == pytest.approx(0.0, abs=0.2)


def test_keraal_sample_pair(project_data):
    folder = project_data / "keraal"
    kin = sorted(folder.glob("G3-Kinect-*.txt"))
    vic = sorted(folder.glob("G3-Vicon-*.txt"))
    if not kin or not vic:
        pytest.skip("KERAAL sample not in data/keraal")
    res = gt.evaluate_pair(kin[0], vic[0])
    assert res.truth.alignment.peak > 0.9  # hand height agrees across the two systems
    assert abs(res.truth.alignment.lag_frames) < 10
    for scores in (res.raw, res.filtered):
        assert set(scores.channels) == set(PAPER_CHANNELS)


def test_dhp19_with_noise_and_msr_file(shared_data):
    res = gt.evaluate_mocap_noise(shared_data / "mocap" / "dhp19" / "S1_1_3.mat", noise="none")
    # Without noise (and without latency) the VA on the resampled mocap is its own truth.
    assert res.raw.channels["right.beta"]["mae_deg"] < 1e-9
    # In this take the right forearm hangs straight down throughout: its Gamma is never defined, never scored.
    assert res.defined_fraction["right.gamma"] == 0.0
    assert res.raw.channels["right.gamma"]["n_valid"] == 0
    assert res.defined_fraction["right.beta"] > 0.9
    f = gt.evaluate_file(shared_data / "kinect_v1" / "msr_action3d" / "a01_s01_e01_skeleton3D.txt")
    assert f.fps == pytest.approx(15.0)
    rb = f.channels["right.beta"]
    assert rb["jitter_deg"] < rb["jitter_raw_deg"]


def test_keraal_splits_score_disjoint_halves(project_data):
    folder = project_data / "keraal"
    kin, vic = sorted(folder.glob("G3-Kinect-*.txt")), sorted(folder.glob("G3-Vicon-*.txt"))
    if not kin:
        pytest.skip("KERAAL sample not in data/keraal")
    full = gt.evaluate_pair(kin[0], vic[0])
    train = gt.evaluate_pair(kin[0], vic[0], split="train")
    test = gt.evaluate_pair(kin[0], vic[0], split="test")
    n = lambda r: r.raw.channels["right.delta"]["n_valid"]  # noqa: E731
    assert n(train) + n(test) == n(full)
    assert abs(n(train) - n(test)) <= 2

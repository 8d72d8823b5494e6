"""The paper's VA on constructed skeletons whose angles are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from telearm.angles import PAPER_CHANNELS
from telearm.skeleton import BLAZEPOSE, CANONICAL, CANONICAL_JOINTS, KINECT_V1
from telearm.vectorize.paper import PAPER_AXIS, PaperVectorizer, angle_between


def _rot_y(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _rot_x(deg: float) -> np.ndarray:
    a = np.radians(deg)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def body(
    arm_r=(0.02, -0.3, -0.03),
    fore_r=(0.02, -0.25, -0.05),
    arm_l=(-0.02, -0.3, -0.03),
    fore_l=(-0.02, -0.25, -0.05),
):
    """A canonical skeleton 2 m from the sensor, facing it, with the given arm and forearm vectors."""
    pos = np.zeros((len(CANONICAL_JOINTS), 3))
    centre = np.array([0.0, 0.0, 2.0])

    def put(name: str, p) -> None:
        pos[CANONICAL.index(name)] = p

    put("SpineBase", centre)
    put("SpineMid", centre + [0, 0.25, 0])
    put("SpineShoulder", centre + [0, 0.5, 0])
    put("Head", centre + [0, 0.7, 0])
    put("ShoulderRight", centre + [0.18, 0.48, 0])
    put("ShoulderLeft", centre + [-0.18, 0.48, 0])
    put("HipRight", centre + [0.1, 0, 0])
    put("HipLeft", centre + [-0.1, 0, 0])
    put("ElbowRight", pos[CANONICAL.index("ShoulderRight")] + arm_r)
    put("WristRight", pos[CANONICAL.index("ElbowRight")] + fore_r)
    put("ElbowLeft", pos[CANONICAL.index("ShoulderLeft")] + arm_l)
    put("WristLeft", pos[CANONICAL.index("ElbowLeft")] + fore_l)
    return pos, np.ones(len(CANONICAL_JOINTS))


VA = PaperVectorizer()


def angles(pos, conf=None, js=CANONICAL):
    conf = np.ones(pos.shape[:-1]) if conf is None else conf
    return VA.compute(pos, conf, js)


def test_angle_between_matches_processing() -> None:
    # PVector.angleBetween: unsigned, degrees here.
    assert angle_between(np.array([0.0, 1.0]), np.array([0.0, 100.0])) == pytest.approx(0.0)
    assert angle_between(np.array([1.0, 0.0]), np.array([0.0, 100.0])) == pytest.approx(90.0)
    assert angle_between(np.array([-1.0, 0.0]), np.array([0.0, 100.0])) == pytest.approx(90.0)
    assert angle_between(np.array([0.0, -3.0]), np.array([0.0, 100.0])) == pytest.approx(180.0)
    assert angle_between(np.array([1.0, 1.0]), np.array([0.0, 100.0])) == pytest.approx(45.0)
    assert np.isnan(angle_between(np.array([0.0, 0.0]), np.array([0.0, 100.0])))


def test_known_pose_angles() -> None:
    # Right arm 30 degrees forward of hanging down in the YZ plane (toward the sensor, -z).
    a = np.radians(30)
    arm = (0.0, -0.3 * np.cos(a), -0.3 * np.sin(a))
    fore = (0.0, 0.0, -0.25)  # forearm pointing at the sensor
    pos, _ = body(arm_r=arm, fore_r=fore)
    v, c = angles(pos)
    right = dict(zip(PAPER_CHANNELS[:4], v[:4], strict=True))
    # armYZ = (y, z) = (-0.26, -0.15): angle to (0, 100) = 180 - atan2(0.26, 0.15) = 120.
    assert right["right.alpha"] == pytest.approx(120.0)
    assert right["right.beta"] == pytest.approx(180.0)  # armXY = (0, -0.26): straight down
    assert right["right.gamma"] == pytest.approx(180.0)  # forearm XZ = (0, -0.25)
    assert right["right.delta"] == pytest.approx(180.0)  # forearm YZ = (0, -0.25)
    assert np.all(c[:4] == 1.0)


def test_elbow_moving_along_x_alone_leaves_alpha_unchanged() -> None:
    # The paper's own claim (III.A): solitary X movement only scales the YZ projection.
    base = np.array([0.0, -0.2, -0.15])
    alphas, betas = [], []
    for dx in np.linspace(-0.2, 0.2, 9):
        pos, _ = body(arm_r=tuple(base + [dx, 0.0, 0.0]))
        v, _ = angles(pos)
        alphas.append(v[0])
        betas.append(v[1])
    assert np.ptp(alphas) < 1e-9
    assert np.ptp(betas) > 20.0  # while Beta does see it


@pytest.mark.parametrize(("yaw", "pitch"), [(30.0, 0.0), (-45.0, 0.0), (20.0, 15.0), (90.0, -10.0)])
def test_rotating_the_whole_body_leaves_all_angles_unchanged(yaw: float, pitch: float) -> None:
    pos, conf = body(arm_r=(0.1, -0.2, -0.15), fore_r=(0.05, 0.1, -0.2), arm_l=(-0.25, -0.1, 0.1))
    ref, _ = angles(pos, conf)
    centre = pos[CANONICAL.index("SpineBase")]
    rot = _rot_y(yaw) @ _rot_x(pitch)
    turned = (pos - centre) @ rot.T + centre
    v, c = angles(turned, conf)
    np.testing.assert_allclose(v, ref, atol=1e-9)
    assert np.all(c == 1.0)


def test_rotation_compensation_is_what_makes_it_invariant() -> None:
    pos, conf = body(arm_r=(0.1, -0.2, -0.15))
    centre = pos[CANONICAL.index("SpineBase")]
    turned = (pos - centre) @ _rot_y(40.0).T + centre
    raw = PaperVectorizer(compensate_rotation=False)
    a, _ = raw.compute(pos, conf, CANONICAL)
    b, _ = raw.compute(turned, conf, CANONICAL)
    assert np.max(np.abs(a - b)) > 5.0


def test_left_and_right_arms_mirror() -> None:
    arm, fore = (0.12, -0.2, -0.15), (0.05, 0.15, -0.1)
    mirrored = (-arm[0], arm[1], arm[2]), (-fore[0], fore[1], fore[2])
    pos, _ = body(arm_r=arm, fore_r=fore, arm_l=mirrored[0], fore_l=mirrored[1])
    v, _ = angles(pos)
    np.testing.assert_allclose(v[:4], v[4:], atol=1e-9)


def test_batch_equals_frame_by_frame() -> None:
    rng = np.random.default_rng(1)
    frames = []
    for _ in range(20):
        pos, _ = body(arm_r=tuple(rng.normal(0, 0.2, 3)), fore_r=tuple(rng.normal(0, 0.2, 3)))
        frames.append(pos)
    seq = np.stack(frames)
    batch, _ = angles(seq)
    single = np.stack([angles(f)[0] for f in frames])
    np.testing.assert_allclose(batch, single, atol=1e-12)


@pytest.mark.parametrize("bad", ["nan", "zero", "unconfident"])
def test_missing_joint_marks_only_its_angles_unconfident(bad: str) -> None:
    pos, conf = body(arm_r=(0.1, -0.2, -0.15), fore_r=(0.0, 0.1, -0.2))
    i = CANONICAL.index("WristRight")
    if bad == "nan":
        pos[i] = np.nan
    elif bad == "zero":
        pos[i] = 0.0
    else:
        conf[i] = 0.0
    v, c = angles(pos, conf)
    assert np.all(np.isnan(v[2:4])) and np.all(c[2:4] == 0.0)  # right gamma, delta
    assert np.all(np.isfinite(v[:2])) and np.all(c[:2] == 1.0)  # right alpha, beta still fine
    assert np.all(c[4:] == 1.0)


def test_missing_torso_makes_every_angle_unconfident() -> None:
    pos, conf = body()
    pos[CANONICAL.index("ShoulderLeft")] = 0.0
    v, c = angles(pos, conf)
    assert np.all(c == 0.0) and np.all(np.isnan(v))


def test_inferred_joint_lowers_confidence() -> None:
    pos, conf = body(arm_r=(0.1, -0.2, -0.15))
    conf[CANONICAL.index("ElbowRight")] = 0.5
    _, c = angles(pos, conf)
    assert np.all(c[:4] == 0.5) and np.all(c[4:] == 1.0)


def test_other_joint_sets_give_the_same_angles() -> None:
    pos, conf = body(arm_r=(0.1, -0.2, -0.15), fore_r=(0.0, 0.1, -0.2))
    ref, _ = angles(pos, conf)
    # Kinect v1 order.
    v1 = np.stack([pos[CANONICAL.index(c)] for c in (KINECT_V1.canonical[n] for n in KINECT_V1.names)])
    v, _ = angles(v1, None, KINECT_V1)
    np.testing.assert_allclose(v, ref, atol=1e-9)
    # BlazePose has no spine: the torso axis comes from mid-shoulders over mid-hips.
    bp = np.zeros((len(BLAZEPOSE), 3))
    for own, canon in BLAZEPOSE.canonical.items():
        bp[BLAZEPOSE.names.index(own)] = pos[CANONICAL.index(canon)]
    v, c = angles(bp, None, BLAZEPOSE)
    assert np.all(c == 1.0)
    np.testing.assert_allclose(v, ref, atol=1e-6)


def test_forearm_ends_at_the_hand_when_a_set_has_no_wrist() -> None:
    from telearm.skeleton import JointSet

    pos, conf = body(arm_r=(0.1, -0.2, -0.15), fore_r=(0.0, 0.1, -0.2), fore_l=(0.05, -0.2, -0.1))
    ref, _ = angles(pos, conf)
    names = tuple(n for n in CANONICAL_JOINTS if not n.startswith("Wrist"))
    mapping = {n: n for n in names} | {"HandRight": "HandRight", "HandLeft": "HandLeft"}
    no_wrist = JointSet("mocap-like", names, mapping)
    sub = np.stack([pos[CANONICAL.index(n)] for n in names])
    hands = {"HandRight": "WristRight", "HandLeft": "WristLeft"}
    for hand, wrist in hands.items():
        sub[names.index(hand)] = pos[CANONICAL.index(wrist)]
    v, c = angles(sub, None, no_wrist)
    np.testing.assert_allclose(v, ref, atol=1e-9)
    assert np.all(c == 1.0)


# -- geometric_confidence: the angles' precision weight (opt-in; the paper's VA is the default) ---------------

GEO = PaperVectorizer(geometric_confidence=True)


def _weights(pos, conf=None, js=CANONICAL, va=GEO):
    conf = np.ones(pos.shape[:-1]) if conf is None else conf
    return va.compute(pos, conf, js)


def _ratio(a, b, seg) -> float:
    return (a * a + b * b) / float(np.dot(seg, seg))


def test_hanging_forearm_gives_a_small_gamma_weight_and_a_full_delta_weight() -> None:
    # Forearm nearly vertical: its XZ projection (Gamma's) is 1.4 cm of a 25 cm forearm, its YZ one (Delta's)
    # is almost the whole forearm; the arm lies in the YZ plane, so Alpha keeps everything and Beta loses x.
    arm, fore = (0.0, -0.26, -0.15), (0.01, -0.25, -0.01)
    pos, _ = body(arm_r=arm, fore_r=fore)
    _, c = _weights(pos)
    right = dict(zip(PAPER_CHANNELS[:4], c[:4], strict=True))
    assert right["right.gamma"] == pytest.approx(GEO.geometric_floor)  # (0.014 / 0.25)^2 = 0.003: floored
    assert right["right.delta"] == pytest.approx(_ratio(fore[1], fore[2], np.array(fore)))
    assert right["right.delta"] > 0.99
    assert right["right.alpha"] == pytest.approx(1.0)  # armYZ is the whole arm
    assert right["right.beta"] == pytest.approx(_ratio(arm[0], arm[1], np.array(arm)))  # 0.26^2 / 0.3^2


def test_weight_is_the_squared_projected_fraction_between_floor_and_one() -> None:
    fore = (0.1, -0.2, -0.1)  # XZ projection: (0.1^2 + 0.1^2) / 0.06 = 1/3 of the squared length
    pos, _ = body(fore_r=fore)
    _, plain = angles(pos)
    _, c = _weights(pos)
    assert c[2] == pytest.approx(1.0 / 3.0)
    assert c[3] == pytest.approx((0.2**2 + 0.1**2) / 0.06)
    assert np.all(plain == 1.0)


def test_angles_are_unchanged_and_weights_stay_in_zero_one_where_finite() -> None:
    rng = np.random.default_rng(3)
    frames = [body(arm_r=tuple(rng.normal(0, 0.2, 3)), fore_r=tuple(rng.normal(0, 0.2, 3)),
                   arm_l=tuple(rng.normal(0, 0.2, 3)), fore_l=tuple(rng.normal(0, 0.2, 3)))[0]
              for _ in range(200)]  # fmt: skip
    seq = np.stack(frames)
    conf = np.where(rng.random(seq.shape[:-1]) < 0.2, 0.5, 1.0)
    conf[rng.random(conf.shape) < 0.05] = 0.0
    v0, c0 = _weights(seq, conf, va=VA)
    v1, c1 = _weights(seq, conf)
    np.testing.assert_array_equal(v1, v0)  # bit for bit: the option touches only the confidences
    finite = np.isfinite(v1)
    assert finite.mean() > 0.5 and not finite.all()
    assert np.all(c1[finite] > 0.0) and np.all(c1[finite] <= c0[finite])  # > 0: the pipeline's "valid"
    assert np.all(c1[finite] >= GEO.geometric_floor * c0[finite] - 1e-12)
    assert np.all(c1[~finite] == 0.0)
    assert np.any(c1[finite] < 0.5 * c0[finite])  # random poses do include ill-conditioned projections


def test_inferred_joint_multiplies_with_the_weight() -> None:
    fore = (0.1, -0.2, -0.1)
    pos, conf = body(fore_r=fore)
    conf[CANONICAL.index("WristRight")] = 0.5
    _, c = _weights(pos, conf)
    assert c[2] == pytest.approx(0.5 / 3.0)
    assert c[0] == pytest.approx(_ratio(-0.3, -0.03, np.array([0.02, -0.3, -0.03])))  # arm: untouched joints


def test_exactly_vertical_forearm_is_missing_either_way() -> None:
    pos, _ = body(fore_r=(0.0, -0.25, 0.0))  # XZ projection of zero length: no angle at all
    for va in (VA, GEO):
        v, c = _weights(pos, va=va)
        assert np.isnan(v[2]) and c[2] == 0.0
        assert np.isfinite(v[3]) and c[3] == pytest.approx(1.0)


def test_weights_are_measured_in_the_body_frame() -> None:
    pos, conf = body(arm_r=(0.1, -0.2, -0.15), fore_r=(0.02, -0.24, -0.03))
    ref_v, ref_c = _weights(pos, conf)
    centre = pos[CANONICAL.index("SpineBase")]
    turned = (pos - centre) @ (_rot_y(50.0) @ _rot_x(-10.0)).T + centre
    v, c = _weights(turned, conf)
    np.testing.assert_allclose(v, ref_v, atol=1e-9)
    np.testing.assert_allclose(c, ref_c, atol=1e-9)
    assert ref_c[2] < 0.1  # the test would be empty if nothing were down-weighted


def test_make_vectorizer_names_and_floor_validation() -> None:
    from telearm.vectorize import make_vectorizer

    assert make_vectorizer("paper") == PaperVectorizer()
    assert not PaperVectorizer().geometric_confidence  # the paper's VA stays the default
    geo = make_vectorizer("paper-geo")
    assert isinstance(geo, PaperVectorizer) and geo.geometric_confidence
    assert make_vectorizer("paper-geo", geometric_floor=0.1).geometric_floor == 0.1
    assert make_vectorizer("paper", geometric_confidence=True) == geo
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="geometric_floor"):
            PaperVectorizer(geometric_confidence=True, geometric_floor=bad)


def test_projection_vectors_give_the_angles_and_stay_continuous_through_a_flip():
    """The unit-scaled 2-D vectors reproduce compute()'s angles; where an arm swings forward through the
    point where its XY projection vanishes, Beta jumps by ~180 degrees but the vector moves a little."""
    va = PaperVectorizer()
    n = 41
    pos = np.zeros((n, len(CANONICAL_JOINTS), 3))
    conf = np.ones((n, len(CANONICAL_JOINTS)))
    put = lambda name, p: pos.__setitem__((slice(None), CANONICAL.index(name)), p)  # noqa: E731
    put("ShoulderLeft", [-0.2, 0.0, 2.0])
    put("ShoulderRight", [0.2, 0.0, 2.0])
    put("SpineShoulder", [0.0, 0.0, 2.0])
    put("SpineBase", [0.0, -0.5, 2.0])
    for side, x in (("Right", 0.2), ("Left", -0.2)):
        put(f"Elbow{side}", np.column_stack([np.full(n, x), np.linspace(-0.05, 0.05, n), np.full(n, 1.7)]))
        put(f"Wrist{side}", pos[:, CANONICAL.index(f"Elbow{side}")] + [0.0, -0.25, 0.0])
    values, _ = va.compute(pos, conf, CANONICAL)
    vec, c = va.projection_vectors(pos, conf, CANONICAL)
    assert vec.shape == (n, 8, 2) and (c > 0).all()
    np.testing.assert_allclose(angle_between(vec, PAPER_AXIS), values, atol=1e-5)  # arccos near 0 and 180
    beta = PAPER_CHANNELS.index("right.beta")
    assert abs(values[0, beta] - values[-1, beta]) > 170.0  # the angle flips ...
    assert np.abs(np.diff(vec[:, beta], axis=0)).max() < 0.02  # ... the vector does not jump


def test_angle_between_is_processings_angle_between_for_any_two_vectors() -> None:
    cases = [((1, 0), (0, 1), 90.0), ((1, 1), (1, 0), 45.0), ((3, 4), (-4, 3), 90.0), ((1, 0), (-1, 0), 180.0),
             ((2, 0), (5, 5), 45.0), ((0, -2), (1, -1), 45.0), ((1, np.sqrt(3)), (3, 0), 60.0)]  # fmt: skip
    for a, b, deg in cases:
        assert angle_between(np.array(a, float), np.array(b, float)) == pytest.approx(deg), (a, b)
        assert angle_between(np.array(b, float), np.array(a, float)) == pytest.approx(deg), (b, a)
    assert np.isnan(angle_between(np.zeros(2), np.array([1.0, 0.0])))
    assert np.isnan(angle_between(np.array([1.0, 0.0]), np.zeros(2)))


def test_a_degenerate_skeleton_gives_nan_quietly() -> None:
    """The live loop must not spam warnings: zero-length segments and torsos are NaN, not RuntimeWarnings."""
    import warnings

    pos, conf = body(fore_r=(0.0, 0.0, 0.0))  # wrist on the elbow
    flat, _ = body()
    flat[CANONICAL.index("ShoulderLeft")] = flat[CANONICAL.index("ShoulderRight")]  # no shoulder line
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        v, c = angles(pos, conf)
        assert np.all(np.isnan(v[2:4])) and np.all(c[2:4] == 0.0) and np.all(np.isfinite(v[:2]))
        v, _ = angles(flat, conf)
        assert np.all(np.isnan(v))
        _, w = GEO.compute(pos, conf, CANONICAL)
        assert np.all(np.isfinite(w[:2]))


def test_frame_is_compute_on_one_skeleton() -> None:
    from telearm.skeleton import Skeleton

    pos, conf = body(arm_r=(0.1, -0.2, -0.15))
    conf[CANONICAL.index("WristLeft")] = 0.5
    va = PaperVectorizer()
    a = va.frame(Skeleton(2.5, pos, conf, CANONICAL))
    v, c = va.compute(pos, conf, CANONICAL)
    assert a.timestamp == 2.5 and a.channels == PAPER_CHANNELS
    np.testing.assert_array_equal(a.values, v)
    np.testing.assert_array_equal(a.confidence, c)


def test_make_vectorizer_names() -> None:
    from telearm.vectorize import make_vectorizer

    assert make_vectorizer() == PaperVectorizer()
    assert make_vectorizer("paper-geo") == PaperVectorizer(geometric_confidence=True)
    assert make_vectorizer("paper", compensate_rotation=False) == PaperVectorizer(compensate_rotation=False)
    with pytest.raises(ValueError, match=r"^unknown vectorizer 'vibe'; known: paper, paper-geo$"):
        make_vectorizer("vibe")


def test_a_joint_set_seen_for_the_first_time_is_mapped_by_name() -> None:
    """Plans are cached per joint set: fresh sets (new names) make sure the mapping itself is what is tested."""
    from uuid import uuid4

    from telearm.skeleton import JointSet

    pos, conf = body(arm_r=(0.1, -0.2, -0.15), fore_r=(0.0, 0.1, -0.2), fore_l=(0.05, -0.2, -0.1))
    ref, _ = angles(pos, conf)
    order = list(reversed(CANONICAL_JOINTS))  # every joint in another column
    fresh = JointSet(f"reversed-{uuid4()}", tuple(order), {n: n for n in order})
    v, c = angles(pos[[CANONICAL.index(n) for n in order]], None, fresh)
    np.testing.assert_allclose(v, ref, atol=1e-9)
    assert np.all(c == 1.0)
    # no wrist: the forearm ends at the hand
    names = tuple(n for n in order if not n.startswith("Wrist"))
    no_wrist = JointSet(f"no-wrist-{uuid4()}", names, {n: n for n in names})
    sub = np.stack([pos[CANONICAL.index({"HandRight": "WristRight", "HandLeft": "WristLeft"}.get(n, n))]
                    for n in names])  # fmt: skip
    v, c = angles(sub, None, no_wrist)
    np.testing.assert_allclose(v, ref, atol=1e-9)
    # no spine (BlazePose-like): the torso axis from mid-shoulders over mid-hips, same angles here
    no_spine_names = tuple(n for n in order if not n.startswith("Spine"))
    no_spine = JointSet(f"no-spine-{uuid4()}", no_spine_names, {n: n for n in no_spine_names})
    v, c = angles(pos[[CANONICAL.index(n) for n in no_spine_names]], None, no_spine)
    np.testing.assert_allclose(v, ref, atol=1e-6)
    assert np.all(c == 1.0)
    # one spine joint is not a spine: a set without SpineBase also takes the axis from the hips
    half = tuple(n for n in order if n != "SpineBase")
    half_spine = JointSet(f"half-spine-{uuid4()}", half, {n: n for n in half})
    v, _ = angles(pos[[CANONICAL.index(n) for n in half]], None, half_spine)
    np.testing.assert_allclose(v, ref, atol=1e-6)
    # a set without the arms' joints cannot give those angles
    torso = tuple(n for n in order if not n.startswith(("Elbow", "Wrist", "Hand")))
    arms_missing = JointSet(f"torso-{uuid4()}", torso, {n: n for n in torso})
    v, c = angles(pos[[CANONICAL.index(n) for n in torso]], None, arms_missing)
    assert np.all(np.isnan(v)) and np.all(c == 0.0)


def test_projection_ratios_are_the_kept_fraction_of_each_segment() -> None:
    import warnings

    arm, fore = np.array([0.0, -0.26, -0.15]), np.array([0.01, -0.25, -0.01])
    pos, conf = body(arm_r=tuple(arm), fore_r=tuple(fore))
    r = dict(zip(PAPER_CHANNELS, VA.projection_ratios(pos, conf, CANONICAL), strict=True))
    assert r["right.alpha"] == pytest.approx(1.0)  # the arm lies in alpha's YZ plane
    assert r["right.beta"] == pytest.approx(np.hypot(arm[0], arm[1]) / np.linalg.norm(arm))
    assert r["right.gamma"] == pytest.approx(np.hypot(fore[0], fore[2]) / np.linalg.norm(fore))
    assert r["right.delta"] == pytest.approx(np.hypot(fore[1], fore[2]) / np.linalg.norm(fore))
    pos[CANONICAL.index("WristRight")] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vec, c = VA.projection_vectors(pos, conf, CANONICAL)
        ratios = VA.projection_ratios(pos, conf, CANONICAL)
    assert np.all(np.isnan(vec[2:4])) and np.all(c[2:4] == 0.0) and np.all(np.isnan(ratios[2:4]))
    assert np.all(np.isfinite(vec[:2])) and np.all(c[:2] == 1.0) and np.all(np.isfinite(ratios[4:]))

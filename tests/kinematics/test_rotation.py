import numpy as np

from telearm.kinematics.rotation import apply, axis_angle_matrix, rotate, unit


def test_rotate_agrees_with_the_matrix_and_keeps_lengths():
    rng = np.random.default_rng(1)
    axes = unit(rng.normal(size=(50, 3)))
    angles = rng.uniform(-4, 4, size=50)
    v = rng.normal(size=(50, 3))
    R = axis_angle_matrix(axes, angles)
    np.testing.assert_allclose(apply(R, v), rotate(axes, angles, v), atol=1e-12)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)


def test_positive_angles_turn_right_handed():
    # +90 degrees about +z takes +x to +y.
    np.testing.assert_allclose(rotate(np.array([0.0, 0, 1]), np.array(np.pi / 2), np.array([1.0, 0, 0])),
                               [0.0, 1.0, 0.0], atol=1e-12)  # fmt: skip


def test_unit_of_a_zero_vector_is_nan():
    assert np.isnan(unit(np.zeros(3))).all()

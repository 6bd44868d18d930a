"""The ZXY convention against scipy's independent implementation."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from dessin.model.rotation import euler_zxy_axes, euler_zxy_from_matrix, matrix_from_euler_zxy, rot_x, rot_y, rot_z

rng = np.random.default_rng(7)


def test_matrix_matches_scipy_intrinsic_zxy():
    theta = rng.uniform(-np.pi, np.pi, size=(200, 3))
    ours = matrix_from_euler_zxy(theta)
    ref = Rotation.from_euler("ZXY", theta).as_matrix()
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_matrix_is_product_of_elementary_rotations():
    theta = rng.uniform(-3, 3, size=(20, 3))
    ref = rot_z(theta[:, 0]) @ rot_x(theta[:, 1]) @ rot_y(theta[:, 2])
    np.testing.assert_allclose(matrix_from_euler_zxy(theta), ref, atol=1e-12)


def test_batch_shapes_are_preserved():
    """Any leading shape, each element its own rotation (against scipy one by one, not against dessin
    itself): a batch that mixed up its elements' order would fail here, whatever its shape."""
    theta = rng.uniform(-1, 1, size=(4, 5, 3))
    r = matrix_from_euler_zxy(theta)
    assert r.shape == (4, 5, 3, 3)
    for i, j in np.ndindex(4, 5):
        np.testing.assert_allclose(r[i, j], Rotation.from_euler("ZXY", theta[i, j]).as_matrix(), atol=1e-12)
    back = euler_zxy_from_matrix(r)
    assert back.shape == (4, 5, 3)
    np.testing.assert_allclose(back, theta, atol=1e-9)
    a = rng.uniform(-3, 3, size=(2, 3))
    for rot, axis in ((rot_x, "x"), (rot_y, "y"), (rot_z, "z")):
        m = rot(a)
        assert m.shape == (2, 3, 3, 3)
        for i, j in np.ndindex(2, 3):
            np.testing.assert_allclose(m[i, j], Rotation.from_euler(axis, a[i, j]).as_matrix(), atol=1e-12)


def test_principal_inverse_round_trips():
    theta = np.column_stack(
        [rng.uniform(-3, 3, 300), rng.uniform(-1.5, 1.5, 300), rng.uniform(-3, 3, 300)]
    )
    back = euler_zxy_from_matrix(matrix_from_euler_zxy(theta))
    np.testing.assert_allclose(back, theta, atol=1e-9)


@pytest.mark.parametrize("x", [np.pi / 2, -np.pi / 2])
def test_gimbal_lock_gives_the_same_rotation(x):
    theta = np.array([0.4, x, -0.3])
    r = matrix_from_euler_zxy(theta)
    np.testing.assert_allclose(matrix_from_euler_zxy(euler_zxy_from_matrix(r)), r, atol=1e-9)
    near = euler_zxy_from_matrix(r, reference=theta + 1e-3)
    np.testing.assert_allclose(near, theta, atol=2e-3)


def test_reference_keeps_a_path_continuous_through_the_singularity():
    # Abduct through x = 90 degrees while z and y turn: no step may jump.
    t = np.linspace(0, 1, 400)
    path = np.column_stack([0.5 * t, np.pi / 2 * 0.6 + 0.8 * t, -0.7 * t])  # crosses pi/2
    prev = path[0]
    out = []
    for r in matrix_from_euler_zxy(path):
        prev = euler_zxy_from_matrix(r, reference=prev)
        out.append(prev)
    out = np.array(out)
    np.testing.assert_allclose(matrix_from_euler_zxy(out), matrix_from_euler_zxy(path), atol=1e-6)
    assert np.max(np.abs(np.diff(out, axis=0))) < 0.05


def test_axes_match_scipy_partial_rotations():
    parent = Rotation.random(10, random_state=3).as_matrix()
    theta = rng.uniform(-2, 2, size=(10, 3))
    axes = euler_zxy_axes(parent, theta)
    for k in range(10):
        rz = Rotation.from_euler("Z", theta[k, 0]).as_matrix()
        rzx = rz @ Rotation.from_euler("X", theta[k, 1]).as_matrix()
        np.testing.assert_allclose(axes[k, 0], parent[k] @ [0, 0, 1], atol=1e-12)
        np.testing.assert_allclose(axes[k, 1], parent[k] @ rz @ [1, 0, 0], atol=1e-12)
        np.testing.assert_allclose(axes[k, 2], parent[k] @ rzx @ [0, 1, 0], atol=1e-12)


def test_axes_are_derivatives_of_the_rotation():
    # d/dtheta_k R = [a_k]x R: the axes are the angular velocity directions.
    theta = np.array([0.3, -0.5, 1.1])
    r = matrix_from_euler_zxy(theta)
    axes = euler_zxy_axes(np.eye(3), theta)
    h = 1e-6
    for k in range(3):
        d = theta.copy()
        d[k] += h
        dr = (matrix_from_euler_zxy(d) - r) / h
        w = dr @ r.T
        omega = np.array([w[2, 1], w[0, 2], w[1, 0]])
        np.testing.assert_allclose(omega, axes[k], atol=1e-5)

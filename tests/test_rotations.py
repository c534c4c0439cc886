"""Orientation helpers against eq. (2) of the paper."""

import numpy as np
import pytest

from dexgrip import rotations as R


def test_euler_quat_matrix_agree() -> None:
    rng = np.random.default_rng(0)
    for _ in range(50):
        q = R.random_quat(rng)
        e = R.quat_to_euler(q)
        np.testing.assert_allclose(R.euler_to_matrix(e), R.quat_to_matrix(q), atol=1e-12)
        q2 = R.euler_to_quat(e)
        assert abs(abs(np.dot(q, q2)) - 1) < 1e-12


def test_eq2_is_rz_ry_rx() -> None:
    yaw = 0.3
    m = R.euler_to_matrix([0.0, 0.0, yaw])
    np.testing.assert_allclose(m @ [1, 0, 0], [np.cos(yaw), np.sin(yaw), 0], atol=1e-12)
    m = R.euler_to_matrix([0.2, 0.0, 0.0])  # roll about x moves +y towards +z
    assert (m @ [0, 1, 0])[2] > 0


def test_rotation_vector_between_small_turn() -> None:
    q0 = R.euler_to_quat([0.1, -0.2, 0.3])
    dq = R.euler_to_quat([0.0, 0.0, 0.05])
    v = R.rotation_vector_between(q0, R.quat_multiply(dq, q0))
    np.testing.assert_allclose(v, [0, 0, 0.05], atol=1e-12)


@pytest.mark.parametrize(
    "bad", [[0, 0, 0, 0], (0.0, 0.0, 0.0, 0.0), [np.nan, 1, 0, 0], (1.0, "x", 0.0, 0.0), [1, 0, 0]]
)
def test_bad_quaternion(bad) -> None:
    for convert in (R.quat_to_matrix, R.quat_to_euler):
        with pytest.raises(ValueError, match="quaternion"):
            convert(bad)


def test_tuples_arrays_and_unnormalised_quaternions_agree() -> None:
    q = np.array([0.3, -0.5, 0.2, 0.7])
    expected = R.quat_to_euler(q / np.linalg.norm(q))
    for given in (q, tuple(q.tolist()), list(q), 3.0 * q):
        np.testing.assert_allclose(R.quat_to_euler(given), expected, rtol=0, atol=1e-15)
    single = R.quat_to_euler(tuple(q.astype(np.float32)))  # computed in float64 all the same
    assert single.dtype == np.float64
    np.testing.assert_allclose(single, expected, rtol=0, atol=1e-6)

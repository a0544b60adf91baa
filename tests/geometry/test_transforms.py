import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadnav.errors import InvalidInput
from quadnav.geometry import CameraMount, invert_transform, make_transform, matrix_to_rpy, rpy_to_matrix

angles = st.floats(-1.5, 1.5)


@given(angles, angles, st.floats(-3.1, 3.1))
def test_rpy_round_trip(r, p, y):
    R = rpy_to_matrix(r, p, y)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(matrix_to_rpy(R), (r, p, y), atol=1e-9)


@given(angles, angles, angles, st.lists(st.floats(-5, 5), min_size=3, max_size=3))
def test_invert_transform(r, p, y, t):
    T = make_transform(rpy_to_matrix(r, p, y), t)
    np.testing.assert_allclose(T @ invert_transform(T), np.eye(4), atol=1e-12)


def test_camera_mount_looks_forward_and_down():
    m = CameraMount(pitch_rad=np.deg2rad(30))
    T = m.T_body_camera(0.0)
    z = T[:3, :3] @ [0, 0, 1]
    np.testing.assert_allclose(z, [np.cos(np.deg2rad(30)), 0, -np.sin(np.deg2rad(30))], atol=1e-12)
    # optical x (image right) points to the body's right (-y)
    np.testing.assert_allclose(T[:3, :3] @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    left = m.T_body_camera(np.deg2rad(90 - 10))[:3, :3] @ [0, 0, 1]
    assert left[1] > 0.9 * np.cos(np.deg2rad(30))
    with pytest.raises(InvalidInput, match="outside"):
        m.T_body_camera(np.deg2rad(85))


def test_fit_plane_recovers_a_known_plane_and_its_residual():
    from quadnav.geometry import fit_plane

    rng = np.random.default_rng(0)
    x, y = rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50)
    coef, rms = fit_plane(x, y, 0.2 * x - 0.1 * y + 0.05)
    np.testing.assert_allclose(coef, [0.2, -0.1, 0.05], atol=1e-12)
    assert rms < 1e-12
    _, rms = fit_plane(x, y, np.where(x > 0, 0.09, 0.0))  # a step is no plane
    assert rms > 0.02

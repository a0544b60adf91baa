import numpy as np
import pytest

from quadnav.errors import InvalidInput
from quadnav.types import BezierPath, CameraIntrinsics, DepthFrame, HeightMap, JointTargets


def test_intrinsics_validation():
    k = CameraIntrinsics.oakd_400p()
    assert k.shape == (400, 640)
    with pytest.raises(InvalidInput):
        CameraIntrinsics(fx=-1, fy=1, cx=0, cy=0, width=10, height=10)
    with pytest.raises(InvalidInput):
        CameraIntrinsics(fx=float("nan"), fy=1, cx=0, cy=0, width=10, height=10)


def test_depth_frame_checks_shape_dtype_and_is_readonly():
    k = CameraIntrinsics(fx=10, fy=10, cx=2, cy=2, width=4, height=3)
    f = DepthFrame(np.ones((3, 4), np.float32), k, np.eye(4))
    assert f.valid_fraction == 1.0
    with pytest.raises(ValueError):
        f.depth[0, 0] = 2.0
    with pytest.raises(InvalidInput, match="float32"):
        DepthFrame(np.ones((3, 4)), k, np.eye(4))
    with pytest.raises(InvalidInput, match="does not match"):
        DepthFrame(np.ones((4, 4), np.float32), k, np.eye(4))
    with pytest.raises(InvalidInput, match="T_body_camera"):
        DepthFrame(np.ones((3, 4), np.float32), k, np.eye(3))


def test_heightmap_save_load_and_mapping(tmp_path):
    elev = np.random.default_rng(0).normal(size=(5, 7)).astype(np.float32)
    elev[1, 2] = np.nan
    hm = HeightMap({"elevation": elev, "unknown": np.isnan(elev)}, 0.05, (-0.1, -0.2), meta={"a": 1})
    p = hm.save(tmp_path / "m.npz")
    back = HeightMap.load(p)
    np.testing.assert_array_equal(back["elevation"], elev)
    assert back.header() == hm.header()
    cells = np.array([[0, 0], [4, 6]])
    np.testing.assert_array_equal(hm.xy_to_cell(hm.cell_to_xy(cells)), cells)
    with pytest.raises(InvalidInput, match="no layer"):
        hm["walls"]
    with pytest.raises(InvalidInput):
        HeightMap({"a": np.zeros((2, 2)), "b": np.zeros((3, 2))}, 0.05, (0, 0))


def test_bezier_endpoints_and_curvature():
    # a quarter-ish turn: curvature positive (left)
    b = BezierPath(np.array([[[0, 0], [1, 0], [1, 1]]], float))
    np.testing.assert_allclose(b.evaluate(0.0)[0], [0, 0])
    np.testing.assert_allclose(b.evaluate(1.0)[0], [1, 1])
    assert np.all(b.curvature(np.linspace(0, 1, 5)) > 0)
    straight = BezierPath(np.array([[[0, 0], [1, 0], [2, 0]]], float))
    assert straight.length_m == pytest.approx(2.0)
    with pytest.raises(InvalidInput):
        BezierPath(np.zeros((0, 3, 2)))


def test_joint_targets():
    JointTargets(np.zeros((4, 3)))
    with pytest.raises(InvalidInput):
        JointTargets(np.zeros((4, 2)))

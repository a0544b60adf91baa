import math

import cv2
import numpy as np
import pytest
from realdata import need, read_pcd_xyz
from scenes import FLOOR_Z, robot_frames

from quadnav.errors import InvalidInput
from quadnav.geometry.transforms import CameraMount
from quadnav.perception.cloud import depth_to_points, merge_views
from quadnav.types import CameraIntrinsics, DepthFrame

K = CameraIntrinsics(fx=400.0, fy=410.0, cx=31.5, cy=23.5, width=64, height=48)


def test_known_pixels_in_the_optical_frame():
    z = np.full(K.shape, np.nan, np.float32)
    z[23, 31] = 2.0  # 0.5 px left/up of the principal point
    z[0, 63] = 1.0
    c = depth_to_points(z, K)
    assert c.frame == "camera" and len(c) == 2
    np.testing.assert_allclose(c.points[0], [1.0 * 31.5 / 400, -23.5 / 410, 1.0], rtol=1e-6)
    np.testing.assert_allclose(c.points[1], [-0.5 * 2 / 400, -0.5 * 2 / 410, 2.0], rtol=1e-6)


def test_paper_equations_after_the_frame_conversion():
    """Paper eqs. 3.0-5.0: X = depth, Y = x_img * depth / f (right), Z = y_img * depth / f (up)."""
    rng = np.random.default_rng(0)
    k = CameraIntrinsics(fx=500.0, fy=500.0, cx=31.5, cy=23.5, width=64, height=48)
    z = (0.5 + 3 * rng.random(k.shape)).astype(np.float32)
    p = depth_to_points(z, k).points  # optical (x right, y down, z forward)
    v, u = np.mgrid[0:48, 0:64]
    x_img, y_img = (u - k.cx).ravel(), (k.cy - v).ravel()  # image coordinates from the centre, y up
    X, Y, Z = z.ravel(), x_img * z.ravel() / 500.0, y_img * z.ravel() / 500.0
    np.testing.assert_allclose(np.stack([p[:, 2], p[:, 0], -p[:, 1]], 1), np.stack([X, Y, Z], 1), rtol=1e-5, atol=1e-6)
    # REP 103 (x forward, y LEFT, z up) is the paper's frame with Y negated
    mount = CameraMount(pan_axis_xyz=(0, 0, 0), camera_offset_xyz=(0, 0, 0), pitch_rad=0.0)
    body = depth_to_points(z, k, T_body_camera=mount.T_body_camera(0.0)).points
    np.testing.assert_allclose(body, np.stack([X, -Y, Z], 1), rtol=1e-5, atol=1e-6)


def test_stride_and_range():
    z = np.full(K.shape, 2.0, np.float32)
    assert len(depth_to_points(z, K, stride=2)) == 24 * 32
    assert len(depth_to_points(z, K, max_depth_m=1.0)) == 0


def test_merge_views_puts_the_floor_and_a_box_where_they_are():
    box = (1.0, 1.3, 0.9, 1.3, FLOOR_Z, FLOOR_Z + 0.2)  # to the front-left: seen only by the +45 deg view
    frames = robot_frames([box], pans_deg=(-45.0, 0.0, 45.0))
    cloud = merge_views(frames)
    assert cloud.frame == "body"
    assert len(cloud) == sum(np.isfinite(f.depth).sum() for f in frames)
    p = cloud.points
    eps = 1e-3
    on_box = (p[:, 0] > 1.0 - eps) & (p[:, 0] < 1.3 + eps) & (p[:, 1] > 0.9 - eps) & (p[:, 1] < 1.3 + eps)
    assert on_box.sum() > 1000
    assert np.all(np.abs(p[~on_box, 2] - FLOOR_Z) < 1e-4)  # every other point is on the floor
    bp = p[on_box]
    assert bp[:, 2].max() == pytest.approx(FLOOR_Z + 0.2, abs=1e-4)
    # only the +45 deg view (the last) sees it
    n0 = sum(np.isfinite(f.depth).sum() for f in frames[:2])
    assert not on_box[:n0].any()


@pytest.mark.parametrize("pan_deg", [-80.0, -30.0, 60.0, 80.0])
def test_any_pan_angle_up_to_80(pan_deg):
    c, s = math.cos(math.radians(pan_deg)), math.sin(math.radians(pan_deg))
    # the same box rotated about the pan axis, seen by the camera turned by the same angle
    ax = CameraMount().pan_axis_xyz
    cx, cy = 1.0 - ax[0], 0.0
    rx, ry = ax[0] + c * cx - s * cy, s * cx + c * cy
    rot_box = (rx - 0.1, rx + 0.1, ry - 0.1, ry + 0.1, FLOOR_Z, FLOOR_Z + 0.3)
    p = merge_views(robot_frames([rot_box], pans_deg=(pan_deg,))).points
    top = p[p[:, 2] > FLOOR_Z + 0.29]
    assert len(top) > 50
    assert np.all(np.abs(top[:, 0] - rx) < 0.1 + 1e-3) and np.all(np.abs(top[:, 1] - ry) < 0.1 + 1e-3)


def test_bad_views():
    frames = robot_frames([], pans_deg=(0.0,))
    with pytest.raises(InvalidInput, match="no views"):
        merge_views([])
    f = frames[0]
    with pytest.raises(InvalidInput, match="outside"):
        merge_views([DepthFrame(f.depth, f.intrinsics, f.T_body_camera, pan_rad=math.radians(85.0))])
    with pytest.raises(InvalidInput, match="all-invalid"):
        merge_views([DepthFrame(np.full(f.depth.shape, np.nan, np.float32), f.intrinsics, f.T_body_camera)])
    with pytest.raises(InvalidInput, match="not a DepthFrame"):
        merge_views([f.depth])
    with pytest.raises(InvalidInput, match="inf"):
        merge_views([DepthFrame(np.full(f.depth.shape, np.inf, np.float32), f.intrinsics, f.T_body_camera)])
    with pytest.raises(InvalidInput, match="does not match"):
        depth_to_points(np.ones((5, 5), np.float32), K)
    with pytest.raises(InvalidInput, match="stride"):
        depth_to_points(np.ones(K.shape, np.float32), K, stride=0)
    with pytest.raises(InvalidInput, match="T_body_camera"):
        depth_to_points(np.ones(K.shape, np.float32), K, T_body_camera=np.eye(3))
    with pytest.raises(InvalidInput, match="dtype"):
        depth_to_points(np.ones(K.shape, np.uint16), K)


def test_pcl_organised_cloud_is_reproduced():
    """PCL's own back-projection of the Kinect frame (README: within 1e-6 m on every valid pixel)."""
    root = need("pcl_boxes_on_carpet")
    pcd = sorted((root / "pcd").glob("*.pcd"))[0]
    tiff = root / "tiff" / (pcd.stem + "_depth.tiff")
    ref = read_pcd_xyz(pcd).reshape(-1, 3)
    mm = cv2.imread(str(tiff), cv2.IMREAD_UNCHANGED)
    assert mm.dtype == np.uint16
    z = mm.astype(np.float32) / 1000.0
    z[mm == 0] = np.nan
    k = CameraIntrinsics(fx=525.0, fy=525.0, cx=320.0, cy=240.0, width=640, height=480)
    cloud, pix = depth_to_points(z, k, return_pixels=True)  # optical frame, as PCL's
    assert len(cloud) == np.isfinite(ref[:, 2]).sum() > 200_000
    assert np.isfinite(ref[pix]).all()
    assert np.abs(cloud.points - ref[pix]).max() < 1e-6

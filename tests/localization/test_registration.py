"""Scan registration: the chamfer kernel against a plain reference, known-answer scenes,
the degeneracy rule, rejections and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadnav.errors import InvalidInput
from quadnav.geometry import CameraMount
from quadnav.localization import _kernels, obstacle_points, register_points, to_frame
from quadnav.localization.registration import YAW_LENGTH_M
from quadnav.types import CameraIntrinsics, DepthFrame


def _bilinear_ref(field, ox, oy, res, x, y, outside):
    u, v = (x - ox) / res - 0.5, (y - oy) / res - 0.5
    nx, ny = field.shape
    if u < 0 or v < 0 or u > nx - 1 or v > ny - 1:
        return outside
    i, j = min(int(u), nx - 2), min(int(v), ny - 2)
    fu, fv = u - i, v - j
    return float((1 - fu) * (1 - fv) * field[i, j] + (1 - fu) * fv * field[i, j + 1]
                 + fu * (1 - fv) * field[i + 1, j] + fu * fv * field[i + 1, j + 1])


def _chamfer_ref(dist, ox, oy, res, pts, cx, cy, yaw0, yaws, dxs, dys, dmax):
    out = np.empty((len(yaws), len(dxs), len(dys)))
    for k, t in enumerate(yaws):
        c, s = math.cos(yaw0 + t), math.sin(yaw0 + t)
        for a, dx in enumerate(dxs):
            for b, dy in enumerate(dys):
                d = [_bilinear_ref(dist, ox, oy, res, c * p[0] - s * p[1] + cx + dx,
                                   s * p[0] + c * p[1] + cy + dy, dmax) for p in pts]
                out[k, a, b] = np.mean(np.minimum(np.square(d), dmax * dmax))
    return out


def test_chamfer_kernel_matches_reference():
    rng = np.random.default_rng(3)
    dist = rng.uniform(0, 0.2, (40, 30))
    pts = rng.uniform(-0.3, 0.3, (25, 2))
    args = (dist, -0.1, 0.05, 0.02, pts, 0.3, 0.3, 0.2, np.array([-0.05, 0.0, 0.04]),
            np.array([-0.02, 0.0, 0.03]), np.array([-0.01, 0.02]), 0.1)
    np.testing.assert_allclose(_kernels.chamfer_search(*args), _chamfer_ref(*args), rtol=1e-12, atol=1e-15)


def _segment(p0, p1, step=0.01, noise=0.0, rng=None):
    n = int(np.hypot(*(np.subtract(p1, p0))) / step) + 1
    t = np.linspace(0, 1, n)[:, None]
    pts = (1 - t) * np.asarray(p0, float) + t * np.asarray(p1, float)
    if noise:
        pts = pts + rng.normal(0, noise, pts.shape)
    return pts


def _l_scene(rng, noise=0.005):
    """Two box faces (odom frame): one facing the robot, one side-on."""
    return np.concatenate([_segment((1.5, -0.6), (1.5, 0.2), noise=noise, rng=rng),
                           _segment((0.9, 0.5), (1.8, 0.5), noise=noise, rng=rng),
                           _segment((2.2, -1.0), (2.2, -0.4), noise=noise, rng=rng),
                           _segment((2.2, -1.0), (2.8, -1.0), noise=noise, rng=rng)])


def _body(points_odom, pose):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = points_odom - pose[:2]
    return np.column_stack((c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]))


@pytest.mark.parametrize("err", [(0.05, -0.04, 2.0), (-0.1, 0.08, -4.0), (0.0, 0.0, 0.0), (0.12, 0.0, 5.0)])
def test_recovers_a_known_offset(err):
    rng = np.random.default_rng(0)
    true = np.array([0.2, -0.1, 0.3])
    ref = _l_scene(rng)
    scan = _body(_l_scene(rng), true)  # a second, independently noisy look at the same faces
    guess = true + [err[0], err[1], math.radians(err[2])]
    m = register_points(scan, ref, guess)
    assert m.applied, m.reason
    assert m.constrained == 3
    assert np.hypot(*(m.pose[:2] - true[:2])) < 0.01
    assert abs(m.pose[2] - true[2]) < math.radians(0.3)


def test_straight_wall_fixes_only_the_distance_and_heading():
    rng = np.random.default_rng(1)
    wall = _segment((1.2, -1.0), (1.2, 1.0), noise=0.003, rng=rng)  # wall across x = 1.2
    true = np.array([0.0, 0.0, 0.0])
    scan = _body(_segment((1.2, -1.0), (1.2, 1.0), noise=0.003, rng=rng), true)
    guess = np.array([0.06, 0.07, math.radians(2.0)])
    m = register_points(scan, wall, guess)
    assert m.applied, m.reason
    assert m.constrained == 2
    assert abs(m.pose[0] - true[0]) < 0.01  # the distance to the wall is fixed
    assert abs(m.pose[2] - true[2]) < math.radians(0.5)
    assert abs(m.pose[1] - guess[1]) < 0.01  # the slide along it is left to the odometry


def test_rejects_thin_evidence_and_far_offsets():
    rng = np.random.default_rng(2)
    ref = _l_scene(rng)
    few = register_points(_body(ref[:10], np.zeros(3)), ref, np.zeros(3))
    assert not few.applied and "points" in few.reason
    assert np.array_equal(few.pose, np.zeros(3)) and np.array_equal(few.correction, np.zeros(3))
    far = register_points(_body(_l_scene(rng), np.zeros(3)), ref, np.array([0.0, 0.0, math.radians(20.0)]))
    assert not far.applied
    # 0.4 m along x: the faces across x no longer overlap, the side faces still pin y and yaw
    slid = register_points(_body(_l_scene(rng), np.zeros(3)), ref, np.array([0.4, 0.0, 0.0]))
    assert not slid.applied or (abs(slid.correction[0]) < 0.01 and np.hypot(*slid.pose[1:]) < 0.01)
    unrelated = register_points(_body(_segment((-2, 3), (-1, 3)), np.zeros(3)), ref, np.zeros(3))
    assert not unrelated.applied


@settings(max_examples=25, deadline=None)
@given(dx=st.floats(-0.1, 0.1), dy=st.floats(-0.1, 0.1), dth=st.floats(-4.0, 4.0), seed=st.integers(0, 50))
def test_never_makes_the_pose_worse(dx, dy, dth, seed):
    rng = np.random.default_rng(seed)
    true = np.array([0.1, 0.2, -0.2])
    ref = _l_scene(rng, noise=0.01)
    scan = _body(_l_scene(rng, noise=0.01), true)
    guess = true + [dx, dy, math.radians(dth)]
    m = register_points(scan, ref, guess)
    # Measured in the metric the correction is projected in: (x, y, yaw * YAW_LENGTH_M). Keeping
    # only the constrained directions cannot lengthen the error there (it can trade y for yaw).
    scale = np.array([1.0, 1.0, YAW_LENGTH_M])
    before = np.linalg.norm((guess - true) * scale)
    after = np.linalg.norm((m.pose - true) * scale)
    assert after <= max(before, 0.015)


def test_bad_input_is_rejected_clearly():
    ref = np.zeros((40, 2))
    with pytest.raises(InvalidInput, match=r"\(n, 2\)"):
        register_points(np.zeros((40, 3)), ref, np.zeros(3))
    with pytest.raises(InvalidInput, match="guess"):
        register_points(ref, ref, [0.0, np.nan, 0.0])
    with pytest.raises(InvalidInput, match="finite"):
        register_points(np.full((40, 2), np.nan), ref, np.zeros(3))
    with pytest.raises(InvalidInput, match="positive"):
        register_points(ref, ref, np.zeros(3), raster_m=0.0)


def test_to_frame_inverts_the_body_transform():
    rng = np.random.default_rng(4)
    pose = np.array([1.0, -2.0, 2.5])
    p = rng.normal(size=(10, 2))
    np.testing.assert_allclose(_body(to_frame(p, pose), pose), p, atol=1e-12)


def _wall_frame(x_wall: float, pan_rad: float = 0.0) -> DepthFrame:
    """A flat floor and a vertical wall at body x = x_wall, rendered exactly for the default mount."""
    k = CameraIntrinsics(fx=120.0, fy=120.0, cx=79.5, cy=49.5, width=160, height=100, baseline_m=0.075)
    T = CameraMount().T_body_camera(pan_rad)
    v, u = np.mgrid[0:k.height, 0:k.width]
    rays_c = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
    rays_b = rays_c @ T[:3, :3].T
    o = T[:3, 3]
    floor_z = -0.2
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(rays_b[..., 2] < 0, (floor_z - o[2]) / rays_b[..., 2], np.inf)
        t_wall = np.where(rays_b[..., 0] > 0, (x_wall - o[0]) / rays_b[..., 0], np.inf)
    t = np.minimum(t_floor, t_wall)
    depth = np.where(np.isfinite(t), t, np.nan).astype(np.float32)  # ray length = depth for unit-z rays
    return DepthFrame(depth, k, T), floor_z


def test_obstacle_points_lie_on_the_wall():
    frame, floor_z = _wall_frame(1.3)
    pts = obstacle_points([frame], floor_z_m=floor_z, stride=2)
    assert len(pts) > 50
    np.testing.assert_allclose(pts[:, 0], 1.3, atol=1e-6)
    none = obstacle_points([frame], floor_z_m=floor_z, max_range_m=1.0)
    assert len(none) == 0
    with pytest.raises(InvalidInput):
        obstacle_points([frame], floor_z_m=float("nan"))

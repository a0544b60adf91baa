"""Depth image -> point cloud (paper 4.4.1) and the panoramic merge of views (paper 4.4.2).

Frames. The paper's equations 3.0-5.0 give a point as ``X = depth`` (forward),
``Y = x_image * depth / f`` (*right*), ``Z = y_image * depth / f`` (up), with image
coordinates measured from the image centre. quadnav computes the same point in the camera
optical frame of OpenCV (x right, y down, z forward)::

    x = (u - cx) * Z / fx,   y = (v - cy) * Z / fy,   z = Z

so the paper's point is ``(X, Y, Z)_paper = (z, x, -y)`` and the REP-103 camera-aligned point
(x forward, y *left*, z up) is ``(z, -x, -y)``. Given ``T_body_camera`` (from
:meth:`quadnav.geometry.transforms.CameraMount.T_body_camera`) the points are mapped into the
body frame, which also performs the paper's pan rotation (equation "3.0" of 4.4.2) about the
servo axis, including the camera's offset from that axis and its downward tilt.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from quadnav.errors import InvalidInput
from quadnav.perception.disparity import check_image
from quadnav.perception.ground import normalized_coords
from quadnav.types import CameraIntrinsics, DepthFrame, PointCloud

__all__ = ["depth_to_points", "transform_points", "merge_views", "check_frames", "MAX_PAN_RAD"]

#: The pan servo turns the camera up to 80 degrees either way (paper 4.4.2).
MAX_PAN_RAD = float(np.deg2rad(80.0))


def transform_points(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 transform to (N, 3) points in float64 arithmetic; the result is float32.

    Written out term by term so that the numba fused kernel computes bit-identical values.
    """
    T = np.asarray(T, dtype=np.float64)
    p = points.astype(np.float64)
    out = np.empty(points.shape, np.float32)
    for r in range(3):
        out[:, r] = T[r, 0] * p[:, 0] + T[r, 1] * p[:, 1] + T[r, 2] * p[:, 2] + T[r, 3]
    return out


def depth_to_points(depth: np.ndarray, intrinsics: CameraIntrinsics, *, T_body_camera: np.ndarray | None = None,
                    stride: int = 1, min_depth_m: float = 0.0, max_depth_m: float = np.inf,
                    return_pixels: bool = False) -> PointCloud | tuple[PointCloud, np.ndarray]:
    """Back-project a depth image to 3-D points (paper eqs. 3.0-5.0, REP-103 frames).

    Parameters
    ----------
    depth : ndarray, shape (H, W), float
        Depth along the optical axis [m]; NaN / non-positive invalid.
    intrinsics : CameraIntrinsics
        Pinhole model; must match ``depth.shape``.
    T_body_camera : ndarray, shape (4, 4), optional
        Pose of the optical frame in the body frame. Without it the points stay in the
        optical frame (``frame="camera"``: x right, y down, z forward).
    stride : int
        Use every ``stride``-th row and column.
    min_depth_m, max_depth_m : float
        Valid depth range [m]; others are dropped.
    return_pixels : bool
        Also return the flat pixel index ``v * W + u`` of every point.

    Returns
    -------
    PointCloud
        (N, 3) float32 points of the valid pixels, row-major pixel order; optionally with the
        (N,) int64 pixel indices.
    """
    check_image("depth", depth)
    if not isinstance(intrinsics, CameraIntrinsics):
        raise InvalidInput(f"intrinsics must be a CameraIntrinsics, got {type(intrinsics).__name__}")
    if depth.shape != intrinsics.shape:
        raise InvalidInput(f"depth shape {depth.shape} does not match the intrinsics {intrinsics.shape}")
    if int(stride) != stride or stride < 1:
        raise InvalidInput(f"stride must be a positive integer, got {stride}")
    k = intrinsics
    H, W = depth.shape
    vs = np.arange(0, H, stride)
    us = np.arange(0, W, stride)
    z = depth[::stride, ::stride].astype(np.float32)
    valid = (z >= min_depth_m) & (z <= max_depth_m) & (z > 0)
    vi, ui = np.nonzero(valid)
    zv = z[vi, ui]
    xn_all, yn_all = normalized_coords(k)
    xn = xn_all[us[ui]]
    yn = yn_all[vs[vi]]
    # float64 arithmetic, one rounding to float32 at the end (the fused kernel does the same)
    p64 = np.empty((zv.size, 3), np.float64)
    p64[:, 0] = xn * zv
    p64[:, 1] = yn * zv
    p64[:, 2] = zv
    frame = "camera"
    if T_body_camera is not None:
        T = np.asarray(T_body_camera, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InvalidInput(f"T_body_camera must be a finite 4x4 transform, got shape {T.shape}")
        pts = transform_points(T, p64)
        frame = "body"
    else:
        pts = p64.astype(np.float32)
    cloud = PointCloud(pts, frame=frame)
    if return_pixels:
        return cloud, vs[vi] * W + us[ui]
    return cloud


def check_frames(frames: Sequence[DepthFrame], *, max_pan_rad: float = MAX_PAN_RAD,
                 check_depth: bool = True) -> list[DepthFrame]:
    """Validate a list of views: non-empty, DepthFrames, pan within +-``max_pan_rad``, usable depth.

    ``check_depth=False`` skips the (full-image) inf and all-invalid checks for callers that
    make them on their own pass over the pixels.
    """
    if isinstance(frames, DepthFrame):
        frames = [frames]
    frames = list(frames) if frames is not None else []
    if not frames:
        raise InvalidInput("no views: perception needs at least one DepthFrame")
    for n, f in enumerate(frames):
        if not isinstance(f, DepthFrame):
            raise InvalidInput(f"view {n} is a {type(f).__name__}, not a DepthFrame")
        if not np.isfinite(f.pan_rad) or abs(f.pan_rad) > max_pan_rad + 1e-9:
            raise InvalidInput(f"view {n}: pan angle {np.rad2deg(f.pan_rad):.1f} deg is outside "
                               f"+-{np.rad2deg(max_pan_rad):.0f} deg")
        if check_depth and np.isinf(f.depth).any():
            raise InvalidInput(f"view {n}: depth contains inf (invalid pixels must be NaN)")
    if check_depth and all(f.valid_fraction == 0.0 for f in frames):
        raise InvalidInput("all views have all-invalid depth (no finite positive pixel)")
    return frames


def merge_views(frames: Sequence[DepthFrame], *, stride: int = 1, min_depth_m: float = 0.0,
                max_depth_m: float = np.inf, max_pan_rad: float = MAX_PAN_RAD) -> PointCloud:
    """Merge any number of views into one body-frame cloud (paper 4.4.2).

    Each view's points are mapped by its own ``T_body_camera`` (which contains the pan
    rotation about the servo axis and the camera's offset from it), so views at -45, 0 and
    +45 deg make a panorama.

    Parameters
    ----------
    frames : sequence of DepthFrame
        The views; pan angles within +-``max_pan_rad`` (80 deg).
    stride, min_depth_m, max_depth_m : see :func:`depth_to_points`.

    Returns
    -------
    PointCloud
        All valid points, view after view, in the body frame.
    """
    frames = check_frames(frames, max_pan_rad=max_pan_rad)
    parts = [depth_to_points(f.depth, f.intrinsics, T_body_camera=f.T_body_camera, stride=stride,
                             min_depth_m=min_depth_m, max_depth_m=max_depth_m).points for f in frames]
    return PointCloud(np.concatenate(parts, axis=0), frame="body")

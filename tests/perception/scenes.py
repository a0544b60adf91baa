"""Analytic test scenes: a floor plane and axis-aligned boxes ray-cast from a known camera pose.

Everything is in the body frame: the floor is the plane ``z = floor_z`` and boxes are
``(xmin, xmax, ymin, ymax, zmin, zmax)``. Depth is along the optical axis (the ray parameter
for a direction whose optical z is 1), NaN where nothing is hit within ``max_range``.
"""

from __future__ import annotations

import numpy as np

from quadnav.geometry.transforms import CameraMount
from quadnav.types import CameraIntrinsics, DepthFrame

BODY_HEIGHT = 0.17  # body origin above the floor [m]
FLOOR_Z = -BODY_HEIGHT


def render_depth(intr: CameraIntrinsics, T_body_camera: np.ndarray, *, floor_z: float | None = FLOOR_Z,
                 boxes=(), max_range: float = 12.0) -> np.ndarray:
    H, W = intr.shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    dc = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u)], axis=-1)
    R = np.asarray(T_body_camera)[:3, :3]
    o = np.asarray(T_body_camera)[:3, 3]
    d = dc @ R.T  # body-frame direction, optical z component 1
    t = np.full((H, W), np.inf)
    if floor_z is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            tf = (floor_z - o[2]) / d[..., 2]
        t = np.where((d[..., 2] < 0) & (tf > 0), tf, t)
    for b in boxes:
        lo = np.array([b[0], b[2], b[4]])
        hi = np.array([b[1], b[3], b[5]])
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo - o) / d
            t2 = (hi - o) / d
        tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
        hit = (tmax >= tmin) & (tmax > 0)
        th = np.where(tmin > 0, tmin, tmax)
        t = np.where(hit & (th < t), th, t)
    t[t > max_range] = np.inf
    out = t.astype(np.float32)
    out[~np.isfinite(out)] = np.nan
    return out


def add_stereo_noise(depth: np.ndarray, intr: CameraIntrinsics, *, sigma_px: float = 0.15, subpixel_bits: int = 3,
                     dropout: float = 0.01, seed: int = 0) -> np.ndarray:
    """OAK-D-like noise: Gaussian disparity noise, subpixel quantisation, random dropouts."""
    rng = np.random.default_rng(seed)
    fb = intr.fx * intr.baseline_m
    d = fb / depth.astype(np.float64)
    d = d + rng.normal(0.0, sigma_px, d.shape)
    q = 2.0 ** subpixel_bits
    d = np.round(d * q) / q
    z = fb / d
    z[(d <= 0) | (rng.random(d.shape) < dropout)] = np.nan
    z[z < 0.35] = np.nan
    return z.astype(np.float32)


def robot_frames(boxes=(), *, pans_deg=(-45.0, 0.0, 45.0), mount: CameraMount | None = None,
                 intr: CameraIntrinsics | None = None, noise: bool = False, seed: int = 0,
                 floor_z: float | None = FLOOR_Z, color: bool = False) -> list[DepthFrame]:
    mount = mount or CameraMount()
    intr = intr or CameraIntrinsics.oakd_400p()
    frames = []
    for n, p in enumerate(pans_deg):
        T = mount.T_body_camera(np.deg2rad(p))
        z = render_depth(intr, T, floor_z=floor_z, boxes=boxes)
        z[z < 0.35] = np.nan
        if noise:
            z = add_stereo_noise(z, intr, seed=seed + n)
        c = None
        if color:
            c = np.zeros(intr.shape + (3,), np.uint8)
            c[..., 1] = 120
        frames.append(DepthFrame(z, intr, T, pan_rad=float(np.deg2rad(p)), color=c))
    return frames

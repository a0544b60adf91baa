"""Plain numpy references of the sim kernels, for the kernel-vs-reference tests and benchmarks.

Not used at run time.
"""

from __future__ import annotations

import numpy as np


def stereo_depth_numpy(z_true: np.ndarray, normal: np.ndarray, uniform: np.ndarray, fB: float, sigma_d: float,
                       q_step: float, d_max: float, min_depth: float, max_depth: float, dropout: float,
                       edge_jump: float, use_noise: bool, use_edges: bool, use_band: bool) -> np.ndarray:
    """Vectorised numpy version of :func:`quadnav.sim._kernels.stereo_depth_kernel`."""
    z = z_true.astype(np.float64)
    hit = z > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        disp = np.where(hit, fB / np.where(hit, z, 1.0), 0.0)
    H, W = disp.shape
    u = np.arange(W, dtype=np.float64)[None, :]
    ur = u - disp
    bad = ~hit
    if use_edges:
        # minimum of (u' - d(u')) over u' > u: reverse cumulative minimum, shifted by one
        rev_min = np.minimum.accumulate(ur[:, ::-1], axis=1)[:, ::-1]
        m = np.full_like(ur, np.inf)
        m[:, :-1] = rev_min[:, 1:]
        bad |= hit & (ur >= m)
        jump = np.zeros((H, W), dtype=bool)
        dv = np.abs(np.diff(disp, axis=0)) > edge_jump
        du = np.abs(np.diff(disp, axis=1)) > edge_jump
        jump[1:, :] |= dv
        jump[:-1, :] |= dv
        jump[:, 1:] |= du
        jump[:, :-1] |= du
        bad |= jump
    if use_band:
        bad |= u - disp < 0.0
    bad |= (disp > d_max) | (z < min_depth)
    d = disp
    if use_noise:
        d = disp + sigma_d * normal.astype(np.float64)
        d = np.floor(d / q_step + 0.5) * q_step
        bad |= uniform < dropout
    bad |= (d <= 0.0) | (d > d_max)
    with np.errstate(divide="ignore", invalid="ignore"):
        zz = np.where(bad, np.nan, fB / np.where(bad, 1.0, d))
    zz[(zz < min_depth) | (zz > max_depth)] = np.nan
    return zz.astype(np.float32)


def shade_numpy(depth: np.ndarray, gid: np.ndarray, normal: np.ndarray, rgb_table: np.ndarray, R: np.ndarray,
                origin: np.ndarray, fx: float, fy: float, cx: float, cy: float, light: np.ndarray, ambient: float,
                tex_amp: float, cell: float, seed_mix: int, noise: np.ndarray, sky: np.ndarray) -> np.ndarray:
    """Vectorised numpy version of :func:`quadnav.sim._kernels.shade_kernel`."""
    H, W = depth.shape
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones_like(u)], axis=-1)
    dirs = rays @ R.T
    nrm = normal.astype(np.float64)
    flip = np.sum(nrm * dirs, axis=-1) > 0
    nrm[flip] *= -1.0
    shade = ambient + (1.0 - ambient) * np.clip(-(nrm @ light), 0.0, 1.0)
    p = origin + depth[..., None].astype(np.float64) * dirs
    with np.errstate(invalid="ignore"):
        cells = np.floor(np.nan_to_num(p) / cell).astype(np.int64)
    h = (cells[..., 0] * 73856093) ^ (cells[..., 1] * 19349663) ^ (cells[..., 2] * 83492791) ^ np.int64(seed_mix)
    h = (h ^ (h >> 13)) * 1274126177
    tex = ((h >> 16) & 0xFFFF).astype(np.float64) / 65535.0 * 2.0 - 1.0
    f = shade * (1.0 + tex_amp * tex)
    col = rgb_table[np.maximum(gid, 0)] * f[..., None] + noise[..., None]
    col = np.where((gid >= 0)[..., None], col, sky + noise[..., None])
    return np.clip(np.floor(col + 0.5), 0, 255).astype(np.uint8)

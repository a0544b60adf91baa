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

"""Numba kernels of the simulated sensors (private; see :mod:`quadnav.sim.sensors`)."""

from __future__ import annotations

import numpy as np

from quadnav._jit import njit, register_warmup


@njit
def stereo_depth_kernel(z_true, normal, uniform, fB, sigma_d, q_step, d_max, min_depth, max_depth,
                        dropout, edge_jump, use_noise, use_edges, use_band, out):
    """Stereo depth from a true depth image (left camera is the reference).

    z_true (H, W) float32 [m], NaN or <= 0 where no surface; normal, uniform (H, W) float32
    pre-drawn N(0, 1) and U[0, 1) samples; out (H, W) float32 receives depth [m], NaN invalid.
    Steps per pixel: true disparity d = fB / z; invalid when occluded in the right image
    (ordering test: some pixel to the right projects at or left of u - d) or next to a
    disparity jump > edge_jump (use_edges), when u - d < 0 (use_band), when the true
    disparity exceeds d_max or the true depth is below min_depth; with use_noise, add
    sigma_d * normal, quantise to q_step, drop at rate ``dropout``; then invalid when the
    disparity exceeds d_max or the depth leaves [min_depth, max_depth].
    """
    H, W = z_true.shape
    disp = np.zeros((H, W), np.float64)
    for v in range(H):
        for u in range(W):
            z = z_true[v, u]
            if z > 0.0:  # False for NaN
                disp[v, u] = fB / z
    for v in range(H):
        # right-to-left running minimum of (u' - d(u')) over u' > u for the ordering test
        m = np.inf
        for u in range(W - 1, -1, -1):
            d = disp[v, u]
            ur = u - d
            bad = d <= 0.0
            if use_edges and not bad:
                if ur >= m:
                    bad = True
                else:
                    for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1)):
                        vv = v + dv
                        uu = u + du
                        if 0 <= vv < H and 0 <= uu < W:
                            if abs(disp[vv, uu] - d) > edge_jump:
                                bad = True
                                break
            if ur < m:
                m = ur
            if use_band and u - d < 0.0:
                bad = True
            if d > d_max or z_true[v, u] < min_depth:  # the true match lies beyond the search range
                bad = True
            if not bad and use_noise:
                d = d + sigma_d * normal[v, u]
                d = np.floor(d / q_step + 0.5) * q_step
                if uniform[v, u] < dropout:
                    bad = True
            if not bad and (d <= 0.0 or d > d_max):
                bad = True
            zz = np.nan
            if not bad:
                zz = fB / d
                if zz < min_depth or zz > max_depth:
                    zz = np.nan
            out[v, u] = zz
    return out


@register_warmup
def _warmup() -> None:
    z = np.ones((4, 5), np.float32)
    n = np.zeros((4, 5), np.float32)
    stereo_depth_kernel(z, n, n, 33.0, 0.1, 0.125, 95.0, 0.35, 10.0, 0.0, 1.5, True, True, True,
                        np.empty((4, 5), np.float32))

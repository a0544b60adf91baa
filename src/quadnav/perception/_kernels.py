"""Numba kernels of the perception stages (private).

Every kernel here sits behind a public wrapper that validates its input and allocates its
output, and has a plain numpy/Python reference implementation in ``tests/perception``.
Kernels write into caller-allocated arrays and never allocate large buffers themselves.
"""

from __future__ import annotations

import math

import numpy as np

from quadnav._jit import njit, register_warmup


@njit
def vdisparity_kernel(disp, step, n_bins, out):
    """Per-row histogram of disparities (paper eq. 2.0) into ``out`` (H, n_bins) int32.

    Bin ``k`` collects disparities that round to ``k * step``; NaN, non-positive and
    out-of-range values are skipped.
    """
    H, W = disp.shape
    inv = 1.0 / step
    for v in range(H):
        for u in range(W):
            d = disp[v, u]
            if not (d > 0.0 and d < np.inf):  # also rejects NaN
                continue
            k = int(math.floor(d * inv + 0.5))
            if k < n_bins:
                out[v, k] += 1


@njit
def depth_disparity_vdisp_kernel(depth, fb, min_z, max_z, step, n_bins, disp_out, hist_out):
    """Fused depth -> disparity (NaN invalid) and v-disparity histogram, one pass.

    ``disp_out`` of size 0 skips writing the disparity image (only the histogram is needed
    when there is no roll to remove). Returns (number of depths within [min_z, max_z], number
    of infinite depths).
    """
    H, W = depth.shape
    write = disp_out.size > 0
    inv = 1.0 / step
    nan = np.float32(np.nan)
    n_valid = 0
    n_inf = 0
    for v in range(H):
        for u in range(W):
            z = depth[v, u]
            if not (z >= min_z and z <= max_z):  # rejects NaN
                if write:
                    disp_out[v, u] = nan
                if z == np.inf or z == -np.inf:
                    n_inf += 1
                continue
            n_valid += 1
            d = fb / z
            if write:
                disp_out[v, u] = d
            k = int(math.floor(d * inv + 0.5))
            if k < n_bins:
                hist_out[v, k] += 1
    return n_valid, n_inf


@njit
def accumulate_points_kernel(points, floor, ox, oy, oz, w, D, G, Fc):
    """Accumulate (N, 3) points into density D, max-height G and floor-count Fc grids.

    The paper's first loop: voxel index ``floor((p - origin) / w)``; points outside the grid
    are dropped. The grids are z-first, shape (nz, nx, ny), so the points of a floor fall in
    one compact slab. ``floor`` (N,) uint8 flags floor points
    (``Fc`` counts them per voxel). ``G`` must start at -inf (:func:`occupancy_heightmap_kernel`
    turns the empty voxels' -inf to NaN).
    """
    nz, nx, ny = D.shape  # z-first layout: a floor (one z layer) is one compact slab
    Df = D.reshape(D.size)
    Gf = G.reshape(G.size)
    Ff = Fc.reshape(Fc.size)
    inv = 1.0 / w
    fnx = float(nx)
    fny = float(ny)
    fnz = float(nz)
    for n in range(points.shape[0]):
        px = points[n, 0]
        py = points[n, 1]
        pz = points[n, 2]
        fi = (px - ox) * inv
        fj = (py - oy) * inv
        fk = (pz - oz) * inv
        if not (fi >= 0.0 and fj >= 0.0 and fk >= 0.0 and fi < fnx and fj < fny and fk < fnz):  # rejects NaN
            continue
        idx = (int(fk) * nx + int(fi)) * ny + int(fj)
        Df[idx] += 1
        if pz > Gf[idx]:
            Gf[idx] = pz
        if floor[n]:
            Ff[idx] += 1


@njit
def accumulate_depth_kernel(depth, xn_cols, yn_rows, stride, min_z, max_z, T,
                            has_floor, f_slope, f_icpt, cy, fy, cos_r, sin_r, h_cam, h_over_fb, tol_m, tol_per_m,
                            ox, oy, oz, w, D, G, Fc):
    """Fused depth -> optical point -> body point -> voxel accumulation for one view.

    Equivalent to ``floor_mask_from_depth`` + ``depth_to_points`` + :func:`accumulate_points_kernel`
    without materialising the cloud. ``xn_cols[u] = (u - cx) / fx`` and
    ``yn_rows[v] = (v - cy) / fy`` are the normalised pixel coordinates. The floor test uses
    the ground line ``d_f(v') = f_slope * v' + f_icpt`` in the de-rolled row coordinate
    ``v' = cy + fy * (sin_r * xn + cos_r * yn)`` and the height above the floor
    ``h_cam - z * (d_f * h_over_fb)`` with ``h_over_fb = h_cam / (fx B)``.
    """
    H, W = depth.shape
    nz, nx, ny = D.shape  # z-first layout (see accumulate_points_kernel)
    # flat views: one index computation per point instead of three wrapped 3-D indexings
    Df = D.reshape(D.size)
    Gf = G.reshape(G.size)
    Ff = Fc.reshape(Fc.size)
    inv = 1.0 / w
    fnx = float(nx)
    fny = float(ny)
    fnz = float(nz)
    r00 = T[0, 0]
    r01 = T[0, 1]
    r02 = T[0, 2]
    r10 = T[1, 0]
    r11 = T[1, 1]
    r12 = T[1, 2]
    r20 = T[2, 0]
    r21 = T[2, 1]
    r22 = T[2, 2]
    t0 = T[0, 3]
    t1 = T[1, 3]
    t2 = T[2, 3]
    for v in range(0, H, stride):
        yn = yn_rows[v]
        row = depth[v]
        for u in range(0, W, stride):
            z = row[u]
            if not (z >= min_z and z <= max_z):
                continue
            xn = xn_cols[u]
            # float64 arithmetic, float32 result: the same values as depth_to_points
            x = xn * z
            y = yn * z
            bx = np.float32(r00 * x + r01 * y + r02 * z + t0)
            by = np.float32(r10 * x + r11 * y + r12 * z + t1)
            bz = np.float32(r20 * x + r21 * y + r22 * z + t2)
            fi = (bx - ox) * inv
            fj = (by - oy) * inv
            fk = (bz - oz) * inv
            if not (fi >= 0.0 and fj >= 0.0 and fk >= 0.0 and fi < fnx and fj < fny and fk < fnz):
                continue
            idx = (int(fk) * nx + int(fi)) * ny + int(fj)
            Df[idx] += 1
            if bz > Gf[idx]:
                Gf[idx] = bz
            if has_floor:
                vr = cy + fy * (sin_r * xn + cos_r * yn)
                df = f_slope * vr + f_icpt
                if df > 0.0:
                    hgt = h_cam - z * (df * h_over_fb)
                    if abs(hgt) <= tol_m + tol_per_m * z:
                        Ff[idx] += 1


@njit
def occupancy_heightmap_kernel(D, G, Fc, ox, oy, oz, w, sx, sy, sz, t_slope, t_min, t_max, paper_index,
                               O, top, col_density, reset):
    """The paper's second and third loops, fused: occupancy by threshold, floor heights, column max.

    Grids are z-first, shape (nz, nx, ny). A voxel is occupied when
    ``D > min(T_max, T_slope / r + T_min)``; ``r`` is the distance [m] from the sensor to the
    voxel centre, or with ``paper_index`` the literal ``sqrt(i^2 + j^2 + k^2)`` in voxel
    indices. ``top`` (nx, ny) receives the highest occupied ``G`` per column (NaN where none)
    and ``col_density`` the column's point count. Returns (sum of G over occupied floor voxels,
    number of them). A voxel is a floor voxel when most of its points are floor points.

    ``O`` (nz, nx, ny) is written, or skipped when it has size 0. Without ``reset``, ``G`` of
    the empty voxels becomes NaN (its documented value); with ``reset`` the accumulators are
    instead cleared for reuse (D = Fc = 0, G = -inf) as they are read.
    """
    nz, nx, ny = D.shape
    write_o = O.size > 0
    f_sum = 0.0
    f_n = 0
    nan = np.float32(np.nan)
    ninf = np.float32(-np.inf)
    for i in range(nx):
        for j in range(ny):
            top[i, j] = nan
            col_density[i, j] = 0
    for k in range(nz):
        zc = oz + (k + 0.5) * w - sz
        for i in range(nx):
            xc = ox + (i + 0.5) * w - sx
            for j in range(ny):
                d = D[k, i, j]
                if d == 0:
                    if not reset:
                        G[k, i, j] = nan  # empty: -inf from the accumulation becomes NaN
                    continue
                col_density[i, j] += d
                if paper_index:
                    r = math.sqrt(i * i + j * j + k * k)
                else:
                    yc = oy + (j + 0.5) * w - sy
                    r = math.sqrt(xc * xc + yc * yc + zc * zc)
                thr = t_max
                if r > 0.0:
                    thr = min(t_max, t_slope / r + t_min)
                g = G[k, i, j]
                if d > thr:
                    if write_o:
                        O[k, i, j] = True
                    if 2 * Fc[k, i, j] > d:
                        f_sum += g
                        f_n += 1
                    if not (g <= top[i, j]):  # first occupied voxel (NaN) or higher
                        top[i, j] = g
                if reset:
                    D[k, i, j] = 0
                    Fc[k, i, j] = 0
                    G[k, i, j] = ninf
    return f_sum, f_n


@njit
def hough_votes_kernel(hist, min_count, row_fraction, out):
    """Binarise a v-disparity image for the Hough transform into ``out`` (uint8 0/255).

    A cell votes when it holds at least ``min_count`` pixels and at least ``row_fraction`` of
    its row's largest count. Returns the number of voting cells.
    """
    H, n_bins = hist.shape
    n = 0
    for v in range(H):
        m = 0
        for k in range(n_bins):
            if hist[v, k] > m:
                m = hist[v, k]
        thr = row_fraction * m
        for k in range(n_bins):
            c = hist[v, k]
            if c >= min_count and c >= thr:
                out[v, k] = 255
                n += 1
            else:
                out[v, k] = 0
    return n


@njit
def band_wls_kernel(hist, step, slope, icpt, band, v_min):
    """Weighted least-squares sums of the histogram cells within ``band`` px of a line.

    For rows ``v >= v_min`` and bins ``k >= 1`` with ``|k*step - (slope*v + icpt)| <= band``,
    returns (sw, swv, swd, swvv, swvd) with weights = counts, v = row, d = k*step.
    """
    H, n_bins = hist.shape
    nb = int(math.ceil(band / step))
    sw = 0.0
    swv = 0.0
    swd = 0.0
    swvv = 0.0
    swvd = 0.0
    for v in range(v_min, H):
        centre = slope * v + icpt
        kc = int(np.rint(centre / step))
        for k in range(max(kc - nb, 1), min(kc + nb + 1, n_bins)):
            c = hist[v, k]
            if c == 0:
                continue
            d = k * step
            if abs(d - centre) > band:
                continue
            sw += c
            swv += c * v
            swd += c * d
            swvv += c * v * v
            swvd += c * v * d
    return sw, swv, swd, swvv, swvd


@njit
def shadow_sweep_kernel(order, ranges, leaf, occl, lo1, hi1, lo2, hi2, heights, slopes, size,
                        shadow_h, shadow_s):
    """Polar sweep of occlusion: cells by increasing range, a max segment tree over bearings.

    ``order`` lists cell ids by increasing ``ranges``; ``leaf[c]`` is the rank of cell ``c``'s
    centre bearing among all centre bearings. An occluder covers the bearing ranks
    ``[lo1, hi1]`` (and ``[lo2, hi2]`` when its span wraps at +-pi). Cells of equal range are
    all queried before any of them is inserted, so only strictly nearer occluders shadow.
    For every cell, ``shadow_h`` gets the max height and ``shadow_s`` the max ray slope of the
    nearer occluders whose angular span contains its bearing (-inf when none).
    """
    n = order.shape[0]
    tag_h = np.full(2 * size, -np.inf)
    tag_s = np.full(2 * size, -np.inf)
    start = 0
    while start < n:
        stop = start + 1
        while stop < n and ranges[order[stop]] == ranges[order[start]]:
            stop += 1
        for q in range(start, stop):
            c = order[q]
            p = leaf[c] + size
            bh = -np.inf
            bs = -np.inf
            while p >= 1:
                if tag_h[p] > bh:
                    bh = tag_h[p]
                if tag_s[p] > bs:
                    bs = tag_s[p]
                p >>= 1
            shadow_h[c] = bh
            shadow_s[c] = bs
        for q in range(start, stop):
            c = order[q]
            if not occl[c]:
                continue
            hv = heights[c]
            sv = slopes[c]
            for seg in range(2):
                lo = lo1[c] if seg == 0 else lo2[c]
                hi = hi1[c] if seg == 0 else hi2[c]
                if hi < lo:
                    continue
                lo += size
                hi += size + 1
                while lo < hi:
                    if lo & 1:
                        if hv > tag_h[lo]:
                            tag_h[lo] = hv
                        if sv > tag_s[lo]:
                            tag_s[lo] = sv
                        lo += 1
                    if hi & 1:
                        hi -= 1
                        if hv > tag_h[hi]:
                            tag_h[hi] = hv
                        if sv > tag_s[hi]:
                            tag_s[hi] = sv
                    lo >>= 1
                    hi >>= 1
        start = stop


@register_warmup
def _warmup() -> None:
    d = np.full((4, 4), 1.0, np.float32)
    h = np.zeros((4, 8), np.int32)
    vdisparity_kernel(d, 0.25, 8, h)
    depth_disparity_vdisp_kernel(d, 1.0, 0.1, 10.0, 0.25, 8, np.empty_like(d), h)
    depth_disparity_vdisp_kernel(d, 1.0, 0.1, 10.0, 0.25, 8, np.empty((0, 0), np.float32), h)
    D = np.zeros((2, 2, 2), np.int32)
    G = np.zeros((2, 2, 2), np.float32)
    Fc = np.zeros((2, 2, 2), np.int32)
    accumulate_points_kernel(np.zeros((1, 3), np.float32), np.zeros(1, np.uint8), 0.0, 0.0, 0.0, 1.0, D, G, Fc)
    xn = np.zeros(4)
    accumulate_depth_kernel(d, xn, xn, 1, 0.1, 10.0, np.eye(4), True, 1.0, 0.0, 1.0, 1.0, 1.0, 0.0, 1.0,
                            1.0, 0.1, 0.01, 0.0, 0.0, 0.0, 1.0, D, G, Fc)
    occupancy_heightmap_kernel(D, G, Fc, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, False,
                               np.zeros((2, 2, 2), np.bool_), np.zeros((2, 2), np.float32),
                               np.zeros((2, 2), np.int32), False)
    band_wls_kernel(h, 0.25, 0.1, 0.0, 0.5, 0)
    hough_votes_kernel(h, 3, 0.2, np.zeros(h.shape, np.uint8))
    z = np.zeros(1, np.int64)
    shadow_sweep_kernel(z, np.zeros(1), z, np.zeros(1, np.bool_), z, z - 1, z, z - 1, np.zeros(1),
                        np.zeros(1), 1, np.zeros(1), np.zeros(1))

"""Compiled kernels of scan registration (private; validated by :mod:`.registration`)."""

from __future__ import annotations

import math

import numpy as np

from quadnav._jit import njit, register_warmup


@njit
def bilinear(field: np.ndarray, origin_x: float, origin_y: float, res: float, x: float, y: float,
             outside: float) -> float:
    """``field`` (nx, ny) sampled at cell centres, read at (x, y) [m]; ``outside`` off the grid."""
    u = (x - origin_x) / res - 0.5
    v = (y - origin_y) / res - 0.5
    nx, ny = field.shape
    if u < 0.0 or v < 0.0 or u > nx - 1 or v > ny - 1:
        return outside
    i = min(int(u), nx - 2) if nx > 1 else 0
    j = min(int(v), ny - 2) if ny > 1 else 0
    fu = u - i
    fv = v - j
    i1 = min(i + 1, nx - 1)
    j1 = min(j + 1, ny - 1)
    return ((1.0 - fu) * ((1.0 - fv) * field[i, j] + fv * field[i, j1])
            + fu * ((1.0 - fv) * field[i1, j] + fv * field[i1, j1]))


@njit
def chamfer_search(dist: np.ndarray, origin_x: float, origin_y: float, res: float, points: np.ndarray,
                   cx: float, cy: float, yaw0: float, yaws: np.ndarray, dxs: np.ndarray, dys: np.ndarray,
                   dmax: float) -> np.ndarray:
    """Mean truncated squared distance of ``points`` to the reference for every candidate pose.

    ``points`` (n, 2) are in the body frame; candidate pose k = (cx + dxs[a], cy + dys[b],
    yaw0 + yaws[k]) maps them to the reference frame, where ``dist`` is the distance field.
    Returns cost (len(yaws), len(dxs), len(dys)) [m^2].
    """
    n = points.shape[0]
    out = np.empty((yaws.shape[0], dxs.shape[0], dys.shape[0]))
    rx = np.empty(n)
    ry = np.empty(n)
    d2max = dmax * dmax
    for k in range(yaws.shape[0]):
        c = math.cos(yaw0 + yaws[k])
        s = math.sin(yaw0 + yaws[k])
        for p in range(n):
            rx[p] = c * points[p, 0] - s * points[p, 1]
            ry[p] = s * points[p, 0] + c * points[p, 1]
        for a in range(dxs.shape[0]):
            tx = cx + dxs[a]
            for b in range(dys.shape[0]):
                ty = cy + dys[b]
                acc = 0.0
                for p in range(n):
                    d = bilinear(dist, origin_x, origin_y, res, rx[p] + tx, ry[p] + ty, dmax)
                    acc += d * d if d < dmax else d2max
                out[k, a, b] = acc / max(n, 1)
    return out


@register_warmup
def _warmup() -> None:
    dist = np.zeros((4, 4))
    pts = np.zeros((2, 2))
    grid = np.zeros(1)
    chamfer_search(dist, 0.0, 0.0, 0.1, pts, 0.0, 0.0, 0.0, grid, grid, grid, 0.1)

"""Ramer-Douglas-Peucker path simplification (paper 4.5.2, Figure 29).

:func:`simplify_path` uses a numba RDP kernel (same rule as shapely/GEOS
``simplify(preserve_topology=False)``: split at the first point farthest from the chord
*segment*); it also returns which input points were kept, which the footprint refinement
needs. ``benchmarks/bench_planning.py`` times it beside shapely.
"""

from __future__ import annotations

import numpy as np

from quadnav.errors import InvalidInput
from quadnav.planning import _kernels as K

__all__ = ["simplify_path", "simplify_indices"]


def _check_points(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidInput(f"points must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InvalidInput("points must be finite")
    return np.ascontiguousarray(p)


def simplify_indices(points, *, epsilon_m: float = 0.05) -> np.ndarray:
    """Indices (M,) of the points RDP keeps, increasing, first and last always included.

    Parameters
    ----------
    points : array_like, shape (N, 2)
        Polyline [m].
    epsilon_m : float
        Tolerance [m]: every dropped point lies within ``epsilon_m`` of the simplified polyline.
    """
    p = _check_points(points)
    if not (np.isfinite(epsilon_m) and epsilon_m >= 0):
        raise InvalidInput(f"epsilon_m must be finite and >= 0, got {epsilon_m}")
    if len(p) == 0:
        return np.zeros(0, np.int64)
    return np.flatnonzero(K.rdp_mask(p, float(epsilon_m)))


def simplify_path(points, *, epsilon_m: float = 0.05) -> np.ndarray:
    """RDP-simplified polyline, shape (M, 2), endpoints kept (a copy of the kept input points).

    See :func:`simplify_indices` for the parameters.
    """
    p = _check_points(points)
    return p[simplify_indices(p, epsilon_m=epsilon_m)]

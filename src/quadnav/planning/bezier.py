"""Quadratic Bezier smoothing of a polyline (paper 4.5.2, Figure 30).

The paper joins quadratic Bezier curves whose start and end points are the midpoints of the
polyline's segments, with the polyline's vertices as control points. For a polyline
``P0 .. Pn`` (n >= 2 segments, midpoints ``Mi = (Pi + Pi+1) / 2``) quadnav builds

* a straight lead-in ``P0 -> M0`` (so the first segment starts at the path start),
* one curve ``M(i-1) -> Pi -> Mi`` per interior vertex ``Pi`` (i = 1 .. n-1),
* a straight lead-out ``M(n-1) -> Pn`` (so the last segment ends at the path end).

At the midpoint joins between two curves the derivative is continuous (C1: both sides equal
``Pi+1 - Pi``). At the joins with the straight lead-in/out the tangent *direction* is continuous
(G1) while the parametric speed halves, because each segment has its own unit parameter; the
geometric curve is C1 in arc length. A 2-point polyline gives a single straight segment.

The curve cuts corners: at a heading change theta between half-segments of length ``l`` it
passes ``l * sin(theta/2) / 2`` from the vertex (90 deg, 0.2 m: 7.1 cm), which is why
:mod:`quadnav.planning.footprint` re-checks it against the map.
"""

from __future__ import annotations

import numpy as np

from quadnav.errors import InvalidInput
from quadnav.types import BezierPath

__all__ = ["bezier_from_polyline"]


def bezier_from_polyline(points, *, frame: str = "body") -> BezierPath:
    """Chain of quadratic Bezier segments through the midpoints of a polyline.

    Parameters
    ----------
    points : array_like, shape (N, 2), N >= 2
        Polyline vertices [m] (e.g. the RDP-simplified path). Repeated consecutive points are
        dropped first.
    frame : str
        Frame name stored in the result.

    Returns
    -------
    BezierPath
        ``control_points`` of shape (S, 3, 2): S = 1 for N = 2, else S = N (lead-in, N - 2
        curves, lead-out). Straight segments have their control point at their middle.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InvalidInput(f"points must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InvalidInput("points must be finite")
    if len(p) > 1:
        keep = np.ones(len(p), bool)
        keep[1:] = np.any(np.diff(p, axis=0) != 0, axis=1)
        p = p[keep]
    if len(p) < 2:
        raise InvalidInput("a Bezier path needs at least 2 distinct points")
    if len(p) == 2:
        return BezierPath(np.array([[p[0], 0.5 * (p[0] + p[1]), p[1]]]), frame)
    mids = 0.5 * (p[1:] + p[:-1])
    segs = [[p[0], 0.5 * (p[0] + mids[0]), mids[0]]]
    for i in range(1, len(p) - 1):
        segs.append([mids[i - 1], p[i], mids[i]])
    segs.append([mids[-1], 0.5 * (mids[-1] + p[-1]), p[-1]])
    return BezierPath(np.asarray(segs), frame)

"""Check the smoothed path and the body footprint against the map, and refine it when needed.

Bezier smoothing cuts corners (DESIGN.md §4), so the curve the robot will actually walk is
sampled densely and checked:

``circle`` footprint (default)
    The body is a disc of radius ``half_width_m`` swept along the curve: the check finds every
    cell the curve passes through, exactly (:func:`curve_cells`), and fails where one has a
    clearance ``<= half_width_m`` (with the cost map's own half width: where the curve enters an
    inflated cell, the planner's own rule).
``rectangle`` footprint
    The body is a ``2*half_length_m x 2*half_width_m`` rectangle aligned with the curve's
    tangent, placed at samples every ``sample_step_m`` along the curve: a sample fails when any
    point of the rasterised rectangle (spacing ``res/2``) lies in a *lethal* cell. Rectangle
    points outside the map are ignored (the body may overhang the edge of the map at an
    exploration goal).

:func:`refine_path` repeats RDP + Bezier, re-inserting the raw path points RDP dropped around
each failing segment (with a halved tolerance each round); where RDP has nothing left to add
(collinear runs) it shortens the Bezier handles by inserting the raw points half-way to the
neighbouring vertices; the last round inserts every raw point of the failing segments. With every raw
point kept the curve lies in the union of the path's free cells (the planner never cuts a
corner), so the circle check always passes in the end.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from quadnav._jit import register_warmup
from quadnav.errors import InvalidInput
from quadnav.planning import _kernels as K
from quadnav.planning.bezier import bezier_from_polyline
from quadnav.planning.simplify import simplify_indices
from quadnav.types import BezierPath, CostMap

__all__ = ["PathCheck", "check_path", "curve_cells", "refine_path", "sample_curve"]


@dataclass(frozen=True)
class PathCheck:
    """Outcome of :func:`check_path` / :func:`refine_path`.

    Attributes
    ----------
    ok : bool
        No sample violates the footprint rule.
    n_samples, n_violations : int
        Pieces checked (circle: curve pieces between grid-line crossings; rectangle: samples)
        and how many of them fail.
    violating_segments : tuple of int
        Bezier segment indices with at least one violation.
    first_violation_xy : tuple of float or None
        Map-frame position [m] of the first violating sample.
    min_clearance_m : float
        Minimum cell clearance along the checked part of the curve [m].
    max_curvature : float
        Maximum |curvature| along the curve [1/m] (``min_turn_radius_m`` is its inverse).
    min_turn_radius_m : float
    length_m : float
        Arc length of the curve [m].
    footprint : str
    iterations : int
        Refinement rounds run (0 when the first curve passed).
    refinements : tuple of str
        What each round did.
    """

    ok: bool
    n_samples: int
    n_violations: int
    violating_segments: tuple[int, ...]
    first_violation_xy: tuple[float, float] | None
    min_clearance_m: float
    max_curvature: float
    min_turn_radius_m: float
    length_m: float
    footprint: str
    iterations: int = 0
    refinements: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict:
        """JSON-able dict."""
        d = asdict(self)
        d["violating_segments"] = list(self.violating_segments)
        d["refinements"] = list(self.refinements)
        return d


def sample_curve(bezier: BezierPath, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Global parameters ``u`` (K,) and points (K, 2) every <= ``step_m`` along each segment."""
    c = bezier.control_points
    chord = np.linalg.norm(c[:, 1] - c[:, 0], axis=1) + np.linalg.norm(c[:, 2] - c[:, 1], axis=1)
    n = np.maximum(np.ceil(chord / step_m).astype(int), 1)
    u = np.concatenate([s + np.arange(k) / k for s, k in enumerate(n)] + [np.array([float(len(c))])])
    return u, bezier.evaluate(u)


def curve_cells(bezier: BezierPath, costmap: CostMap) -> tuple[np.ndarray, np.ndarray]:
    """Every grid cell the curve passes through, exactly, in order along the curve.

    The curve is cut where it crosses a grid line (roots of one quadratic per line and axis),
    and each piece is assigned the cell of its middle point, so no cell the curve enters is
    missed, however briefly (dense sampling can miss a corner clipped by a few millimetres).

    Returns
    -------
    u : ndarray, shape (K,)
        Global curve parameter of the middle of each piece.
    cells : ndarray, shape (K, 2), int64
        (row, col) of each piece; may lie outside the grid.
    """
    c = np.ascontiguousarray(bezier.control_points, dtype=np.float64)
    res = float(costmap.resolution)
    ox, oy = (float(v) for v in costmap.origin)
    lo, hi = c.min(axis=1), c.max(axis=1)  # (S, 2)
    org = np.array([ox, oy])
    lines = (np.floor((hi - org) / res) - np.floor((lo - org) / res) + 2).sum(axis=1).astype(np.int64)
    cap = 2 * lines + 2
    buf = np.empty(int(cap.max()))
    out_u = np.empty(int(cap.sum()))
    out_ij = np.empty((int(cap.sum()), 2), np.int64)
    n = K.bezier_cells(c, ox, oy, res, buf, out_u, out_ij)
    return out_u[:n].copy(), out_ij[:n].copy()


def check_path(bezier: BezierPath, costmap: CostMap, *, half_width_m: float | None = None,
               footprint: str = "circle", half_length_m: float = 0.2, sample_step_m: float | None = None,
               ignore_start_m: float = 0.0) -> PathCheck:
    """Check that a Bezier path and the body footprint stay in free space.

    Parameters
    ----------
    bezier : BezierPath
        In the cost map's frame [m].
    costmap : CostMap
    half_width_m : float, optional
        Half the body width [m]; default the cost map's ``robot_half_width_m``.
    footprint : {"circle", "rectangle"}
    half_length_m : float
        Half the body length [m] (rectangle only).
    sample_step_m : float, optional
        Sample spacing along the curve [m]; default half a cell.
    ignore_start_m : float
        Samples within this arc length of the start are not checked (a robot that escapes
        from an inflated start cell must be allowed to leave it).

    Returns
    -------
    PathCheck
    """
    if footprint not in ("circle", "rectangle"):
        raise InvalidInput(f"footprint must be 'circle' or 'rectangle', got {footprint!r}")
    hw = costmap.robot_half_width_m if half_width_m is None else float(half_width_m)
    if not (np.isfinite(hw) and hw >= 0):
        raise InvalidInput(f"half_width_m must be finite and >= 0, got {hw}")
    res = costmap.resolution
    step = 0.5 * res if sample_step_m is None else float(sample_step_m)
    if not step > 0:
        raise InvalidInput(f"sample_step_m must be > 0, got {step}")
    u, pts = sample_curve(bezier, step)
    seglen = np.r_[0.0, np.cumsum(np.hypot(*np.diff(pts, axis=0).T))]
    nx, ny = costmap.shape
    clear_layer = np.asarray(costmap.clearance, np.float64)

    def lookup(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < nx) & (cells[:, 1] >= 0) & (cells[:, 1] < ny)
        cl = np.where(inside, clear_layer[np.clip(cells[:, 0], 0, nx - 1), np.clip(cells[:, 1], 0, ny - 1)], 0.0)
        return inside, cl

    if footprint == "circle":
        # exact: every cell the curve enters (not just samples)
        u_chk, cells = curve_cells(bezier, costmap)
        inside, cl = lookup(cells)
        bad = (cl <= np.float32(hw)) | ~inside
    else:
        u_chk = u
        inside, cl = lookup(costmap.xy_to_cell(pts))
        d1 = bezier.derivative(u)
        heading = np.arctan2(d1[:, 1], d1[:, 0])
        gx = np.arange(-half_length_m, half_length_m + 1e-9, 0.5 * res)
        gy = np.arange(-hw, hw + 1e-9, 0.5 * res)
        fx, fy = (a.ravel() for a in np.meshgrid(np.r_[gx, half_length_m], np.r_[gy, hw], indexing="ij"))
        ch, sh = np.cos(heading)[:, None], np.sin(heading)[:, None]
        wx = pts[:, :1] + ch * fx - sh * fy
        wy = pts[:, 1:] + sh * fx + ch * fy
        fc = costmap.xy_to_cell(np.stack([wx, wy], axis=-1))
        fin = (fc[..., 0] >= 0) & (fc[..., 0] < nx) & (fc[..., 1] >= 0) & (fc[..., 1] < ny)
        lethal = np.asarray(costmap.lethal)[np.clip(fc[..., 0], 0, nx - 1), np.clip(fc[..., 1], 0, ny - 1)]
        bad = np.any(lethal & fin, axis=1) | ~inside
    check = np.interp(u_chk, u, seglen) >= ignore_start_m
    bad &= check
    curv = np.abs(bezier.curvature(u))
    kmax = float(curv.max()) if len(curv) else 0.0
    seg = np.minimum(np.floor(u_chk).astype(int), bezier.n_segments - 1)
    first = int(np.argmax(bad)) if bad.any() else -1
    first_xy = None if first < 0 else tuple(float(v) for v in bezier.evaluate(u_chk[first])[0])
    return PathCheck(
        ok=not bool(bad.any()), n_samples=int(len(u_chk)), n_violations=int(bad.sum()),
        violating_segments=tuple(int(s) for s in np.unique(seg[bad])),
        first_violation_xy=first_xy,
        min_clearance_m=float(cl[check].min()) if check.any() else float("nan"),
        max_curvature=kmax, min_turn_radius_m=float(1.0 / kmax) if kmax > 0 else float("inf"),
        length_m=float(seglen[-1]), footprint=footprint)


def _segment_vertex_range(s: int, n_kept: int) -> tuple[int, int]:
    """Kept-vertex range that Bezier segment ``s`` depends on (see bezier_from_polyline)."""
    if n_kept == 2:
        return 0, 1
    if s == 0:
        return 0, 1
    if s >= n_kept - 1:
        return n_kept - 2, n_kept - 1
    return s - 1, s + 1


def refine_path(raw_points, costmap: CostMap, *, epsilon_m: float = 0.05, half_width_m: float | None = None,
                footprint: str = "circle", half_length_m: float = 0.2, max_refinements: int = 8,
                ignore_start_m: float = 0.0, frame: str | None = None) -> tuple[np.ndarray, BezierPath, PathCheck]:
    """RDP + Bezier + footprint check, refining around violations until the check passes.

    Parameters
    ----------
    raw_points : array_like, shape (K, 2), K >= 2
        The planner's waypoints [m].
    epsilon_m : float
        RDP tolerance of the first attempt [m].
    max_refinements : int
        Rounds of re-insertion; round ``r`` re-runs RDP with ``epsilon_m / 2**r`` on the raw points
        spanned by each failing segment (or halves its handles), and the last round inserts all
        of them.
    Other parameters as in :func:`check_path`.

    Returns
    -------
    simplified : ndarray, shape (M, 2)
        The (refined) simplified polyline, a subset of ``raw_points`` with both endpoints.
    bezier : BezierPath
    check : PathCheck
        Of the final curve, with ``iterations`` and ``refinements`` filled in.
    """
    raw = np.asarray(raw_points, dtype=np.float64)
    if raw.ndim != 2 or raw.shape[1] != 2 or len(raw) < 2:
        raise InvalidInput(f"raw_points must have shape (K, 2) with K >= 2, got {raw.shape}")
    frame = costmap.frame if frame is None else frame
    keep = simplify_indices(raw, epsilon_m=epsilon_m)
    log: list[str] = []
    it = 0
    while True:
        simplified = raw[keep]
        bz = bezier_from_polyline(simplified, frame=frame)
        chk = check_path(bz, costmap, half_width_m=half_width_m, footprint=footprint, half_length_m=half_length_m,
                         ignore_start_m=ignore_start_m)
        if chk.ok or it >= max_refinements:
            break
        it += 1
        last = it == max_refinements
        eps = 0.0 if last else epsilon_m / 2.0**it
        new = set(keep.tolist())
        n_rdp = n_handle = 0
        for s in chk.violating_segments:
            lo, hi = _segment_vertex_range(s, len(keep))
            a, b = int(keep[lo]), int(keep[hi])
            if last:
                sub = set(range(a, b + 1))
            else:
                sub = set((simplify_indices(raw[a:b + 1], epsilon_m=eps) + a).tolist())
            if sub - new:
                n_rdp += len(sub - new)
                new |= sub
                continue
            # RDP has nothing left to add (the dropped points are collinear): shorten the Bezier
            # handles instead by inserting the raw points half-way to the neighbouring vertices.
            for v in range(lo, hi + 1):
                k = int(keep[v])
                for nb in (v - 1, v + 1):
                    if 0 <= nb < len(keep):
                        m = (k + int(keep[nb])) // 2
                        if m not in new:
                            new.add(m)
                            n_handle += 1
        added = len(new) - len(keep)
        log.append(f"round {it}: {chk.n_violations} violating samples in segments {list(chk.violating_segments)}; "
                   f"re-inserted {n_rdp} RDP-dropped points (epsilon {eps:.4g} m), "
                   f"{n_handle} handle-shortening points")
        if added == 0:
            log.append("no dropped points left to re-insert; the raw path itself violates the footprint")
            break
        keep = np.array(sorted(new), dtype=np.int64)
    return simplified, bz, PathCheck(**{**chk.__dict__, "iterations": it, "refinements": tuple(log)})


@register_warmup
def _warmup() -> None:
    from quadnav.planning.costmap import build_costmap
    from quadnav.types import HeightMap

    cm = build_costmap(HeightMap({"elevation": np.zeros((4, 4), np.float32)}, 0.1, (0.0, 0.0)),
                       robot_half_width_m=0.0, inflation_radius_m=0.1)
    curve_cells(bezier_from_polyline([[0.05, 0.05], [0.35, 0.05], [0.35, 0.35]]), cm)

"""Scan-to-scan registration: correct leg odometry with what the camera saw before.

The paper rebuilds its map from scratch at every scan and localises by dead reckoning alone
(its "future work" lists mapping). A servo quadruped's leg odometry slips: 0.1-0.4 m of drift by
the end of a 4 m course here, more than a 0.3 m goal tolerance. Obstacles are static, so the
sides of the boxes seen at this scan should land where the previous scans saw them: the pose
that makes them land there is the correction.

Method (2-D chamfer matching, then a degeneracy check):

1. :func:`obstacle_points` keeps the depth points that stand above the floor (box sides,
   risers), levelled with the IMU attitude and projected on the ground plane: (n, 2) points in
   the body frame, with the stereo camera's own precision (no map quantisation).
2. :func:`register_points` rasterises the reference points (earlier scans, odom frame) at
   ``raster_m``, takes the Euclidean distance field of that raster (``scipy.ndimage``), and
   scores every pose of a grid around the odometry guess with the mean truncated squared
   distance of the new points (a compiled kernel), then refines the best by point-to-line ICP.
3. The information matrix of the match (point-to-line ICP: each inlier pins the pose along the
   normal of the reference structure under it) tells which directions the scene constrains: one
   straight wall fixes the distance to it and the heading, not the slide along it. The
   correction is kept only in the constrained eigen-directions ("solution remapping", Zhang,
   Kaess & Singh, ICRA 2016).

A match is rejected (odometry kept) when too few points overlap, when the optimum lies on the
edge of the search window, or when no direction is constrained.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage, spatial

from quadnav.errors import InvalidInput
from quadnav.geometry import make_transform, rpy_to_matrix
from quadnav.localization import _kernels
from quadnav.types import DepthFrame

__all__ = ["ScanMatch", "obstacle_points", "register_points", "to_frame"]

#: Length that converts a yaw error into metres when yaw and translation curvatures are compared
#: (a point 1 m from the robot moves 1 m per radian).
YAW_LENGTH_M = 1.0


@dataclass(frozen=True)
class ScanMatch:
    """Outcome of :func:`register_points`.

    Attributes
    ----------
    pose : ndarray, shape (3,)
        Corrected pose (x, y [m], yaw [rad]) in the reference frame; the guess when not applied.
    correction : ndarray, shape (3,)
        ``pose - guess`` (dx, dy [m], dyaw [rad]), zero when not applied.
    applied : bool
        Whether the match was trusted.
    reason : str
        Why it was not applied (``""`` when it was).
    n_points : int
        Points of this scan that were matched.
    inlier_fraction : float
        Fraction of them within ``inlier_m`` of the reference at the corrected pose.
    cost_guess, cost : float
        Mean truncated squared distance [m^2] at the guess and at the corrected pose.
    constrained : int
        How many of the 3 pose directions the scene constrains (0-3).
    hessian : ndarray, shape (3, 3)
        Information matrix per point, J^T J / n, in (x [m], y [m], yaw * YAW_LENGTH_M [m]).
    """

    pose: np.ndarray
    correction: np.ndarray
    applied: bool
    reason: str = ""
    n_points: int = 0
    inlier_fraction: float = 0.0
    cost_guess: float = float("nan")
    cost: float = float("nan")
    constrained: int = 0
    hessian: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))


def to_frame(points: np.ndarray, pose: Sequence[float] | np.ndarray) -> np.ndarray:
    """Body-frame (n, 2) points [m] to the frame ``pose`` (x, y [m], yaw [rad]) is given in."""
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    p = np.asarray(points, float).reshape(-1, 2)
    return np.column_stack((x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]))


def obstacle_points(frames: Sequence[DepthFrame], *, floor_z_m: float, roll_rad: float = 0.0,
                    pitch_rad: float = 0.0, min_height_m: float = 0.05, max_height_m: float = 0.6,
                    min_range_m: float = 0.35, max_range_m: float = 2.5, stride: int = 4,
                    cell_m: float = 0.01) -> np.ndarray:
    """Ground-plane projections of the depth points that stand above the floor.

    Parameters
    ----------
    frames : sequence of DepthFrame
        The views of one scan (depth [m], NaN or 0 invalid; ``T_body_camera`` with the pan).
    floor_z_m : float
        Floor height [m] in the levelled body frame (the height map's ``meta["floor_z_m"]``).
    roll_rad, pitch_rad : float
        Body attitude from the IMU [rad]; the points are levelled before the height test.
    min_height_m, max_height_m : float
        Band above the floor [m] that counts as obstacle (above the step noise, below overhangs).
    min_range_m, max_range_m : float
        Horizontal range band from the body origin [m]; stereo depth error grows with range².
    stride : int
        Pixel stride (every ``stride``-th row and column).
    cell_m : float
        The points are thinned to one per ``cell_m`` square [m] (the first in raster order).

    Returns
    -------
    ndarray, shape (n, 2), float64
        (x, y) [m] in the body frame (yaw of the body, levelled).
    """
    if not math.isfinite(floor_z_m):
        raise InvalidInput(f"floor_z_m must be finite, got {floor_z_m}")
    if not (math.isfinite(roll_rad) and math.isfinite(pitch_rad)):
        raise InvalidInput(f"roll_rad and pitch_rad must be finite, got {roll_rad}, {pitch_rad}")
    if stride < 1 or cell_m <= 0:
        raise InvalidInput(f"stride must be >= 1 and cell_m > 0, got {stride}, {cell_m}")
    T_level = make_transform(rpy_to_matrix(roll_rad, pitch_rad, 0.0))
    out = []
    for f in frames:
        z = np.asarray(f.depth, float)[::stride, ::stride]
        k = f.intrinsics
        v, u = np.mgrid[0:k.height:stride, 0:k.width:stride]
        ok = np.isfinite(z) & (z > 0)
        if not ok.any():
            continue
        zc = z[ok]
        pc = np.column_stack(((u[ok] - k.cx) / k.fx * zc, (v[ok] - k.cy) / k.fy * zc, zc, np.ones_like(zc)))
        pb = pc @ (T_level @ np.asarray(f.T_body_camera, float)).T
        h = pb[:, 2] - floor_z_m
        r = np.hypot(pb[:, 0], pb[:, 1])
        keep = (h >= min_height_m) & (h <= max_height_m) & (r >= min_range_m) & (r <= max_range_m)
        out.append(pb[keep, :2])
    if not out:
        return np.zeros((0, 2))
    pts = np.concatenate(out)
    if len(pts) == 0:
        return pts
    _, first = np.unique(np.floor(pts / cell_m).astype(np.int64), axis=0, return_index=True)
    return pts[np.sort(first)]


def _raster_distance(reference: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                     raster_m: float) -> np.ndarray:
    """Distance field [m] (cell centres) to the nearest reference point inside the box [lo, hi]."""
    shape = np.maximum(np.ceil((hi - lo) / raster_m).astype(int), 2)
    cells = np.floor((reference - lo) / raster_m).astype(np.int64)
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < shape[0]) & (cells[:, 1] >= 0) & (cells[:, 1] < shape[1])
    occ = np.zeros(tuple(shape), bool)
    occ[cells[ok, 0], cells[ok, 1]] = True
    if not occ.any():
        return np.full(tuple(shape), np.inf)
    return ndimage.distance_transform_edt(~occ) * raster_m


def _normals(ref: np.ndarray, tree: Any, *, k: int) -> np.ndarray:
    """Unit normal (m, 2) of the structure at each reference point: the minor principal axis of
    its ``k`` nearest neighbours (NaN where fewer than 3 exist)."""
    k = min(k, len(ref))
    if k < 3:
        return np.full((len(ref), 2), np.nan)
    _, idx = tree.query(ref, k=k)
    q = ref[idx] - ref[idx].mean(axis=1, keepdims=True)
    _, V = np.linalg.eigh(np.einsum("mki,mkj->mij", q, q))
    return V[:, :, 0]


def register_points(points: np.ndarray, reference: np.ndarray, guess: Sequence[float] | np.ndarray, *,
                    search_xy_m: float = 0.15, search_yaw_deg: float = 6.0, xy_step_m: float = 0.02,
                    yaw_step_deg: float = 1.0, raster_m: float = 0.01, max_distance_m: float = 0.08,
                    inlier_m: float = 0.03, min_points: int = 30, min_inlier_fraction: float = 0.3,
                    min_information: float = 0.05, normal_neighbours: int = 8,
                    icp_iterations: int = 15, prior_weight: float = 0.02, max_points: int = 1500,
                    seed: int = 0) -> ScanMatch:
    """Pose that best lays this scan's obstacle points on the reference's.

    Parameters
    ----------
    points : ndarray, shape (n, 2)
        This scan's obstacle points in the body frame [m] (:func:`obstacle_points`).
    reference : ndarray, shape (m, 2)
        Earlier scans' obstacle points in the reference (odom) frame [m].
    guess : array_like, shape (3,)
        Odometry pose (x, y [m], yaw [rad]) of the body in the reference frame.
    search_xy_m, search_yaw_deg : float
        Half-width of the search window around the guess [m], [deg].
    xy_step_m, yaw_step_deg : float
        Grid steps of the exhaustive search (and the initial simplex of the refinement).
    raster_m : float
        Raster of the reference's distance field [m].
    max_distance_m : float
        Truncation of the point-to-reference distance [m] (robust to unseen / new structure).
    inlier_m : float
        A point closer than this to the reference at the solution is an inlier [m].
    min_points, min_inlier_fraction : int, float
        Evidence needed to trust the match.
    min_information : float
        Smallest eigenvalue of the information matrix (per point) for a direction to count as
        constrained: a straight wall holding a fraction f of the points gives f along its normal.
    normal_neighbours : int
        Reference points whose principal axis gives the local normal.
    icp_iterations : int
        Most Gauss-Newton iterations of the point-to-line refinement.
    prior_weight : float
        Weight of ``|correction|²`` added to the cost, so flat optima stay near the odometry.
    max_points : int
        At most this many points of the scan are scored (a seeded random subset).

    Returns
    -------
    ScanMatch
    """
    pts = np.asarray(points, float)
    ref = np.asarray(reference, float)
    g = np.asarray(guess, float).reshape(-1)
    if pts.ndim != 2 or pts.shape[1] != 2 or ref.ndim != 2 or ref.shape[1] != 2:
        raise InvalidInput(f"points and reference must be (n, 2), got {pts.shape} and {ref.shape}")
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise InvalidInput(f"guess must be a finite (x, y, yaw), got {guess!r}")
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(ref))):
        raise InvalidInput("points and reference must be finite")
    if min(search_xy_m, search_yaw_deg, xy_step_m, yaw_step_deg, raster_m, max_distance_m) <= 0:
        raise InvalidInput("search windows, steps, raster and max_distance_m must be positive")

    def reject(reason: str, **kw: float) -> ScanMatch:
        return ScanMatch(pose=g.copy(), correction=np.zeros(3), applied=False, reason=reason, **kw)

    if len(pts) < min_points:
        return reject(f"{len(pts)} obstacle points in this scan (< {min_points})", n_points=len(pts))
    if len(ref) < min_points:
        return reject(f"{len(ref)} reference points (< {min_points})", n_points=len(pts))
    if len(pts) > max_points:
        pts = pts[np.random.default_rng(seed).choice(len(pts), max_points, replace=False)]

    yaw_w = math.radians(search_yaw_deg)
    moved = to_frame(pts, g)
    reach = float(np.max(np.hypot(pts[:, 0], pts[:, 1])))
    margin = search_xy_m + max_distance_m + reach * yaw_w + raster_m
    lo, hi = moved.min(axis=0) - margin, moved.max(axis=0) + margin
    near = np.all((ref >= lo) & (ref <= hi), axis=1)
    if near.sum() < min_points:
        return reject(f"{int(near.sum())} reference points overlap this scan (< {min_points})", n_points=len(pts))
    ref_near = ref[near]
    origin = lo
    dist = np.ascontiguousarray(np.minimum(_raster_distance(ref_near, lo, hi, raster_m), 2 * max_distance_m))
    tree = spatial.cKDTree(ref_near)

    def score(cx: float, cy: float, th: float, yaws: np.ndarray, dxs: np.ndarray, dys: np.ndarray) -> np.ndarray:
        c = _kernels.chamfer_search(dist, float(origin[0]), float(origin[1]), raster_m, pts, cx, cy, th,
                                    yaws, dxs, dys, max_distance_m)
        # relative to the guess, so the prior pulls flat optima toward the odometry
        ex = (cx - g[0]) + dxs[None, :, None]
        ey = (cy - g[1]) + dys[None, None, :]
        et = ((th - g[2]) + yaws[:, None, None]) * YAW_LENGTH_M
        return c + prior_weight * (ex ** 2 + ey ** 2 + et ** 2)

    n_xy = int(round(search_xy_m / xy_step_m))
    n_th = int(round(yaw_w / math.radians(yaw_step_deg)))
    dxs = np.arange(-n_xy, n_xy + 1) * xy_step_m
    yaws = np.arange(-n_th, n_th + 1) * math.radians(yaw_step_deg)
    coarse = score(g[0], g[1], g[2], yaws, dxs, dxs)
    k, a, b = np.unravel_index(int(np.argmin(coarse)), coarse.shape)
    cost_guess = float(coarse[n_th, n_xy, n_xy])
    if k in (0, len(yaws) - 1) or a in (0, len(dxs) - 1) or b in (0, len(dxs) - 1):
        return reject("best match on the edge of the search window", n_points=len(pts), cost_guess=cost_guess)
    # Point-to-line ICP (Gauss-Newton) from the best grid pose: converges along the flat
    # valleys a grid cannot resolve; its normal matrix is also the information of the match.
    normals = _normals(ref_near, tree, k=normal_neighbours)
    best = np.array([g[0] + dxs[a], g[1] + dxs[b], g[2] + yaws[k]])
    Hm = np.zeros((3, 3))
    for _ in range(icp_iterations):
        moved = to_frame(pts, best)
        d_ref, i_ref = tree.query(moved, distance_upper_bound=max_distance_m)
        use = np.isfinite(d_ref)
        use[use] &= np.all(np.isfinite(normals[i_ref[use]]), axis=1)
        if use.sum() < min_points:
            break
        n = normals[i_ref[use]]
        s_rel = moved[use] - best[:2]
        r = np.sum(n * (moved[use] - ref_near[i_ref[use]]), axis=1)
        w = np.minimum(1.0, inlier_m / np.maximum(np.abs(r), 1e-9))  # Huber weights
        J = np.column_stack((n, (n[:, 1] * s_rel[:, 0] - n[:, 0] * s_rel[:, 1]) / YAW_LENGTH_M))
        A = (J * w[:, None]).T @ J
        Hm = J.T @ J / len(pts)
        step = np.linalg.solve(A + 1e-6 * len(pts) * np.eye(3), -(J * w[:, None]).T @ r)
        best = best + step * np.array([1.0, 1.0, 1.0 / YAW_LENGTH_M])
        if np.hypot(step[0], step[1]) < 1e-4 and abs(step[2]) < 1e-4:
            break
    if np.any(np.abs((best - g)[:2]) > search_xy_m) or abs(best[2] - g[2]) > yaw_w:
        return reject("best match outside the search window", n_points=len(pts), cost_guess=cost_guess)
    moved = to_frame(pts, best)
    d_ref, _ = tree.query(moved, distance_upper_bound=inlier_m)
    inlier = np.isfinite(d_ref)
    inl = float(np.mean(inlier))
    zero = np.zeros(1)
    cost = float(_kernels.chamfer_search(dist, float(origin[0]), float(origin[1]), raster_m, pts, best[0], best[1],
                                         best[2], zero, zero, zero, max_distance_m)[0, 0, 0])
    info = {"n_points": len(pts), "inlier_fraction": inl, "cost_guess": cost_guess, "cost": cost, "hessian": Hm}
    if inl < min_inlier_fraction or int(inlier.sum()) < min_points:
        return reject(f"only {inl:.0%} of the points match the reference", **info)
    w, V = np.linalg.eigh(Hm)
    good = w >= min_information
    if not good.any():
        return reject("the scene constrains no direction of the pose", **info)
    delta = (best - g) * np.array([1.0, 1.0, YAW_LENGTH_M])
    kept = V[:, good] @ (V[:, good].T @ delta)
    correction = kept * np.array([1.0, 1.0, 1.0 / YAW_LENGTH_M])
    pose = g + correction
    pose[2] = (pose[2] + math.pi) % (2 * math.pi) - math.pi
    return ScanMatch(pose=pose, correction=correction, applied=True, constrained=int(good.sum()), **info)

"""Room to turn on the spot: clearance round the robot and how far to back up to get it.

A spot turn sweeps a disc whose radius is the farthest part of the legs from the body centre
(the rear knees of the default robot reach about 0.19 m). The planner keeps the body
``half_width + safety_margin`` from obstacles, so a robot standing on a plannable cell always
has room; it lacks room where a ToF stop, drift or the planner's start escape leave it closer
than that to a box, which is where the suite's leg contacts came from. Obstacles that near lie
in the stereo camera's blind zone, so they are taken from the odom-frame map, which keeps
what earlier scans saw there.

All points are in one planar frame (the odom frame): x, y [m]; headings [rad].
"""

from __future__ import annotations

import math

import numpy as np

from quadnav.errors import InvalidInput

__all__ = ["back_out_distance_m", "backup_distance_m", "clearance_m", "room_behind_m"]


def _points(obstacles_xy) -> np.ndarray:
    pts = np.asarray(obstacles_xy, float)
    if pts.size == 0:
        return np.zeros((0, 2))
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InvalidInput(f"obstacles_xy must have shape (N, 2), got {pts.shape}")
    return pts[np.isfinite(pts).all(axis=1)]


def _pose(pose) -> np.ndarray:
    p = np.asarray(pose, float).reshape(-1)
    if p.shape != (3,) or not np.isfinite(p).all():
        raise InvalidInput(f"pose must be finite (x, y, yaw), got {pose!r}")
    return p


def clearance_m(obstacles_xy, xy) -> float:
    """Distance [m] from ``xy`` (shape (2,)) to the nearest obstacle point (``inf`` if none).

    ``obstacles_xy`` has shape (N, 2) [m]; non-finite rows are ignored.
    """
    pts = _points(obstacles_xy)
    if not len(pts):
        return math.inf
    return float(np.hypot(*(pts - np.asarray(xy, float).reshape(2)).T).min())


def room_behind_m(obstacles_xy, pose, *, rear_m: float = 0.2, half_width_m: float = 0.13,
                  margin_m: float = 0.02) -> float:
    """How far [m] the robot can back up straight before its rear comes ``margin_m`` from an obstacle.

    ``inf`` when nothing lies in the band behind it. Obstacles beside or ahead never block
    (the band is ``half_width_m + margin_m`` either side of the heading line); see
    :func:`backup_distance_m` for the parameters.
    """
    p = _pose(pose)
    pts = _points(obstacles_xy)
    c, s = math.cos(p[2]), math.sin(p[2])
    rel = pts - p[:2]
    u = rel @ np.array([c, s])  # ahead (+) / behind (-)
    v = rel @ np.array([-s, c])
    behind = (np.abs(v) < half_width_m + margin_m) & (u < -rear_m + 1e-9)
    return max(0.0, float(np.min(-u[behind] - rear_m - margin_m))) if behind.any() else math.inf


def backup_distance_m(obstacles_xy, pose, *, need_m: float, max_m: float = 0.3, step_m: float = 0.025,
                      rear_m: float = 0.2, half_width_m: float = 0.13, margin_m: float = 0.02) -> float:
    """Shortest straight back-up [m] after which a spot turn has ``need_m`` of clearance.

    Parameters
    ----------
    obstacles_xy : array_like, shape (N, 2)
        Obstacle points [m] (cell centres of the odom map, say).
    pose : array_like, shape (3,)
        The robot now: x, y [m], heading [rad].
    need_m : float
        Clearance [m] a spot turn needs round the body centre.
    max_m, step_m : float
        Longest back-up tried and the step between candidates [m].
    rear_m, half_width_m : float
        Extent of the robot behind its centre and to each side [m]: backing up sweeps this
        rectangle back, and an obstacle entering it blocks that distance.
    margin_m : float
        Clearance kept from obstacles behind while backing up [m].

    Returns
    -------
    float
        0.0 when the robot already has the room; the shortest candidate distance that gives it;
        else the candidate with the most clearance if it gains at least ``step_m``; else ``nan``
        (backing up does not help: turn where it stands or not at all).
    """
    p = _pose(pose)
    for name, v in (("need_m", need_m), ("max_m", max_m), ("step_m", step_m), ("rear_m", rear_m),
                    ("half_width_m", half_width_m)):
        if not (math.isfinite(v) and v > 0):
            raise InvalidInput(f"{name} must be a positive number, got {v!r}")
    pts = _points(obstacles_xy)
    here = clearance_m(pts, p[:2])
    if here >= need_m:
        return 0.0
    c, s = math.cos(p[2]), math.sin(p[2])
    room = room_behind_m(pts, p, rear_m=rear_m, half_width_m=half_width_m, margin_m=margin_m)
    best_d, best_c = math.nan, here
    for d in np.arange(step_m, max_m + 1e-9, step_m):
        if d > room:
            break
        cl = clearance_m(pts, p[:2] - d * np.array([c, s]))
        if cl >= need_m:
            return float(d)
        if cl > best_c:
            best_d, best_c = float(d), cl
    return best_d if best_c >= here + step_m else math.nan


def back_out_distance_m(obstacles_xy, pose, *, want_m: float, keep_m: float, step_m: float = 0.025,
                        rear_m: float = 0.2, half_width_m: float = 0.13, margin_m: float = 0.02) -> float:
    """Longest straight back-up [m] up to ``want_m`` that ends ``keep_m`` clear of every obstacle.

    For looking again from further back (the camera cannot see nearer than its minimum range):
    the back-up stops short of obstacles behind (:func:`room_behind_m`), and every candidate
    end position keeps at least ``min(keep_m, clearance now)`` [m] from obstacles (backing
    obliquely toward a wall would otherwise leave no room to turn). 0.0 when no candidate of at
    least ``step_m`` qualifies. Other parameters as in :func:`backup_distance_m`.
    """
    p = _pose(pose)
    for name, v in (("want_m", want_m), ("keep_m", keep_m), ("step_m", step_m)):
        if not (math.isfinite(v) and v > 0):
            raise InvalidInput(f"{name} must be a positive number, got {v!r}")
    pts = _points(obstacles_xy)
    keep = min(keep_m, clearance_m(pts, p[:2]))
    room = room_behind_m(pts, p, rear_m=rear_m, half_width_m=half_width_m, margin_m=margin_m)
    back = -np.array([math.cos(p[2]), math.sin(p[2])])
    for d in np.arange(math.floor(min(want_m, room) / step_m + 1e-9) * step_m, step_m - 1e-9, -step_m):
        if clearance_m(pts, p[:2] + d * back) >= keep - 1e-9:
            return float(d)
    return 0.0

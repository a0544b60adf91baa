"""Navigator and walker helpers for steps: recalled heights, square-on crossing, step edges, ToF risers."""

from __future__ import annotations

import math

import numpy as np

from quadnav.geometry import make_transform
from quadnav.perception.tof import riser_explains
from quadnav.runtime.navigator import Navigator, blind_zone_walls, recall_scans, square_on_path, straight_path
from quadnav.runtime.walker import GaitWalker, _crosses_step
from quadnav.types import BezierPath, HeightMap

RES = 0.05
N = 60
ORIGIN = (-N * RES / 2, -N * RES / 2)
XS = ORIGIN[0] + (np.arange(N) + 0.5) * RES


def _map(elev: np.ndarray, unknown: np.ndarray | None = None, **layers) -> HeightMap:
    e = np.asarray(elev, np.float32).copy()
    unknown = np.zeros(e.shape, bool) if unknown is None else unknown
    e[unknown] = np.nan
    walls = np.zeros(e.shape, bool)
    return HeightMap({"elevation": e, "unknown": unknown, "walls": walls, "walkable": ~unknown & ~walls, **layers},
                     RES, ORIGIN)


def _stair(edge_x: float, rise: float = 0.09, yaw_deg: float = 0.0, floor: float = 0.0) -> np.ndarray:
    """Heights of a flight's first riser at ``edge_x`` (its normal turned by ``yaw_deg``)."""
    X, Y = np.meshgrid(XS, XS, indexing="ij")
    a = math.radians(yaw_deg)
    along = X * math.cos(a) + Y * math.sin(a)
    return np.where(along > edge_x, rise, 0.0) + floor


def test_recall_carries_heights_moved_where_they_match_and_onto_this_floor():
    # Seen from the origin: risers 0.5 and 1.1 m ahead. The robot walked 0.30 m but the odometry says
    # 0.35 (feet slip at a riser); this scan's floor reads 2 cm higher and it sees only beyond 0.3 m
    # (the second riser, not the first).
    old = _map(_stair(0.5) + _stair(1.1))
    X, _ = np.meshgrid(XS, XS, indexing="ij")
    now = _map(_stair(0.2) + _stair(0.8) + 0.02, unknown=X < 0.3)
    hm = recall_scans(now, np.array([0.35, 0.0, 0.0]), [(np.zeros(3), old)], radius_m=0.65)
    rec = np.asarray(hm["recalled_elevation"], float)
    row = rec[:, N // 2]
    known = np.isfinite(row)
    assert known.any()
    # the riser lands 0.2 m ahead (where it is), not 0.15 (where the odometry alone puts it) ...
    tread = XS[known][row[known] > 0.06]
    assert abs(tread.min() - 0.225) < 0.03
    # ... and the heights are on this scan's floor
    assert abs(np.nanmin(row) - 0.02) < 1e-6 and abs(np.nanmax(row[XS < 0.3]) - 0.11) < 1e-6
    # the elevation layer (the planner's) is unchanged
    assert np.array_equal(np.isnan(np.asarray(hm["elevation"])), np.isnan(np.asarray(now["elevation"])))


def test_square_on_path_crosses_a_riser_along_its_normal():
    hm = _map(_stair(0.35, yaw_deg=20.0))
    # the plan heads 35 deg right of the riser's normal, across it
    d = np.array([math.cos(math.radians(-15)), math.sin(math.radians(-15))])
    path = BezierPath(np.array([[[0.0, 0.0], 0.4 * d, 0.8 * d]]))
    sq = square_on_path(hm, path, 0.3)
    assert sq is not None
    end = sq.evaluate(1.0)[0]
    assert abs(math.degrees(math.atan2(end[1], end[0])) - 20.0) < 4.0
    # no step in reach: nothing to square up
    assert square_on_path(_map(np.zeros((N, N))), path, 0.3) is None
    # a wall on the straight line: no straight path
    blocked = _map(_stair(0.35, yaw_deg=20.0))
    walls = np.asarray(blocked["walls"]).copy()
    walls[np.argmin(abs(XS - 0.6)), :] = True
    blocked = blocked.with_layers(walls=walls, walkable=~walls)
    assert square_on_path(blocked, path, 0.3) is None
    assert straight_path(blocked, np.array([1.0, 0.0]), 0.8) is None
    assert straight_path(hm, np.array([1.0, 0.0]), 0.8) is not None


def test_near_step_sees_an_edge_under_the_robot_and_not_a_ramp():
    assert Navigator._near_step(None, _map(_stair(0.1)))
    assert not Navigator._near_step(None, _map(_stair(0.9)))  # the next step is well ahead
    ramp = np.maximum(XS - 0.0, 0.0)[:, None] * math.tan(math.radians(15)) * np.ones((1, N))
    assert not Navigator._near_step(None, _map(ramp))
    # recalled heights count (the camera does not see under the robot)
    X, Y = np.meshgrid(XS, XS, indexing="ij")
    blind = np.hypot(X, Y) < 0.5
    rec = np.where(blind, _stair(0.1), np.nan).astype(np.float32)
    assert Navigator._near_step(None, _map(_stair(0.1), unknown=blind, recalled_elevation=rec))
    assert not Navigator._near_step(None, _map(_stair(0.1), unknown=blind))


def test_blind_zone_walls_spare_a_tread_reached_over_the_recalled_one():
    # On the floor in front of a flight: the first tread (9 cm) is in the blind zone, recalled; the
    # second (18 cm) is seen right beyond it. It is a step up from the first, no box top.
    X, Y = np.meshgrid(XS, XS, indexing="ij")
    e = np.where(X > 0.6, 0.18, np.where(X > 0.25, 0.09, 0.0))
    blind = np.hypot(X, Y) < 0.62
    rec = np.where(blind & (X > 0.3), 0.09, np.where(blind & (X < 0.2), 0.0, np.nan)).astype(np.float32)
    recalled = blind & np.isfinite(rec) & (X < 0.2)  # cells the recall made walkable: the floor part
    hm = _map(e, unknown=blind & ~recalled, recalled_elevation=rec, recalled=recalled)
    assert not blind_zone_walls(hm, radius_m=0.65, max_step_m=0.095)["walls"].any()
    # without the recalled heights the second tread next to the blind zone stays a wall (a box top)
    plain = _map(e, unknown=blind & ~recalled, recalled=recalled)
    assert blind_zone_walls(plain, radius_m=0.65, max_step_m=0.095)["walls"].any()


def test_crosses_step_on_a_riser_not_on_a_ramp():
    path = BezierPath(np.array([[[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]]]))
    assert _crosses_step(_map(_stair(0.3)), path, 0.3)
    ramp = np.maximum(XS, 0.0)[:, None] * math.tan(math.radians(15)) * np.ones((1, N))
    assert not _crosses_step(_map(ramp), path, 0.3)
    assert not _crosses_step(_map(_stair(1.2)), path, 0.3)


class _NoRobot:
    pass


def test_walker_gait_on_a_step_edge_under_the_robot_is_rough():
    w = GaitWalker(_NoRobot(), None, gait="auto", unseen_fill_radius_m=0.0)
    path = BezierPath(np.array([[[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]]]))
    # just up a flight's last riser: flat ahead, the edge under the rear feet (x = -0.1)
    hm = _map(_stair(-0.1))
    w.profile = type("P", (), {"stance_feet": np.array([[0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, -0.1, 0],
                                                        [-0.1, 0.1, 0]])})()
    assert w._choose_gait(path, _map(_stair(-0.6)), 0.3, tilt_rad=0.0) == "crawl"
    assert w._choose_gait(path, hm, 0.3, tilt_rad=0.0) == "rough"


def test_gait_terrain_takes_recalled_heights_only_where_they_show_a_step():
    w = GaitWalker(_NoRobot(), None, gait="auto", unseen_fill_radius_m=0.0)
    X, Y = np.meshgrid(XS, XS, indexing="ij")
    blind = np.hypot(X, Y) < 0.4
    rec = np.where(blind, _stair(0.2), np.nan).astype(np.float32)
    hm = _map(_stair(0.2), unknown=blind, recalled_elevation=rec)
    out = w._gait_terrain(hm)
    assert np.isfinite(np.asarray(out["elevation"])[blind]).all()
    ramp = np.maximum(X, 0.0) * math.tan(math.radians(15))
    rec_ramp = np.where(blind, ramp, np.nan).astype(np.float32)
    out = w._gait_terrain(_map(ramp, unknown=blind, recalled_elevation=rec_ramp))
    assert np.isnan(np.asarray(out["elevation"])[blind]).all()  # left to the fill from the feet


def test_a_near_tof_reading_is_the_riser_of_a_mapped_step_not_a_phantom_or_a_wall():
    fz = -0.2  # the floor 0.2 m below the body origin
    c, s = math.cos(math.radians(20)), math.sin(math.radians(20))
    T = make_transform(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), (0.15, 0.0, 0.05))
    e = _stair(0.42)
    hm = _map(e)
    kw = dict(elevation=e, floor_z_m=fz, ground_m=0.0, max_step_m=0.095)
    # the cone's lowest ray (32.5 deg down) meets the riser 0.27 m ahead of the sensor at about 0.32 m
    assert riser_explains(hm, 0.32, T, **kw)
    assert not riser_explains(hm, 0.15, T, **kw)  # even the cone's lowest return is higher than the step
    tall = _stair(0.42, rise=0.3)
    assert not riser_explains(_map(tall), 0.32, T, **(kw | {"elevation": tall}))  # a wall, not a step
    assert not riser_explains(_map(np.zeros((N, N))), 0.32, T, **(kw | {"elevation": np.zeros((N, N))}))

"""Terrain lookup and foothold placement for the rough-terrain gait."""

from __future__ import annotations

import numpy as np
import pytest

from quadnav.errors import InvalidInput, Unreachable
from quadnav.gait.terrain import as_terrain, choose_foothold, flat_terrain
from quadnav.types import HeightMap


def plane_map(a=0.1, b=-0.05, c=0.02, res=0.05, shape=(40, 30), origin=(-1.0, -0.75)):
    xs = origin[0] + (np.arange(shape[0]) + 0.5) * res
    ys = origin[1] + (np.arange(shape[1]) + 0.5) * res
    elev = (a * xs[:, None] + b * ys[None, :] + c).astype(np.float64)
    return HeightMap({"elevation": elev}, res, origin), (a, b, c)


def test_heightmap_bilinear_is_exact_on_a_plane_and_nan_outside():
    hm, (a, b, c) = plane_map()
    ter = as_terrain(hm, frame="body")
    rng = np.random.default_rng(1)
    xy = np.stack([rng.uniform(-0.95, 0.95, 200), rng.uniform(-0.7, 0.7, 200)], axis=1)
    assert np.allclose(ter.height(xy), a * xy[:, 0] + b * xy[:, 1] + c, atol=1e-9)
    out = ter.height(np.array([[5.0, 0.0], [0.0, -3.0]]))
    assert np.all(np.isnan(out))


def test_heightmap_unknown_neighbour_falls_back_to_nearest_cell():
    elev = np.zeros((10, 10))
    elev[5, 5] = np.nan
    elev[4, 4] = 0.07
    hm = HeightMap({"elevation": elev}, 0.1, (0.0, 0.0))
    ter = as_terrain(hm)
    # the centre of cell (4, 4) is known; a point between (4, 4) and the NaN cell takes the nearest
    assert ter.height(np.array([[0.45, 0.45]]))[0] == pytest.approx(0.07)
    assert ter.height(np.array([[0.47, 0.47]]))[0] == pytest.approx(0.07)
    assert np.isnan(ter.height(np.array([[0.55, 0.55]]))[0])


def test_as_terrain_rejects_bad_input():
    with pytest.raises(InvalidInput, match="elevation"):
        as_terrain(HeightMap({"walls": np.zeros((3, 3), bool)}, 0.1, (0, 0)))
    with pytest.raises(InvalidInput, match="frame"):
        as_terrain(plane_map()[0], frame="odom")
    with pytest.raises(InvalidInput):
        as_terrain(42)
    assert as_terrain(None) is None
    assert flat_terrain(0.3).height(np.zeros((4, 2))).tolist() == [0.3] * 4


def step(xy):
    return np.where(xy[:, 0] >= 0.5, 0.06, 0.0)


def test_foothold_moves_off_an_edge_to_the_nearest_flat_spot():
    ter = as_terrain(step)
    ch = choose_foothold(ter, np.array([0.5, 0.0]), foot_radius_m=0.012, edge_margin_m=0.02)
    assert ch.flat and ch.within_step
    assert abs(ch.xyz[0] - 0.5) >= 0.032 - 1e-9
    assert ch.moved_m == pytest.approx(0.035, abs=0.003)  # nearest grid point outside 3.2 cm
    assert ch.xyz[2] == step(ch.xyz[None, :2])[0]
    # a flat desired spot stays where it is
    ch = choose_foothold(ter, np.array([0.3, 0.1]))
    assert np.allclose(ch.xyz, [0.3, 0.1, 0.0]) and ch.moved_m == 0.0


def test_foothold_step_height_limit_and_allowed_region():
    ter = as_terrain(step)
    # from a foothold 6 cm below, with a 4 cm step limit, only the lower tread qualifies
    ch = choose_foothold(ter, np.array([0.505, 0.0]), previous_z=0.0, max_step_m=0.04)
    assert ch.xyz[0] < 0.5 and ch.xyz[2] == 0.0
    # restricted to x >= 0.5 nothing qualifies: error, or relaxed (higher step) with the fallback
    allowed = lambda c: c[:, 0] >= 0.5  # noqa: E731
    with pytest.raises(Unreachable, match="no safe foothold"):
        choose_foothold(ter, np.array([0.505, 0.0]), previous_z=0.0, max_step_m=0.04, allowed=allowed)
    ch = choose_foothold(ter, np.array([0.505, 0.0]), previous_z=0.0, max_step_m=0.04, allowed=allowed,
                         fallback="desired")
    assert ch.flat and not ch.within_step and ch.xyz[0] >= 0.532 - 1e-9


def test_foothold_on_unknown_terrain():
    ter = as_terrain(lambda xy: np.full(len(xy), np.nan))
    with pytest.raises(Unreachable):
        choose_foothold(ter, np.array([0.0, 0.0]), fallback="desired")


def _blind(e, xs, r=0.45):
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    e = e.astype(np.float32)
    e[np.hypot(X, Y) < r] = np.nan
    return e


def test_fill_unseen_carries_a_ramp_into_the_blind_zone_and_keeps_box_tops_out():
    from quadnav.gait.terrain import fill_unseen

    n, res = 50, 0.05
    origin = (-n * res / 2, -n * res / 2)
    xs = origin[0] + (np.arange(n) + 0.5) * res
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    t = np.tan(np.radians(15.0))
    plane = 0.1 + t * X
    hm = HeightMap({"elevation": _blind(plane, xs)}, res, origin)
    feet = np.array([[x, y, 0.1 + t * x] for x in (0.095, -0.095) for y in (0.095, -0.095)])
    assert np.isnan(as_terrain(hm).height(np.array([[-0.1, 0.1]]))[0])  # unseen: no foothold height
    out = fill_unseen(hm, feet, radius_m=0.6)
    near = np.hypot(X, Y) < 0.45
    assert out.meta["filled_cells"] == near.sum()
    np.testing.assert_allclose(np.asarray(out["elevation"])[near], plane[near], atol=0.005)
    # a box's top (not walkable) next to the blind zone is not spread into it; the floor and the feet are
    box = (X > 0.4) & (X < 0.8) & (np.abs(Y) < 0.3)
    e = np.where(box, 0.2, 0.0)
    hm = HeightMap({"elevation": _blind(e, xs), "walkable": ~box}, res, origin)
    out = fill_unseen(hm, np.c_[feet[:, :2], np.zeros(4)], radius_m=0.6)
    assert np.nanmax(np.abs(np.asarray(out["elevation"])[near])) < 1e-6
    assert fill_unseen(out, None) is out  # nothing left to fill


def test_fill_unseen_keeps_a_walkable_box_top_out_and_a_tread_in():
    # Perception calls a box's flat top walkable; 16 cm above the feet it is no ground of theirs
    # (random-509: it tilted the fill by 9 cm on flat ground). A 9 cm tread is.
    from quadnav.gait.terrain import fill_unseen

    n, res = 50, 0.05
    origin = (-n * res / 2, -n * res / 2)
    xs = origin[0] + (np.arange(n) + 0.5) * res
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    feet = np.array([[x, y, 0.0] for x in (0.095, -0.095) for y in (0.095, -0.095)])
    near = np.hypot(X, Y) < 0.45
    top = (np.abs(X) < 0.3) & (Y < -0.45) & (Y > -0.8)
    hm = HeightMap({"elevation": _blind(np.where(top, 0.16, 0.0), xs), "walkable": np.ones((n, n), bool)}, res, origin)
    out = fill_unseen(hm, feet, radius_m=0.6)
    assert np.nanmax(np.abs(np.asarray(out["elevation"])[near])) < 1e-6
    tread = X > 0.3  # its near edge lies in the blind zone
    hm = HeightMap({"elevation": _blind(np.where(tread, 0.09, 0.0), xs), "walkable": np.ones((n, n), bool)}, res,
                   origin)
    out = fill_unseen(hm, feet, radius_m=0.6)
    assert np.nanmax(np.asarray(out["elevation"])[near]) > 0.03  # the step ahead is ground to climb


def test_the_cells_along_a_riser_stay_ground_for_the_fill():
    # Without the riser's foot and the tread's edge the fill blurred the riser (stairs.toml).
    from quadnav.gait.terrain import _ground_reached_from

    n, res = 30, 0.05
    xs = -n * res / 2 + (np.arange(n) + 0.5) * res
    e = np.where(xs[:, None] > 0.5, 0.09, 0.0) + 0 * xs[None, :]
    seen = np.ones((n, n), bool)
    feet = np.array([[x, y, 0.0] for x in (0.095, -0.095) for y in (0.095, -0.095)])
    kept = _ground_reached_from(e, seen, xs, xs, feet)
    i = int(np.searchsorted(xs, 0.5))
    assert kept[i - 1].all() and kept[i].all()  # the floor's last row and the tread's first
    box = e.copy()
    box[:, :] = 0.0
    box[5:10, 5:10] = 0.16
    kept = _ground_reached_from(box, seen, xs, xs, feet)
    assert not kept[5:10, 5:10].any() and kept[12:, 12:].all()


def test_the_next_treads_of_a_flight_are_ground_a_box_top_is_not():
    # Standing before the first 9 cm riser, the second tread is 18 cm up but one climbable step
    # from the first (dropping it blurred it in the fill and the climb fell, stairs.toml seed 1).
    from quadnav.gait.terrain import _ground_reached_from

    n, res = 40, 0.05
    xs = -n * res / 2 + (np.arange(n) + 0.5) * res
    e = (0.09 * (xs[:, None] > 0.2) + 0.09 * (xs[:, None] > 0.5) + 0 * xs[None, :]).astype(float)
    e[:, :6] = 0.0
    e[2:8, :6] = 0.16  # a box beside the floor, its top 16 cm up
    feet = np.array([[x, y, 0.0] for x in (0.095, -0.095) for y in (0.095, -0.095)])
    kept = _ground_reached_from(e, np.ones((n, n), bool), xs, xs, feet)
    assert kept[xs > 0.55][:, 10:].all()  # the second tread
    assert not kept[3:7, :5].any()  # the box top

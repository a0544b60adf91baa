"""Room for spot turns: clearance and the back-up that gives it (known answers + properties)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from quadnav.errors import InvalidInput
from quadnav.runtime.odom_map import OBSTACLE, OdomMap
from quadnav.runtime.turn_room import back_out_distance_m, backup_distance_m, clearance_m, room_behind_m


def _wall(x, y0=-0.5, y1=0.5, n=41):
    """Points of a wall across the x axis at ``x``."""
    return np.stack([np.full(n, x), np.linspace(y0, y1, n)], axis=-1)


def test_clearance_is_the_nearest_point():
    pts = np.array([[0.3, 0.0], [0.0, -0.2], [np.nan, 0.0]])
    assert clearance_m(pts, (0.0, 0.0)) == pytest.approx(0.2)
    assert clearance_m(np.zeros((0, 2)), (0.0, 0.0)) == math.inf


def test_no_backup_when_there_is_room():
    assert backup_distance_m(_wall(0.5), (0.0, 0.0, 0.0), need_m=0.24) == 0.0


def test_backup_from_a_wall_ahead_is_the_missing_clearance():
    # Wall 0.15 m ahead, heading +x: back up 0.24 - 0.15 = 0.09 m, rounded up to the 2.5 cm step.
    d = backup_distance_m(_wall(0.15), (0.0, 0.0, 0.0), need_m=0.24)
    assert d == pytest.approx(0.1)


def test_backup_follows_the_heading():
    # Same scene turned by 90 deg: the wall is at y = 0.15, the robot faces +y.
    pts = _wall(0.15)[:, ::-1]
    assert backup_distance_m(pts, (0.0, 0.0, math.pi / 2), need_m=0.24) == pytest.approx(0.1)


def test_wall_behind_limits_the_backup():
    # Ahead at 0.15 m, behind at 0.30 m (rear extent 0.2 + margin 0.02: 0.08 m of room).
    pts = np.concatenate([_wall(0.15), _wall(-0.30)])
    d = backup_distance_m(pts, (0.0, 0.0, 0.0), need_m=0.24)
    assert d == pytest.approx(0.075)  # as far as the wall behind allows: short of 0.24 m, still a gain
    pts = np.concatenate([_wall(0.15), _wall(-0.23)])
    assert math.isnan(backup_distance_m(pts, (0.0, 0.0, 0.0), need_m=0.24))  # no room at all
    pts = np.concatenate([_wall(0.15), _wall(-0.45)])
    assert backup_distance_m(pts, (0.0, 0.0, 0.0), need_m=0.24) == pytest.approx(0.1)


def test_side_wall_is_no_reason_to_back_up():
    # A wall alongside stays alongside: backing up gains nothing.
    pts = np.stack([np.linspace(-1, 1, 81), np.full(81, 0.18)], axis=-1)
    assert math.isnan(backup_distance_m(pts, (0.0, 0.0, 0.0), need_m=0.24))


def test_partial_gain_is_returned_when_the_full_clearance_is_out_of_reach():
    # Ahead at 0.05 m: 0.3 m back gives 0.35 m... but a side post at y=0.2 caps clearance.
    pts = np.concatenate([_wall(0.05, -0.1, 0.1, 9), [[-0.6, 0.2]]])
    d = backup_distance_m(pts, (0.0, 0.0, 0.0), need_m=0.24)
    assert 0.0 < d <= 0.3
    assert clearance_m(pts, (-d, 0.0)) > clearance_m(pts, (0.0, 0.0))


@given(st.floats(-math.pi, math.pi), st.floats(0.02, 0.23), st.floats(-1, 1), st.floats(-1, 1))
def test_backup_result_has_the_room_and_a_clear_way(yaw, gap, x0, y0):
    c, s = math.cos(yaw), math.sin(yaw)
    ahead = np.array([x0, y0]) + gap * np.array([c, s])
    pts = ahead + np.outer(np.linspace(-0.3, 0.3, 25), [-s, c])  # a wall across the heading
    d = backup_distance_m(pts, (x0, y0, yaw), need_m=0.24)
    assert d > 0
    assert clearance_m(pts, np.array([x0, y0]) - d * np.array([c, s])) >= 0.24 - 1e-9
    assert d <= 0.24 - gap + 0.025 + 1e-9  # the shortest candidate


def test_bad_input():
    with pytest.raises(InvalidInput):
        backup_distance_m(np.zeros((3, 3)), (0, 0, 0), need_m=0.2)
    with pytest.raises(InvalidInput):
        backup_distance_m(_wall(0.1), (0, 0, np.nan), need_m=0.2)
    with pytest.raises(InvalidInput):
        backup_distance_m(_wall(0.1), (0, 0, 0), need_m=-1.0)


def test_odom_map_obstacles_near():
    om = OdomMap((-1.0, -1.0, 1.0, 1.0), resolution=0.05)
    om.state[om.xy_to_cell([0.31, 0.01])[0], om.xy_to_cell([0.31, 0.01])[1]] = OBSTACLE
    om.state[om.xy_to_cell([0.9, 0.9])[0], om.xy_to_cell([0.9, 0.9])[1]] = OBSTACLE
    pts = om.obstacles_near((0.0, 0.0), 0.5)
    assert pts.shape == (1, 2)
    assert pts[0] == pytest.approx([0.325, 0.025])
    assert om.obstacles_near((0.0, 0.0), 2.0).shape == (2, 2)
    assert om.obstacles_near((5.0, 5.0), 0.5).shape == (0, 2)  # outside the map
    with pytest.raises(InvalidInput):
        om.obstacles_near((0.0, 0.0), 0.0)


def test_room_behind():
    assert room_behind_m(_wall(0.15), (0.0, 0.0, 0.0)) == math.inf  # ahead does not count
    assert room_behind_m(_wall(-0.5), (0.0, 0.0, 0.0)) == pytest.approx(0.28)  # 0.5 - 0.2 rear - 0.02
    assert room_behind_m(_wall(-0.5), (0.0, 0.0, math.pi)) == math.inf  # now it is ahead
    assert room_behind_m([[-0.5, 0.2]], (0.0, 0.0, 0.0)) == math.inf  # beside the band
    assert room_behind_m(_wall(-0.21), (0.0, 0.0, 0.0)) == 0.0


def test_back_out_keeps_clear_of_an_oblique_wall():
    # Heading -30 deg; a wall along y = 0.35 lies behind-left: straight back runs toward it.
    wall = np.stack([np.linspace(-2, 1, 121), np.full(121, 0.35)], axis=-1)
    pose = (0.0, 0.0, math.radians(-30))
    d = back_out_distance_m(wall, pose, want_m=0.3, keep_m=0.24)
    back = -np.array([math.cos(pose[2]), math.sin(pose[2])])
    assert 0 < d < room_behind_m(wall, pose)  # the clearance limits it, not the band behind
    assert clearance_m(wall, d * back) >= 0.24 - 1e-9
    assert clearance_m(wall, (d + 0.025) * back) < 0.24
    # Already nearer than keep_m: it may not get nearer still.
    d2 = back_out_distance_m(wall, (0.0, 0.15, math.radians(-30)), want_m=0.3, keep_m=0.24)
    assert d2 == 0.0
    assert back_out_distance_m(np.zeros((0, 2)), pose, want_m=0.3, keep_m=0.24) == pytest.approx(0.3)

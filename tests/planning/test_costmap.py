import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadnav.errors import InvalidInput
from quadnav.planning import build_costmap, inflation_penalty, lethal_mask
from quadnav.types import HeightMap


def _hm(**layers):
    return HeightMap(layers, 0.1, (0.0, 0.0))


def test_lethal_is_walls_union_unknown_union_out_of_view_union_tof():
    elev = np.zeros((6, 6), np.float32)
    elev[0, 0] = np.nan
    walls = np.zeros((6, 6), bool)
    walls[1, 1] = True
    unknown = np.zeros((6, 6), bool)
    unknown[2, 2] = True
    observed = np.ones((6, 6), bool)
    observed[3, 3] = False
    tof = np.zeros((6, 6), bool)
    tof[4, 4] = True
    lethal, unk = lethal_mask(_hm(elevation=elev, walls=walls, unknown=unknown, observed=observed,
                                  tof_obstacle=tof))
    expect = np.zeros((6, 6), bool)
    for c in [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4)]:
        expect[c] = True
    np.testing.assert_array_equal(lethal, expect)
    # unknown stays distinguishable from real obstacles
    np.testing.assert_array_equal(np.argwhere(unk), [[0, 0], [2, 2], [3, 3]])
    lethal2, _ = lethal_mask(_hm(elevation=elev, walls=walls, unknown=unknown), unknown_is_lethal=False)
    np.testing.assert_array_equal(np.argwhere(lethal2), [[1, 1]])


def test_walkable_layer_is_used_when_present():
    elev = np.zeros((5, 5), np.float32)
    walkable = np.ones((5, 5), bool)
    walkable[2, 3] = False
    lethal, unk = lethal_mask(_hm(elevation=elev, walkable=walkable))
    np.testing.assert_array_equal(np.argwhere(lethal), [[2, 3]])
    assert not unk.any()


def test_clearance_is_exact_euclidean_distance_to_nearest_lethal_cell():
    rng = np.random.default_rng(3)
    walls = rng.random((12, 9)) < 0.1
    walls[0, 0] = True
    cm = build_costmap(_hm(walls=walls), robot_half_width_m=0.15, inflation_radius_m=0.4)
    ii, jj = np.nonzero(walls)
    for i in range(12):
        for j in range(9):
            brute = np.min(np.hypot(ii - i, jj - j)) * 0.1
            assert cm.clearance[i, j] == pytest.approx(brute, abs=1e-6)
    np.testing.assert_array_equal(cm.inflated, cm.clearance <= np.float32(0.15))
    assert cm.clearance.dtype == np.float32 and not cm.clearance.flags.writeable


def test_penalty_follows_nav2_decay():
    cl = np.array([[0.0, 0.1, 0.15, 0.25, 0.55, 0.56]])
    pen = inflation_penalty(cl, robot_half_width_m=0.15, inflation_radius_m=0.55, cost_scaling_factor=3.0)
    np.testing.assert_allclose(pen[0], [1, 1, 1, np.exp(-0.3), np.exp(-1.2), 0], rtol=1e-6)


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), r1=st.floats(0.0, 0.5), r2=st.floats(0.0, 0.5))
def test_inflation_is_monotone_in_radius(seed, r1, r2):
    r1, r2 = sorted((r1, r2))
    walls = np.random.default_rng(seed).random((15, 15)) < 0.05
    walls[7, 7] = True
    hm = _hm(walls=walls)
    a = build_costmap(hm, robot_half_width_m=r1, inflation_radius_m=0.5)
    b = build_costmap(hm, robot_half_width_m=r2, inflation_radius_m=0.5)
    assert np.all(a.inflated <= b.inflated)
    assert np.all(a.lethal <= a.inflated)


def test_map_without_obstacles_has_finite_clearance():
    cm = build_costmap(_hm(elevation=np.zeros((4, 5), np.float32)))
    assert np.all(np.isfinite(cm.clearance)) and not cm.inflated.any()


def test_bad_input_gives_clear_errors():
    with pytest.raises(InvalidInput, match="every cell"):
        build_costmap(_hm(elevation=np.full((4, 4), np.nan, np.float32)))
    with pytest.raises(InvalidInput, match="non-empty"):
        build_costmap(_hm(elevation=np.zeros((0, 4), np.float32)))
    with pytest.raises(InvalidInput, match="robot_half_width_m"):
        build_costmap(_hm(elevation=np.zeros((4, 4), np.float32)), robot_half_width_m=-0.1)
    with pytest.raises(InvalidInput, match="inflation_radius_m"):
        build_costmap(_hm(elevation=np.zeros((4, 4), np.float32)), robot_half_width_m=0.3, inflation_radius_m=0.1)
    with pytest.raises(InvalidInput, match="layers"):
        build_costmap(_hm(density=np.zeros((4, 4))))
    with pytest.raises(InvalidInput, match="inf"):
        build_costmap(_hm(elevation=np.full((4, 4), np.inf, np.float32)))
    with pytest.raises(InvalidInput, match="HeightMap"):
        lethal_mask(np.zeros((3, 3)))


def test_known_free_disc_clears_only_unseen_cells_around_the_robot():
    unknown = np.zeros((20, 20), bool)
    unknown[:8, :] = True  # the robot's own surroundings were never seen
    walls = np.zeros((20, 20), bool)
    walls[3, 3] = True
    hm = _hm(elevation=np.where(unknown, np.nan, 0.0).astype(np.float32), unknown=unknown, walls=walls)
    base = build_costmap(hm, robot_half_width_m=0.1, inflation_radius_m=0.3)
    freed = build_costmap(hm, robot_half_width_m=0.1, inflation_radius_m=0.3, known_free_xy=(0.35, 0.35),
                          known_free_radius_m=0.25)
    xs, ys = hm.cell_centers()
    disc = np.hypot(xs[:, None] - 0.35, ys[None, :] - 0.35) <= 0.25
    np.testing.assert_array_equal(freed.lethal, base.lethal & ~(disc & unknown & ~walls))
    assert freed.lethal[3, 3] and base.lethal[3, 3]  # a wall stays a wall
    np.testing.assert_array_equal(freed.unknown, unknown & ~(disc & ~walls))
    with pytest.raises(InvalidInput, match="known_free_radius_m"):
        build_costmap(hm, known_free_xy=(0, 0), known_free_radius_m=-1.0)

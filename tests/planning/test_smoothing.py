import math

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from planning_refs import ref_rdp, seg_dist

from quadnav.errors import InvalidInput
from quadnav.planning import bezier_from_polyline, build_costmap, check_path, refine_path, simplify_path
from quadnav.planning.simplify import simplify_indices
from quadnav.types import HeightMap

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True)
polylines = arrays(np.float64, st.tuples(st.integers(0, 40), st.just(2)), elements=st.floats(-5, 5, width=32))


@SETTINGS
@given(pts=polylines, eps=st.floats(0.0, 1.0))
def test_rdp_kernel_matches_reference_and_keeps_endpoints_and_error_bound(pts, eps):
    idx = simplify_indices(pts, epsilon_m=eps)
    assert idx.tolist() == ref_rdp(pts, eps)
    if len(pts) == 0:
        return
    assert idx[0] == 0 and idx[-1] == len(pts) - 1
    # every dropped point lies within eps of the simplified segment spanning it
    for a, b in zip(idx[:-1], idx[1:]):
        for k in range(a + 1, b):
            assert seg_dist(pts[k], pts[a], pts[b]) <= eps + 1e-12


def test_rdp_agrees_with_shapely_on_grid_paths():
    rng = np.random.default_rng(1)
    for _ in range(20):
        steps = rng.choice([-1, 0, 1], size=(80, 2))
        steps[np.all(steps == 0, axis=1)] = (1, 0)
        pts = np.cumsum(steps, axis=0) * 0.05 + rng.normal(0, 0.01, (80, 2))
        ours = simplify_path(pts, epsilon_m=0.05)
        ref = np.asarray(shapely.LineString(pts).simplify(0.05, preserve_topology=False).coords)
        np.testing.assert_allclose(ours, ref)


def test_rdp_bad_input():
    with pytest.raises(InvalidInput):
        simplify_path(np.zeros((3, 3)))
    with pytest.raises(InvalidInput):
        simplify_path([[0, 0], [np.nan, 1]])
    with pytest.raises(InvalidInput):
        simplify_path([[0, 0], [1, 1]], epsilon_m=-1)


@SETTINGS
@given(pts=arrays(np.float64, st.tuples(st.integers(2, 12), st.just(2)), elements=st.floats(-3, 3, width=32)))
def test_bezier_is_continuous_c1_inside_g1_at_the_ends_and_hits_the_endpoints(pts):
    keep = np.r_[True, np.any(np.diff(pts, axis=0) != 0, axis=1)]
    if keep.sum() < 2:
        with pytest.raises(InvalidInput):
            bezier_from_polyline(pts)
        return
    bz = bezier_from_polyline(pts)
    c = bz.control_points
    p = pts[keep]
    np.testing.assert_allclose(bz.evaluate(0.0)[0], p[0])
    np.testing.assert_allclose(bz.evaluate(bz.n_segments)[0], p[-1])
    np.testing.assert_array_equal(c[1:, 0], c[:-1, 2])  # C0
    for s in range(1, bz.n_segments):
        d_end = 2 * (c[s - 1, 2] - c[s - 1, 1])  # derivative at the end of segment s-1
        d_start = 2 * (c[s, 1] - c[s, 0])
        if s in (1, bz.n_segments - 1):  # joins with the straight lead-in / lead-out: same direction
            cross = d_end[0] * d_start[1] - d_end[1] * d_start[0]
            assert abs(cross) <= 1e-9 * (1 + np.linalg.norm(d_end) * np.linalg.norm(d_start))
            assert d_end @ d_start >= 0
        else:
            np.testing.assert_allclose(d_end, d_start, atol=1e-12)  # C1


def test_bezier_cuts_a_90_degree_corner_by_7cm():
    bz = bezier_from_polyline([[0.0, 0.0], [0.4, 0.0], [0.4, 0.4]])
    assert bz.n_segments == 3
    curve = bz.sample(400)
    cut = np.min(np.hypot(curve[:, 0] - 0.4, curve[:, 1]))
    assert cut == pytest.approx(0.2 * math.sqrt(2) / 4, abs=1e-4)  # 7.07 cm
    # curvature: exact formula against a finite-difference estimate; max at the apex
    u = np.linspace(1.01, 1.99, 50)
    k = bz.curvature(u)
    assert np.all(k > 0)  # a left turn
    du = 1e-5
    p0, p1, p2 = bz.evaluate(u - du), bz.evaluate(u), bz.evaluate(u + du)
    d1, d2 = (p2 - p0) / (2 * du), (p2 - 2 * p1 + p0) / du**2
    k_num = (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.hypot(*d1.T) ** 3
    np.testing.assert_allclose(k, k_num, rtol=1e-3)
    assert bz.curvature(1.5)[0] == pytest.approx(1 / (0.2 / math.sqrt(2)), rel=1e-9)
    # length: two straight 0.2 m pieces plus the curved corner (shorter than the 0.4 m it replaces)
    assert 0.2 + 0.2 + 0.3 < bz.length_m < 0.8


def _lshape_costmap():
    walls = np.zeros((40, 40), bool)
    walls[10:40, 10:30] = True  # a block; the path must go around its corner at (10, 30)
    hm = HeightMap({"elevation": np.zeros((40, 40), np.float32), "walls": walls}, 0.05, (0.0, 0.0))
    return build_costmap(hm, robot_half_width_m=0.1, inflation_radius_m=0.3)


def test_check_detects_corner_cut_and_refinement_fixes_it():
    cm = _lshape_costmap()
    # a raw grid path hugging the inflated block: up along x = row 7, then along y = col 32
    cells = [(i, 5) for i in range(2, 8)] + [(7, j) for j in range(6, 33)] + [(i, 32) for i in range(8, 38)]
    assert not cm.inflated[tuple(np.array(cells).T)].any()
    raw = cm.cell_to_xy(np.array(cells))
    naive = bezier_from_polyline(simplify_path(raw, epsilon_m=0.3))
    chk = check_path(naive, cm)
    assert not chk.ok and chk.n_violations > 0 and chk.first_violation_xy is not None
    simplified, bz, fixed = refine_path(raw, cm, epsilon_m=0.3)
    assert fixed.ok and fixed.iterations >= 1 and fixed.refinements
    assert len(simplified) > len(simplify_path(raw, epsilon_m=0.3))
    _assert_curve_never_inside_inflated(bz, cm)  # independent dense re-check


def test_rectangle_footprint_is_stricter_than_the_centre_line():
    cm = _lshape_costmap()
    # a straight path passing 0.125 m beside the block (free for the disc of radius 0.1)
    line = bezier_from_polyline(cm.cell_to_xy(np.array([[7, 2], [7, 37]])))
    assert check_path(line, cm).ok
    assert check_path(line, cm, footprint="rectangle", half_length_m=0.05).ok
    # the same body with a 0.2 m half width hits the block's cells
    wide = check_path(line, cm, footprint="rectangle", half_width_m=0.2, half_length_m=0.05)
    assert not wide.ok
    with pytest.raises(InvalidInput):
        check_path(line, cm, footprint="hexagon")


@settings(max_examples=25, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), eps=st.floats(0.02, 0.5))
def test_refined_curve_of_a_planned_path_always_stays_in_free_cells(seed, eps):
    from planning_refs import random_heightmap

    from quadnav.planning import plan_path

    rng = np.random.default_rng(seed)
    hm = random_heightmap(rng, 40, 40, p_wall=0.01, res=0.05, rough=False, blobs=True)
    cm = build_costmap(hm, robot_half_width_m=0.1, inflation_radius_m=0.3)
    free = np.argwhere(~cm.inflated)
    if len(free) < 2:
        return
    s, g = free[rng.choice(len(free), 2, replace=False)]
    pp = plan_path(cm, cm.cell_to_xy(s), cm.cell_to_xy(g), rdp_epsilon_m=eps, goal_tolerance_m=0.0,
                   start_policy="error")
    if not pp.result.ok or pp.bezier is None:
        return
    assert pp.check.ok, pp.check.refinements
    _assert_curve_never_inside_inflated(pp.bezier, cm)


def _assert_curve_never_inside_inflated(bz, cm):
    """Dense samples: none may lie strictly inside an inflated cell (touching its edge is allowed)."""
    pts = bz.sample(200)
    ok = np.zeros(len(pts), bool)
    for dx in (-1e-9, 1e-9):
        for dy in (-1e-9, 1e-9):
            c = cm.xy_to_cell(pts + [dx, dy])
            ok |= ~cm.inflated[c[:, 0], c[:, 1]]
    assert ok.all(), pts[~ok][:5]


def test_exact_curve_cells_contain_every_dense_sample_cell():
    from quadnav.planning.footprint import curve_cells

    rng = np.random.default_rng(5)
    cm = _lshape_costmap()
    for _ in range(30):
        pts = rng.uniform(0.05, 1.95, size=(rng.integers(2, 8), 2))
        bz = bezier_from_polyline(pts)
        u, cells = curve_cells(bz, cm)
        assert np.all(np.diff(u) > 0)  # in order along the curve
        # reference: the cells of very dense samples (away from cell boundaries) are all found
        dense = bz.sample(2000)
        frac = (dense - np.asarray(cm.origin)) / cm.resolution
        interior = np.all(np.abs(frac - np.round(frac)) > 1e-6, axis=1)
        ref = {tuple(c) for c in cm.xy_to_cell(dense[interior]).tolist()}
        assert ref <= {tuple(c) for c in cells.tolist()}
        # and every reported piece really is in its cell: its middle point maps to it
        np.testing.assert_array_equal(cm.xy_to_cell(bz.evaluate(u)), cells)

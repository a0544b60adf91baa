import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from planning_refs import dijkstra_cost, paper_bruteforce, paper_levels_optimum, random_heightmap, ref_astar

from quadnav.planning import build_costmap, objective_value, path_terms, plan
from quadnav.planning.astar import astar_search, paper_exact_search
from quadnav.planning.goals import border_goal_mask, point_goal_mask
from quadnav.types import PlanStatus

SETTINGS = settings(max_examples=80, deadline=None, derandomize=True)


def _random_case(seed, nx=14, ny=12, p_wall=0.15, half_width=0.05):
    rng = np.random.default_rng(seed)
    hm = random_heightmap(rng, nx, ny, p_wall=p_wall, res=0.1, rough=bool(seed % 2))
    cm = build_costmap(hm, robot_half_width_m=half_width, inflation_radius_m=0.4, cost_scaling_factor=3.0)
    free = np.argwhere(~cm.inflated)
    if len(free) < 2:
        return None
    s, g = free[rng.choice(len(free), 2, replace=False)]
    return cm, tuple(int(v) for v in s), tuple(int(v) for v in g)


@pytest.mark.parametrize("mode", ["plain", "additive", "paper"])
@pytest.mark.parametrize("heuristic", ["euclidean", "manhattan", "minkowski", "octile"])
def test_kernel_matches_python_reference(mode, heuristic):
    for seed in range(6):
        case = _random_case(seed)
        if case is None:
            continue
        cm, s, g = case
        gm = point_goal_mask(cm, g)
        out = astar_search(cm, s, gm, goal_cell=g, mode=mode, heuristic=heuristic, a=1.0, b=1.2, c=0.7, d=2.0)
        ref_cells, ref_exp = ref_astar(cm, s, gm, g, mode=mode, heuristic=heuristic, a=1.0, b=1.2, c=0.7, d=2.0)
        if ref_cells is None:
            assert out.status is PlanStatus.NO_PATH
        else:
            assert out.status is PlanStatus.SUCCESS
            np.testing.assert_array_equal(out.cells, np.array(ref_cells))
        assert out.expansions == ref_exp


@pytest.mark.parametrize("mode", ["plain", "additive"])
def test_kernel_cost_matches_a_heapq_reference(mode):
    for seed in range(10):
        case = _random_case(seed, nx=20, ny=18)
        if case is None:
            continue
        cm, s, g = case
        gm = point_goal_mask(cm, g)
        out = astar_search(cm, s, gm, goal_cell=g, mode=mode, heuristic="octile", a=1.0, b=1.0, c=0.7, d=2.0)
        ref_cells, _ = ref_astar(cm, s, gm, g, mode=mode, heuristic="octile", a=1.0, b=1.0, c=0.7, d=2.0,
                                 queue="heapq")
        assert (ref_cells is None) == (out.status is PlanStatus.NO_PATH)
        if ref_cells is not None:
            terms_k, terms_r = path_terms(cm, out.cells), path_terms(cm, np.array(ref_cells))
            obj = "plain" if mode == "plain" else "additive"
            assert objective_value(terms_k, obj, a=1.0, c=0.7, d=2.0) == pytest.approx(
                objective_value(terms_r, obj, a=1.0, c=0.7, d=2.0), rel=1e-12)


def test_kernel_matches_reference_in_exploration():
    for seed in range(4):
        cm, s, _ = _random_case(seed, p_wall=0.1)
        gm = border_goal_mask(cm)
        for mode in ("additive", "paper"):
            out = astar_search(cm, s, gm, explore=True, mode=mode)
            ref_cells, ref_exp = ref_astar(cm, s, gm, explore=True, mode=mode)
            np.testing.assert_array_equal(out.cells, np.array(ref_cells))
            assert out.expansions == ref_exp


@SETTINGS
@given(seed=st.integers(0, 100_000), a=st.floats(0.5, 2.0), c=st.floats(0.0, 3.0), d=st.floats(0.0, 5.0))
def test_additive_cost_equals_dijkstra(seed, a, c, d):
    case = _random_case(seed)
    if case is None:
        return
    cm, s, g = case
    gm = point_goal_mask(cm, g)
    res = plan(cm, cm.cell_to_xy(s), cm.cell_to_xy(g), mode="additive", a=a, b=a, c=c, d=d, goal_tolerance_m=0.0,
               start_policy="error")
    ref = dijkstra_cost(cm, s, gm, a=a, c=c, d=d)
    if math.isinf(ref):
        assert res.status is PlanStatus.NO_PATH
    else:
        assert res.ok
        assert res.cost == pytest.approx(ref, rel=1e-9, abs=1e-9)


@SETTINGS
@given(seed=st.integers(0, 100_000))
def test_plain_length_equals_dijkstra_and_exploration_cost_is_minimal(seed):
    case = _random_case(seed, p_wall=0.1)
    if case is None:
        return
    cm, s, g = case
    res = plan(cm, cm.cell_to_xy(s), cm.cell_to_xy(g), mode="plain", goal_tolerance_m=0.0, start_policy="error")
    ref = dijkstra_cost(cm, s, point_goal_mask(cm, g), length_only=True)
    if math.isinf(ref):
        assert res.status is PlanStatus.NO_PATH
    else:
        assert res.length_m == pytest.approx(ref, rel=1e-9)
    ex = plan(cm, cm.cell_to_xy(s), explore=True, mode="additive", start_policy="error")
    ref = dijkstra_cost(cm, s, border_goal_mask(cm), a=1.0, c=0.5, d=2.0)
    if math.isinf(ref):
        assert not ex.ok
    else:
        assert ex.cost == pytest.approx(ref, rel=1e-9)
        assert border_goal_mask(cm)[tuple(ex.goal_cell)]


@SETTINGS
@given(seed=st.integers(0, 100_000), c=st.floats(0.0, 20.0), d=st.floats(0.0, 3.0), explore=st.booleans())
def test_paper_never_beats_paper_exact_and_exact_matches_level_enumeration(seed, c, d, explore):
    case = _random_case(seed, nx=12, ny=10, p_wall=0.12)
    if case is None:
        return
    cm, s, g = case
    kw = dict(explore=True) if explore else dict(goal_xy=cm.cell_to_xy(g))
    common = dict(a=1.0, c=c, d=d, goal_tolerance_m=0.0, start_policy="error")
    heur = plan(cm, cm.cell_to_xy(s), mode="paper", **kw, **common)
    exact = plan(cm, cm.cell_to_xy(s), mode="paper_exact", **kw, **common)
    assert heur.ok == exact.ok
    gm = border_goal_mask(cm) if explore else point_goal_mask(cm, g)
    oracle = paper_levels_optimum(cm, s, gm, a=1.0, c=c, d=d)
    if not exact.ok:
        assert math.isinf(oracle)
        return
    assert heur.cost >= exact.cost - 1e-9
    assert exact.cost == pytest.approx(oracle, abs=1e-9)
    # the reported cost is the objective of the returned path
    assert exact.cost == pytest.approx(objective_value(path_terms(cm, exact.cells), "paper", a=1.0, c=c, d=d))


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), c=st.floats(0.0, 30.0), d=st.floats(0.0, 3.0))
def test_paper_exact_equals_bruteforce_over_all_simple_paths_on_3x4_grids(seed, c, d):
    rng = np.random.default_rng(seed)
    hm = random_heightmap(rng, 3, 4, p_wall=0.2, res=0.1, rough=True)
    cm = build_costmap(hm, robot_half_width_m=0.0, inflation_radius_m=0.2)
    free = np.argwhere(~cm.inflated)
    if len(free) < 2:
        return
    s, g = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
    gm = point_goal_mask(cm, g)
    brute = paper_bruteforce(cm, s, gm, a=1.0, c=c, d=d)
    out = paper_exact_search(cm, s, gm, goal_cell=g, a=1.0, c=c, d=d)
    if math.isinf(brute):
        assert out.status is PlanStatus.NO_PATH
    else:
        assert out.objective == pytest.approx(brute, abs=1e-9)


@SETTINGS
@given(seed=st.integers(0, 100_000), mode=st.sampled_from(["additive", "paper", "paper_exact", "plain"]),
       explore=st.booleans(), half_width=st.sampled_from([0.0, 0.1, 0.15]))
def test_returned_path_never_enters_an_inflated_cell(seed, mode, explore, half_width):
    case = _random_case(seed, nx=16, ny=16, p_wall=0.06, half_width=half_width)
    if case is None:
        return
    cm, s, g = case
    kw = dict(explore=True) if explore else dict(goal_xy=cm.cell_to_xy(g))
    res = plan(cm, cm.cell_to_xy(s), mode=mode, start_policy="error", **kw)
    if not res.ok:
        assert res.status is PlanStatus.NO_PATH
        return
    assert not cm.inflated[res.cells[:, 0], res.cells[:, 1]].any()
    steps = np.abs(np.diff(res.cells, axis=0))
    assert np.all(steps.max(axis=1) == 1)  # 8-connected, no jumps
    diag = steps.sum(axis=1) == 2
    # no diagonal corner cutting past an inflated cell
    a, b = res.cells[:-1][diag], res.cells[1:][diag]
    assert not cm.inflated[a[:, 0], b[:, 1]].any() and not cm.inflated[b[:, 0], a[:, 1]].any()


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 100_000), c=st.floats(1.0, 40.0))
def test_paper_exact_branch_and_bound_on_larger_maps_with_strong_clearance_weight(seed, c):
    rng = np.random.default_rng(seed)
    hm = random_heightmap(rng, 26, 24, p_wall=0.04, res=0.1, rough=True, blobs=True)
    cm = build_costmap(hm, robot_half_width_m=0.05, inflation_radius_m=0.4)
    free = np.argwhere(~cm.inflated)
    if len(free) < 2:
        return
    s, g = (tuple(int(v) for v in free[k]) for k in rng.choice(len(free), 2, replace=False))
    gm = point_goal_mask(cm, g)
    oracle = paper_levels_optimum(cm, s, gm, a=1.0, c=c, d=1.0)
    out = paper_exact_search(cm, s, gm, goal_cell=g, a=1.0, c=c, d=1.0)
    if math.isinf(oracle):
        assert out.status is PlanStatus.NO_PATH
    else:
        assert out.objective == pytest.approx(oracle, abs=1e-9)

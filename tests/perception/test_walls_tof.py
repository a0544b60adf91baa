import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from quadnav.drivers.base import RangeReading
from quadnav.errors import InvalidInput
from quadnav.geometry.transforms import make_transform, rot_z
from quadnav.perception.tof import fuse_tof, tof_footprint
from quadnav.perception.walls import walls_map
from quadnav.types import HeightMap


def walls_reference(e, max_step):
    """Cell by cell: a cell is a wall if some 4-neighbour is lower by more than max_step."""
    nx, ny = e.shape
    w = np.zeros(e.shape, bool)
    for i in range(nx):
        for j in range(ny):
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                a, b = i + di, j + dj
                if 0 <= a < nx and 0 <= b < ny and np.isfinite(e[i, j]) and np.isfinite(e[a, b]):
                    if e[i, j] - e[a, b] > max_step:
                        w[i, j] = True
    return w


def test_a_5cm_step_is_a_wall_and_the_floor_around_it_is_not():
    e = np.zeros((20, 20), np.float32)
    e[10:, :] = 0.05  # a 5 cm step up at row 10
    e[0, 0] = np.nan
    out = walls_map(e, max_step_m=0.04)
    assert out["walls"][10, :].all()  # the step's top edge
    assert not out["walls"][:10].any() and not out["walls"][11:].any()
    assert out["walkable"][:10, 1:].all() and out["walkable"][11:].all()
    assert out["unknown"][0, 0] and not out["walls"][0, 0] and not out["walkable"][0, 0]
    assert not walls_map(e, max_step_m=0.06)["walls"].any()  # the robot can step 6 cm


@settings(max_examples=40, deadline=None, derandomize=True)
@given(arrays(np.float32, (7, 9), elements=st.one_of(st.floats(-0.25, 0.5, width=32), st.just(np.nan))),
       st.floats(0.01, 0.2))
def test_walls_match_reference_and_shrink_with_a_larger_step(e, step):
    out = walls_map(e, max_step_m=step)
    np.testing.assert_array_equal(out["walls"], walls_reference(e, step))
    assert not (out["walkable"] & (out["walls"] | out["unknown"])).any()
    bigger = walls_map(e, max_step_m=step * 1.5)["walls"]
    assert not (bigger & ~out["walls"]).any()


def test_walls_bad_input():
    with pytest.raises(InvalidInput, match="max_step_m"):
        walls_map(np.zeros((3, 3)), max_step_m=0)
    with pytest.raises(InvalidInput, match="2-D float"):
        walls_map(np.zeros((3, 3), np.int8))
    with pytest.raises(InvalidInput, match="unknown"):
        walls_map(np.zeros((3, 3)), unknown=np.zeros((2, 2), bool))


def flat_map(n=60, res=0.05):
    e = np.zeros((n, n), np.float32)
    unknown = np.zeros((n, n), bool)
    unknown[:, :5] = True
    return HeightMap({"elevation": e, "unknown": unknown}, res, (-n * res / 2, -n * res / 2))


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, -60.0])
def test_a_close_tof_reading_marks_its_beam_cells(yaw_deg):
    hm = flat_map()
    T = make_transform(rot_z(math.radians(yaw_deg)), (0.1, 0.0, 0.1))
    out = fuse_tof(hm, RangeReading(0.25, "ok"), T_body_tof=T, fov_deg=25.0)
    tof = out["tof_obstacle"]
    assert tof.any()
    assert out["walls"][tof].all() and not out["walkable"][tof].any()
    xy = out.cell_to_xy(np.argwhere(tof))
    d = xy - np.array([0.1, 0.0])
    r = np.hypot(d[:, 0], d[:, 1])
    bearing = np.degrees(np.arctan2(d[:, 1], d[:, 0])) - yaw_deg
    # One cell deep: nearer cells of the cone are free by the reading, farther ones hidden.
    assert np.all(np.abs(r - 0.25) <= 0.025 + 1e-9) and np.all(np.abs(bearing) <= 12.5 + 1e-6)
    assert out.meta["tof"][-1]["used"]


def test_far_or_failed_tof_readings_change_nothing():
    hm = flat_map()
    T = make_transform(None, (0.1, 0.0, 0.1))
    for reading in (RangeReading(0.5, "ok"), RangeReading(float("nan"), "out_of_range"),
                    RangeReading(0.2, "error"), RangeReading(0.01, "ok")):
        out = fuse_tof(hm, reading, T_body_tof=T)
        assert not out["tof_obstacle"].any() and not out.meta["tof"][-1]["used"]
        np.testing.assert_array_equal(out["walkable"], ~hm["unknown"])


def test_tof_footprint_never_empty_and_bad_input():
    foot = tof_footprint((40, 40), 0.05, (-1.0, -1.0), 0.07, make_transform(None, (0.0, 0.0, 0.1)), fov_deg=2.0)
    assert foot.sum() >= 1
    with pytest.raises(InvalidInput, match="RangeReading"):
        fuse_tof(flat_map(), 0.2, T_body_tof=np.eye(4))
    with pytest.raises(InvalidInput, match="T_body_tof"):
        fuse_tof(flat_map(), RangeReading(0.2), T_body_tof=np.eye(3))
    down = make_transform(np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]]), (0, 0, 0.1))
    with pytest.raises(InvalidInput, match="straight"):
        fuse_tof(flat_map(), RangeReading(0.2), T_body_tof=down)


def test_shadow_edges_are_not_walls():
    from quadnav.perception.walls import walls_map

    e = np.zeros((10, 10), np.float32)
    e[3, 4:6] = 0.3  # a box face, seen
    e[4:, 4:6] = 0.3  # its shadow: the occluder's height, but not seen
    unknown = np.zeros((10, 10), bool)
    unknown[4:, 4:6] = True
    out = walls_map(e, max_step_m=0.06, unknown=unknown)
    assert out["walls"][3, 4:6].all()  # the face is a wall
    assert not out["walls"][4:].any()  # the shadow's edges are not
    assert not out["walkable"][4:, 4:6].any() and out["unknown"][4:, 4:6].all()

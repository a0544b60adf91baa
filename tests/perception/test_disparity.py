import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from quadnav.errors import InvalidInput
from quadnav.perception import _kernels
from quadnav.perception.disparity import depth_to_disparity, disparity_to_depth, n_disparity_bins, v_disparity


def v_disparity_reference(disp, step, n_bins):
    """Plain numpy version of paper eq. 2.0."""
    out = np.zeros((disp.shape[0], n_bins), np.int32)
    for v in range(disp.shape[0]):
        row = disp[v]
        row = row[np.isfinite(row) & (row > 0)]
        k = np.floor(row.astype(np.float64) / step + 0.5).astype(np.int64)
        k = k[k < n_bins]
        out[v] = np.bincount(k, minlength=n_bins)[:n_bins]
    return out


def test_round_trip_and_invalid_never_inf():
    z = np.array([[0.0, np.nan, np.inf, -1.0], [0.2, 0.35, 2.0, 50.0]], np.float32)
    d = depth_to_disparity(z, fx=441.25, baseline_m=0.075, min_depth_m=0.35, max_depth_m=40.0)
    assert d.dtype == np.float32
    assert not np.isinf(d).any()
    assert np.isnan(d[0]).all() and np.isnan(d[1, 0]) and np.isnan(d[1, 3])
    np.testing.assert_allclose(d[1, 1:3], 441.25 * 0.075 / np.array([0.35, 2.0]), rtol=1e-6)
    back = disparity_to_depth(d, fx=441.25, baseline_m=0.075)
    np.testing.assert_allclose(back[1, 1:3], [0.35, 2.0], rtol=1e-6)
    assert np.isnan(back[0]).all()
    zero = disparity_to_depth(np.zeros((2, 2), np.float32), fx=400, baseline_m=0.1)
    assert np.isnan(zero).all()


@settings(max_examples=30, deadline=None, derandomize=True)
@given(st.floats(0.36, 30.0), st.floats(100.0, 1000.0), st.floats(0.02, 0.3))
def test_round_trip_property(z, fx, b):
    d = depth_to_disparity(np.full((1, 1), z, np.float32), fx=fx, baseline_m=b)
    assert np.isclose(d[0, 0], fx * b / z, rtol=1e-6)
    assert np.isclose(disparity_to_depth(d, fx=fx, baseline_m=b)[0, 0], z, rtol=1e-5)


@pytest.mark.parametrize("seed", range(5))
def test_vdisparity_kernel_matches_reference(seed):
    rng = np.random.default_rng(seed)
    d = (rng.random((37, 53)) * 100 - 5).astype(np.float32)
    d[rng.random(d.shape) < 0.2] = np.nan
    d[rng.random(d.shape) < 0.02] = np.inf
    step = [0.25, 0.125, 1.0, 0.3, 0.5][seed]
    n_bins = n_disparity_bins(80.0, step)
    out = np.zeros((37, n_bins), np.int32)
    _kernels.vdisparity_kernel(d, step, n_bins, out)
    np.testing.assert_array_equal(out, v_disparity_reference(d, step, n_bins))
    np.testing.assert_array_equal(v_disparity(d, step_px=step, max_disparity_px=80.0), out)


def test_fused_disparity_vdisp_kernel_matches_stages():
    rng = np.random.default_rng(1)
    z = (rng.random((40, 60)) * 12).astype(np.float32)
    z[rng.random(z.shape) < 0.2] = np.nan
    fb = 441.25 * 0.075
    nb = n_disparity_bins(fb / 0.35, 0.25)
    disp = np.empty_like(z)
    hist = np.zeros((40, nb), np.int32)
    _kernels.depth_disparity_vdisp_kernel(z, fb, 0.35, 10.0, 0.25, nb, disp, hist)
    ref = depth_to_disparity(z, fx=441.25, baseline_m=0.075, min_depth_m=0.35, max_depth_m=10.0)
    np.testing.assert_array_equal(np.isnan(disp), np.isnan(ref))
    np.testing.assert_allclose(disp, ref, rtol=1e-6)
    np.testing.assert_array_equal(hist, v_disparity_reference(disp, 0.25, nb))


def test_vdisparity_counts_known_rows():
    d = np.array([[1.0, 1.0, 2.0, np.nan], [0.5, 0.6, 0.0, -1.0]], np.float32)
    h = v_disparity(d, step_px=0.5, max_disparity_px=2.0)
    assert h.shape == (2, 5)
    assert h[0].tolist() == [0, 0, 2, 0, 1]
    assert h[1].tolist() == [0, 2, 0, 0, 0]  # 0.6 rounds to 0.5


@pytest.mark.parametrize("bad, what", [
    (np.zeros((3, 3), np.int32), "dtype"),
    (np.zeros((3,), np.float32), "2-D"),
    (np.zeros((0, 3), np.float32), "2-D"),
    ([[1.0]], "numpy array"),
])
def test_bad_input(bad, what):
    with pytest.raises(InvalidInput, match=what):
        depth_to_disparity(bad, fx=400, baseline_m=0.075)
    with pytest.raises(InvalidInput, match=what):
        v_disparity(bad)


def test_bad_parameters():
    z = np.ones((2, 2), np.float32)
    with pytest.raises(InvalidInput, match="fx"):
        depth_to_disparity(z, fx=-1, baseline_m=0.075)
    with pytest.raises(InvalidInput, match="baseline_m"):
        depth_to_disparity(z, fx=1, baseline_m=float("nan"))
    with pytest.raises(InvalidInput, match="max_depth_m"):
        depth_to_disparity(z, fx=1, baseline_m=1, min_depth_m=2, max_depth_m=1)
    with pytest.raises(InvalidInput, match="step_px"):
        v_disparity(z, step_px=0)


def test_fused_kernel_can_skip_the_disparity_image():
    rng = np.random.default_rng(2)
    z = (rng.random((30, 50)) * 12).astype(np.float32)
    z[0, 0] = np.inf
    nb = n_disparity_bins(95.0, 0.25)
    h1 = np.zeros((30, nb), np.int32)
    h2 = np.zeros((30, nb), np.int32)
    r1 = _kernels.depth_disparity_vdisp_kernel(z, 33.0, 0.35, 10.0, 0.25, nb, np.empty_like(z), h1)
    r2 = _kernels.depth_disparity_vdisp_kernel(z, 33.0, 0.35, 10.0, 0.25, nb, np.empty((0, 0), np.float32), h2)
    np.testing.assert_array_equal(h1, h2)
    valid = (z >= 0.35) & (z <= 10.0)
    assert r1 == r2 == (int(valid.sum()), 1)


@pytest.mark.parametrize("roll", [0.0025, -0.04, 0.3, -1.2, 1e-7])
def test_derotated_vdisparity_kernel_matches_warp_then_histogram(roll):
    from quadnav.perception.ground import derotate_disparity, derotation_matrix
    from quadnav.types import CameraIntrinsics

    k = CameraIntrinsics.oakd_400p()
    rng = np.random.default_rng(4)
    # a floor-like ramp of depths with noise, holes, near and far pixels
    v = np.arange(k.height, dtype=np.float64)[:, None]
    depth = (60.0 / np.maximum(v - 150.0, 5.0) + rng.normal(0, 0.05, k.shape)).astype(np.float32)
    depth[rng.random(k.shape) < 0.1] = np.nan
    depth[rng.random(k.shape) < 0.02] = 0.2  # nearer than the minimum
    depth[rng.random(k.shape) < 0.02] = 15.0  # beyond the maximum
    fb = k.fx * k.baseline_m
    n_bins = n_disparity_bins(fb / 0.35, 0.25)
    # the disparity image the pipeline used to warp (float64 fb / Z rounded to float32)
    disp = np.empty(k.shape, np.float32)
    _kernels.depth_disparity_vdisp_kernel(depth, fb, 0.35, 10.0, 0.25, n_bins, disp,
                                          np.zeros((k.height, n_bins), np.int32))
    want = v_disparity(derotate_disparity(disp, k, roll), step_px=0.25, max_disparity_px=fb / 0.35)
    got = np.zeros((k.height, n_bins), np.int32)
    bins = np.empty(k.shape, np.int32)
    scratch = np.zeros(n_bins + 1, np.int32)
    n_valid, n_inf = _kernels.depth_bins_kernel(depth, fb, 0.35, 10.0, 0.25, n_bins, True, bins)
    _kernels.vdisp_from_bins_kernel(bins, n_bins, derotation_matrix(k, roll), got, scratch)
    np.testing.assert_array_equal(got, want)
    assert not scratch.any()
    assert n_valid == int(((depth >= 0.35) & (depth <= 10.0)).sum()) and n_inf == 0
    # without roll: the float64 disparities' histogram of depth_disparity_vdisp_kernel
    depth[5, 7] = np.inf
    want = np.zeros((k.height, n_bins), np.int32)
    want_counts = _kernels.depth_disparity_vdisp_kernel(depth, fb, 0.35, 10.0, 0.25, n_bins,
                                                        np.empty((0, 0), np.float32), want)
    got[:] = 0
    counts = _kernels.depth_bins_kernel(depth, fb, 0.35, 10.0, 0.25, n_bins, False, bins)
    _kernels.vdisp_from_bins_kernel(bins, n_bins, np.empty((0, 0)), got, scratch)
    np.testing.assert_array_equal(got, want)
    assert counts == want_counts == (n_valid, 1)
